//! Food types: what the cell must know about one kind of produce, and the registry that
//! holds the compiled-in and the run-time-loaded ones.
//!
//! A food type is a plugin. It says everything the cell needs ([`FoodSpec`]): its shape
//! family and base size, how the size varies, mass or density, friction against the pads,
//! compliance and damage threshold, the ranges its learner discretises, and its vision
//! settings. It draws one object per episode ([`FoodType::sample`]) from the roll-out's seeded
//! generator, so runs are reproducible. Compiled-in types implement [`FoodType`]; run-time
//! types are `cdylib`s speaking the C ABI of `liftcell-food-abi`, loaded by
//! [`FoodRegistry::load_plugin`] and checked like every other input.
//!
//! Object frame: `x` along the object's length, `y` across it horizontally (the pinch
//! direction), `z` up.

mod plugin;

pub use plugin::{PluginError, PluginFoodType};

use crate::error::Issues;
use crate::learn::{Discretiser, LearnerRanges};
use crate::vision::VisionParams;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Collision shape family of a food object, base (scale 1) dimensions in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FoodShape {
    /// A cylinder lying with its axis along the length.
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Length along the axis, m.
        length_m: f64,
    },
    /// A capsule (cylinder with hemispherical ends) lying along its length.
    Capsule {
        /// Radius, m.
        radius_m: f64,
        /// Length end to end, caps included, m (at least the diameter).
        length_m: f64,
    },
    /// An ellipsoid with the given full axes.
    Ellipsoid {
        /// Full length (x), m.
        length_m: f64,
        /// Full width (y, the pinch direction), m.
        width_m: f64,
        /// Full height (z), m.
        height_m: f64,
    },
}

impl FoodShape {
    /// The shape with every length multiplied by `s`.
    pub fn scaled(&self, s: f64) -> Self {
        match *self {
            FoodShape::Cylinder { radius_m, length_m } => FoodShape::Cylinder { radius_m: radius_m * s, length_m: length_m * s },
            FoodShape::Capsule { radius_m, length_m } => FoodShape::Capsule { radius_m: radius_m * s, length_m: length_m * s },
            FoodShape::Ellipsoid { length_m, width_m, height_m } => {
                FoodShape::Ellipsoid { length_m: length_m * s, width_m: width_m * s, height_m: height_m * s }
            }
        }
    }

    /// Full extents `[length, width, height]`, m.
    pub fn extents_m(&self) -> [f64; 3] {
        match *self {
            FoodShape::Cylinder { radius_m, length_m } | FoodShape::Capsule { radius_m, length_m } => [length_m, 2.0 * radius_m, 2.0 * radius_m],
            FoodShape::Ellipsoid { length_m, width_m, height_m } => [length_m, width_m, height_m],
        }
    }

    /// Volume, m³.
    pub fn volume_m3(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            FoodShape::Cylinder { radius_m: r, length_m: l } => PI * r * r * l,
            FoodShape::Capsule { radius_m: r, length_m: l } => PI * r * r * (l - 2.0 * r).max(0.0) + 4.0 / 3.0 * PI * r * r * r,
            FoodShape::Ellipsoid { length_m, width_m, height_m } => PI / 6.0 * length_m * width_m * height_m,
        }
    }

    /// Full width and height of the cross-section at `x` along the axis (0 = centre), m.
    pub fn section_at(&self, x: f64) -> (f64, f64) {
        match *self {
            FoodShape::Cylinder { radius_m, length_m } => {
                if x.abs() <= 0.5 * length_m {
                    (2.0 * radius_m, 2.0 * radius_m)
                } else {
                    (0.0, 0.0)
                }
            }
            FoodShape::Capsule { radius_m: r, length_m } => {
                let into_cap = (x.abs() - (0.5 * length_m - r)).max(0.0);
                let d = 2.0 * (r * r - into_cap * into_cap).max(0.0).sqrt();
                (d, d)
            }
            FoodShape::Ellipsoid { length_m, width_m, height_m } => {
                let t = (1.0 - (2.0 * x / length_m).powi(2)).max(0.0).sqrt();
                (width_m * t, height_m * t)
            }
        }
    }

    /// `(field, message)` for every dimension that is not a usable size.
    pub fn check(&self, field: &str) -> Issues {
        let mut out = Issues::new();
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let dims: Vec<(&str, f64)> = match *self {
            FoodShape::Cylinder { radius_m, length_m } | FoodShape::Capsule { radius_m, length_m } => vec![("radius_m", radius_m), ("length_m", length_m)],
            FoodShape::Ellipsoid { length_m, width_m, height_m } => vec![("length_m", length_m), ("width_m", width_m), ("height_m", height_m)],
        };
        for (name, v) in dims {
            if !positive(v) {
                out.push(format!("{field}.{name}"), format!("must be a positive length in metres, got {v}"));
            } else if v > 1.0 {
                out.push(format!("{field}.{name}"), format!("{v} m is larger than any hand can hold; lengths are in metres"));
            }
        }
        if let FoodShape::Capsule { radius_m, length_m } = *self
            && length_m < 2.0 * radius_m
        {
            out.push(format!("{field}.length_m"), format!("a capsule is at least its diameter long ({} m), got {length_m}", 2.0 * radius_m));
        }
        out
    }
}

/// How heavy the food is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Mass {
    /// Mass at scale 1, kg (scales with `s³`).
    Kg(f64),
    /// Density, kg/m³ (mass = density × volume).
    DensityKgM3(f64),
}

impl Mass {
    /// The mass of `shape` (already scaled) when the type's scale-1 shape is `base` and it
    /// was scaled by `s`.
    pub fn of(&self, shape: &FoodShape, s: f64) -> f64 {
        match *self {
            Mass::Kg(m) => m * s * s * s,
            Mass::DensityKgM3(rho) => rho * shape.volume_m3(),
        }
    }
}

/// The per-episode size factor `s ~ Normal(mean, std)`, clamped to `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleDistribution {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Lower clamp: no draw spawns an object too small to see or with a non-positive size.
    pub min: f64,
    /// Upper clamp: no draw spawns an object that cannot fit the open hand.
    pub max: f64,
}

impl ScaleDistribution {
    /// One draw.
    pub fn draw(&self, rng: &mut dyn rand::RngCore) -> f64 {
        let s = match Normal::new(self.mean, self.std) {
            Ok(n) if self.std > 0.0 => n.sample(rng),
            _ => self.mean,
        };
        s.clamp(self.min, self.max)
    }
}

/// How the flesh gives under a pad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Compliance {
    /// Contact stiffness, N/m: the food gives `F/k` under a pad force `F`, which widens the
    /// contact patch the texels see.
    pub stiffness_n_per_m: f64,
    /// Damping ratio of the contact (1 = critically damped); the simulation's contact
    /// constraint uses it.
    pub damping_ratio: f64,
}

/// Which body the simulation gives the food.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BodyKind {
    /// A rigid body: the fast default; the flesh's give is the [`Compliance`] spring.
    #[default]
    Rigid,
    /// A deformable body: a coarse linear finite-element mesh of the food's shape with the
    /// type's [`SoftBody`] tissue, which the pads indent and which yields (bruises).
    Soft,
}

/// The tissue of a deformable food: elastic constants, plastic yield and the bruise
/// threshold, and the size of its finite-element cells.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoftBody {
    /// Young's modulus of the flesh, kPa (produce firmness literature: ~100 kPa for soft
    /// leafy heads to a few MPa for firm fruit flesh).
    pub young_modulus_kpa: f64,
    /// Poisson's ratio, in [0, 0.49].
    pub poisson_ratio: f64,
    /// Von Mises stress past which the tissue yields (is damaged), kPa.
    pub yield_stress_kpa: f64,
    /// Volume of yielded tissue above which the object counts as bruised, mm³ (at any size).
    pub bruise_volume_mm3: f64,
    /// Edge of the finite-element cells at scale 1, mm.
    #[serde(default = "default_cell_mm")]
    pub cell_mm: f64,
}

fn default_cell_mm() -> f64 {
    10.0
}

impl SoftBody {
    /// `(field, message)` if meshing `shape` at this tissue's `cell_mm` would give more nodes
    /// than [`crate::limits::SOFT_NODES`] (a scene's food and the emulator's `place` share it).
    pub fn check_mesh(&self, shape: &FoodShape, prefix: &str) -> Option<(String, String)> {
        if !(self.cell_mm.is_finite() && self.cell_mm > 0.0) {
            return None;
        }
        let [l, w, h] = shape.extents_m();
        let nodes = crate::limits::soft_nodes(l, w, h, self.cell_mm);
        (nodes > crate::limits::SOFT_NODES).then(|| {
            (
                format!("{prefix}.cell_mm"),
                format!(
                    "{} mm cells mesh this shape into {nodes} nodes; at most {} (time and memory grow faster than the node count: use larger cells)",
                    self.cell_mm,
                    crate::limits::SOFT_NODES
                ),
            )
        })
    }

    /// `(field, message)` for every value that is not usable, fields under `prefix`.
    pub fn check(&self, prefix: &str) -> Issues {
        let mut out = Issues::new();
        let mut bad = |field: &str, msg: String| out.push(format!("{prefix}.{field}"), msg);
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.young_modulus_kpa) || self.young_modulus_kpa > 1e6 {
            bad("young_modulus_kpa", format!("must be in (0, 1e6] kPa (food is softer than 1 GPa), got {}", self.young_modulus_kpa));
        }
        if !(self.poisson_ratio.is_finite() && (0.0..=0.49).contains(&self.poisson_ratio)) {
            bad("poisson_ratio", format!("must be in [0, 0.49] (0.5 is incompressible, which linear elements lock on), got {}", self.poisson_ratio));
        }
        if !positive(self.yield_stress_kpa) {
            bad("yield_stress_kpa", format!("must be positive, got {}", self.yield_stress_kpa));
        }
        if !(self.bruise_volume_mm3.is_finite() && self.bruise_volume_mm3 >= 0.0) {
            bad("bruise_volume_mm3", format!("must be ≥ 0, got {}", self.bruise_volume_mm3));
        }
        if !(self.cell_mm.is_finite() && (2.0..=50.0).contains(&self.cell_mm)) {
            bad("cell_mm", format!("must be in [2, 50] mm, got {}", self.cell_mm));
        }
        out
    }
}

/// Everything the cell needs to know about one kind of produce.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FoodSpec {
    /// Type name, as scenes refer to it.
    pub name: String,
    /// Base geometry (scale 1).
    pub shape: FoodShape,
    /// Mass or density.
    pub mass: Mass,
    /// Coulomb friction coefficient against the pad material.
    pub friction: f64,
    /// How the size varies between objects.
    pub scale: ScaleDistribution,
    /// Flesh compliance.
    pub compliance: Compliance,
    /// Pad pressure above which the food is damaged (bruised), kPa.
    pub damage_pressure_kpa: f64,
    /// Which body the simulation gives it (rigid unless a scene says `body: Some(Soft)`).
    #[serde(default)]
    pub body: BodyKind,
    /// Its tissue as a deformable body (`None`: the type has no soft model).
    #[serde(default)]
    pub soft: Option<SoftBody>,
    /// The largest grasp force ever commanded for this food, N (docs/design.md §5 safety).
    pub max_grasp_force_n: f64,
    /// Its learner's ranges.
    pub learning: LearnerRanges,
    /// Its vision pipeline settings.
    pub vision: VisionParams,
}

/// The visual features the vision pipeline measures (docs/design.md §3), mm.
pub const FEATURE_NAMES: [&str; 7] = ["l_a", "w_a", "w_b", "w_c", "h_a", "h_b", "h_c"];

impl FoodSpec {
    /// `(field, message)` for every value that is not usable, fields under `prefix`.
    pub fn check(&self, prefix: &str) -> Issues {
        let mut out = self.shape.check(&format!("{prefix}.shape"));
        let mut bad = |field: &str, msg: String| out.push(format!("{prefix}.{field}"), msg);
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match self.mass {
            Mass::Kg(m) if !positive(m) => bad("mass", format!("mass must be positive, got {m} kg")),
            Mass::DensityKgM3(d) if !positive(d) => bad("mass", format!("density must be positive, got {d} kg/m³")),
            _ => {}
        }
        if !(self.friction.is_finite() && self.friction > 0.0 && self.friction <= 5.0) {
            bad("friction", format!("must be in (0, 5], got {}", self.friction));
        }
        let s = &self.scale;
        if !positive(s.mean) {
            bad("scale.mean", format!("must be positive, got {}", s.mean));
        }
        if !(s.std.is_finite() && s.std >= 0.0) {
            bad("scale.std", format!("must be ≥ 0, got {}", s.std));
        }
        if !(positive(s.min) && s.max.is_finite() && s.min <= s.max) {
            bad("scale", format!("clamp must satisfy 0 < min ≤ max, got [{}, {}]", s.min, s.max));
        }
        if !positive(self.compliance.stiffness_n_per_m) {
            bad("compliance.stiffness_n_per_m", format!("must be positive, got {}", self.compliance.stiffness_n_per_m));
        }
        if !positive(self.compliance.damping_ratio) {
            bad("compliance.damping_ratio", format!("must be positive, got {}", self.compliance.damping_ratio));
        }
        if !positive(self.damage_pressure_kpa) {
            bad("damage_pressure_kpa", format!("must be positive, got {}", self.damage_pressure_kpa));
        }
        let soft_issues = match (self.body, &self.soft) {
            (BodyKind::Soft, None) => {
                let mut i = Issues::new();
                i.push(
                    format!("{prefix}.body"),
                    format!(
                        "`Soft` needs the tissue: food type `{}` has no soft model; give one with `soft: Some((young_modulus_kpa: …, poisson_ratio: …, yield_stress_kpa: …, bruise_volume_mm3: …))`",
                        self.name
                    ),
                );
                i
            }
            (_, Some(soft)) => soft.check(&format!("{prefix}.soft")),
            _ => Issues::new(),
        };
        if !positive(self.max_grasp_force_n) {
            bad("max_grasp_force_n", format!("must be positive, got {}", self.max_grasp_force_n));
        }
        out.extend(soft_issues);
        if let Some(soft) = &self.soft {
            out.extend(soft.check_mesh(&self.shape, &format!("{prefix}.soft")));
        }
        for (field, m) in self.vision.check() {
            out.push(format!("{prefix}.vision.{field}"), m);
        }
        out.extend(check_learning(&self.learning, &format!("{prefix}.learning")));
        if self.learning.actions.max_n > self.max_grasp_force_n {
            out.push(
                format!("{prefix}.learning.actions.max_n"),
                format!("{} N exceeds the food's max_grasp_force_n ({} N)", self.learning.actions.max_n, self.max_grasp_force_n),
            );
        }
        out
    }
}

/// Checks a learner's ranges: at least two actions in an increasing force range, every
/// discretisation with bins and an increasing range, known feature names.
pub fn check_learning(l: &LearnerRanges, prefix: &str) -> Issues {
    let mut out = Issues::new();
    if l.actions.n < 2 {
        out.push(format!("{prefix}.actions.n"), format!("needs at least 2 actions, got {}", l.actions.n));
    }
    if !(l.actions.min_n.is_finite() && l.actions.max_n.is_finite() && l.actions.min_n >= 0.0 && l.actions.min_n < l.actions.max_n) {
        out.push(format!("{prefix}.actions"), format!("force range must satisfy 0 ≤ min_n < max_n, got [{}, {}]", l.actions.min_n, l.actions.max_n));
    }
    for (field, d) in [("grasp_force", &l.grasp_force), ("disturbance", &l.disturbance)] {
        if let Some(msg) = bins_issue(d) {
            out.push(format!("{prefix}.{field}"), msg);
        }
    }
    if l.features.is_empty() {
        out.push(format!("{prefix}.features"), "needs at least one visual feature");
    }
    for f in &l.features {
        if let Some(msg) = bins_issue(&f.bins) {
            out.push(format!("{prefix}.features"), format!("feature `{}`: {msg}", f.name));
        }
        if !FEATURE_NAMES.contains(&f.name.as_str()) {
            out.push(format!("{prefix}.features"), format!("unknown feature `{}`, expected one of {}", f.name, FEATURE_NAMES.join(", ")));
        }
    }
    out
}

fn bins_issue(d: &Discretiser) -> Option<String> {
    if d.bins == 0 {
        Some("a discretisation needs at least 1 bin".into())
    } else if !(d.min.is_finite() && d.max.is_finite() && d.min < d.max) {
        Some(format!("range must satisfy min < max, got [{}, {}]", d.min, d.max))
    } else {
        None
    }
}

/// One object drawn for one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct FoodSample {
    /// Food type name.
    pub type_name: String,
    /// Index of its type in the scene's feed.
    pub type_index: usize,
    /// Scale factor `s` of this object.
    pub scale: f64,
    /// Scaled geometry.
    pub shape: FoodShape,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Flesh compliance.
    pub compliance: Compliance,
    /// Damage threshold, kPa.
    pub damage_pressure_kpa: f64,
    /// The tissue, when the object is a deformable body.
    pub soft: Option<SoftBody>,
}

impl FoodSample {
    /// A sample of `spec` at scale `s`: lengths × s, mass × s³ (docs/design.md §7).
    pub fn at_scale(spec: &FoodSpec, s: f64) -> Self {
        let shape = spec.shape.scaled(s);
        Self {
            type_name: spec.name.clone(),
            type_index: 0,
            scale: s,
            mass_kg: spec.mass.of(&shape, s),
            shape,
            friction: spec.friction,
            compliance: spec.compliance,
            damage_pressure_kpa: spec.damage_pressure_kpa,
            soft: spec.soft.filter(|_| spec.body == BodyKind::Soft),
        }
    }

    /// The true value of a visual feature (mm), for `features: GroundTruth`: the object as
    /// the camera sees it from above, lengths along the axis, widths and heights of the
    /// cross-sections at the centre `a` and half-way to each end (`b`, `c`, docs/design.md §3).
    pub fn ground_truth_feature_mm(&self, name: &str) -> Option<f64> {
        let [length, _, _] = self.shape.extents_m();
        let at = |x: f64| self.shape.section_at(x);
        let v = match name {
            "l_a" => length,
            "w_a" => at(0.0).0,
            "w_b" => at(0.25 * length).0,
            "w_c" => at(-0.25 * length).0,
            "h_a" => at(0.0).1,
            "h_b" => at(0.25 * length).1,
            "h_c" => at(-0.25 * length).1,
            _ => return None,
        };
        Some(v * 1e3)
    }
}

/// A food-type plugin.
pub trait FoodType: Send + Sync {
    /// The type name scenes use (`"lettuce"`).
    fn name(&self) -> &str;
    /// The plugin's version.
    fn version(&self) -> &str;
    /// The type's default specification.
    fn spec(&self) -> FoodSpec;
    /// Draws one object. The default draws the scale from `spec.scale`.
    fn sample(&self, spec: &FoodSpec, rng: &mut dyn rand::RngCore) -> FoodSample {
        FoodSample::at_scale(spec, spec.scale.draw(rng))
    }
}

/// Where a registered food type comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FoodOrigin {
    /// Compiled into the binary.
    CompiledIn,
    /// Loaded at run time from this library.
    Plugin(PathBuf),
}

/// The food types a cell can use.
#[derive(Clone, Default)]
pub struct FoodRegistry {
    types: Vec<(Arc<dyn FoodType>, FoodOrigin)>,
    probe: Option<Arc<PluginProbe>>,
}

/// Runs an unknown library somewhere it cannot take the host down (the CLI: a child process
/// with a time limit) before the host loads it; `Err` says why it is refused.
pub type PluginProbe = dyn Fn(&Path) -> Result<(), String> + Send + Sync;

impl FoodRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a compiled-in food type (a later one with the same name replaces the earlier).
    pub fn register(&mut self, food: Arc<dyn FoodType>) -> &mut Self {
        self.insert(food, FoodOrigin::CompiledIn)
    }

    fn insert(&mut self, food: Arc<dyn FoodType>, origin: FoodOrigin) -> &mut Self {
        self.types.retain(|(t, _)| t.name() != food.name());
        self.types.push((food, origin));
        self
    }

    /// Loads a run-time plugin and registers its type; returns the type's name. Errors
    /// say what is wrong with the file (not a library, no entry point, another ABI version,
    /// invalid values), never panic.
    pub fn load_plugin(&mut self, path: &Path) -> Result<String, PluginError> {
        // A FIFO or a device would block the loader (dlopen reads it), a folder is no library.
        match std::fs::metadata(path) {
            Ok(m) if !m.is_file() => return Err(PluginError::NotRegular(path.to_owned())),
            Err(source) => return Err(PluginError::Io { path: path.to_owned(), source }),
            Ok(_) => {}
        }
        let already = self.types.iter().any(|(_, o)| matches!(o, FoodOrigin::Plugin(p) if p == path));
        if !already && let Some(probe) = &self.probe {
            probe(path).map_err(PluginError::Probed)?;
        }
        let food = PluginFoodType::load(path)?;
        let name = food.name().to_owned();
        if self.types.iter().any(|(t, o)| t.name() == name && matches!(o, FoodOrigin::CompiledIn)) {
            return Err(PluginError::Shadows { path: path.to_owned(), name });
        }
        self.insert(Arc::new(food), FoodOrigin::Plugin(path.to_owned()));
        Ok(name)
    }

    /// Probes every library before it is loaded for the first time (see [`PluginProbe`]).
    pub fn set_probe(&mut self, probe: Arc<PluginProbe>) {
        self.probe = Some(probe);
    }

    /// Looks a type up by name.
    pub fn get(&self, name: &str) -> Option<Arc<dyn FoodType>> {
        self.types.iter().find(|(t, _)| t.name() == name).map(|(t, _)| t.clone())
    }

    /// Names of every registered type.
    pub fn names(&self) -> Vec<String> {
        self.types.iter().map(|(t, _)| t.name().to_owned()).collect()
    }

    /// Every registered type with where it came from.
    pub fn entries(&self) -> impl Iterator<Item = (&Arc<dyn FoodType>, &FoodOrigin)> {
        self.types.iter().map(|(t, o)| (t, o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_follow_each_shape_family() {
        let cyl = FoodShape::Cylinder { radius_m: 0.03, length_m: 0.1 };
        assert_eq!(cyl.section_at(0.04), (0.06, 0.06));
        let cap = FoodShape::Capsule { radius_m: 0.02, length_m: 0.2 };
        assert_eq!(cap.section_at(0.0), (0.04, 0.04));
        assert!(cap.section_at(0.09).0 < 0.04 && cap.section_at(0.09).0 > 0.0);
        assert_eq!(cap.section_at(0.1).0, 0.0);
        let ell = FoodShape::Ellipsoid { length_m: 0.1, width_m: 0.08, height_m: 0.06 };
        let (w, h) = ell.section_at(0.025);
        assert!((w - 0.08 * 0.75f64.sqrt()).abs() < 1e-12 && (h - 0.06 * 0.75f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn volumes_are_the_textbook_ones() {
        use std::f64::consts::PI;
        let cap = FoodShape::Capsule { radius_m: 1.0, length_m: 2.0 };
        assert!((cap.volume_m3() - 4.0 / 3.0 * PI).abs() < 1e-12, "a capsule as long as its diameter is a ball");
        let ell = FoodShape::Ellipsoid { length_m: 2.0, width_m: 2.0, height_m: 2.0 };
        assert!((ell.volume_m3() - 4.0 / 3.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn density_and_mass_both_scale_with_the_cube() {
        let shape = FoodShape::Cylinder { radius_m: 0.03, length_m: 0.1 };
        let big = shape.scaled(2.0);
        assert!((Mass::Kg(0.5).of(&big, 2.0) - 4.0).abs() < 1e-12);
        let rho = Mass::DensityKgM3(1000.0);
        assert!((rho.of(&big, 2.0) / rho.of(&shape, 1.0) - 8.0).abs() < 1e-9);
    }

    #[test]
    fn capsules_shorter_than_their_diameter_are_refused() {
        let issues = FoodShape::Capsule { radius_m: 0.05, length_m: 0.06 }.check("food.shape");
        assert_eq!(issues.len(), 1);
        assert!(issues.iter().next().is_some_and(|(_, m)| m.contains("diameter")));
    }
}
