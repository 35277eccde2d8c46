//! Scene files: the RON description of one cell and its experiment.
//!
//! A scene is validated completely before anything runs: syntax and type errors come from the
//! RON parser with their position, and every value check afterwards is located in the file by
//! the path of its field, so each problem prints as `file:line:col: what is wrong, what was
//! expected`. A scene may include other scene files and override their fields
//! ([`compose`]); paths inside a fragment (the URDF, plugins) resolve relative to the file that
//! wrote them. Food types are checked against the registry with [`Scene::resolve_feed`],
//! which loads the run-time plugins the scene lists.
//!
//! ```
//! // A scene that includes the shipped lettuce experiment and shortens it.
//! let here = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/short.ron"));
//! let scene = liftcell_core::scene::Scene::from_str_at(
//!     r#"Scene(include: ["lettuce_sim.ron"], experiment: (episodes: 20), controller: (hold_s: 3.0))"#,
//!     here,
//! ).unwrap();
//! assert_eq!((scene.experiment.episodes, scene.experiment.rollouts), (20, 10));
//! assert_eq!((scene.controller.hold_s, scene.controller.rate_hz), (3.0, 30.0));
//! ```

pub mod compose;

use crate::afferents::AfferentOptions;
use crate::control::{ControllerConfig, LoadRelease};
use crate::error::Issues;
use crate::error::{SceneError, SceneIssue};
use crate::food::{BodyKind, Compliance, FoodRegistry, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution, SoftBody};
use crate::hand::{NUM_JOINTS, PadCalibration};
pub use crate::learn::LearnerSettings;
use crate::learn::{LearnerConfig, LearnerRanges};
use crate::vision::VisionParams;
use compose::Composed;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The scene's `backend:` section as written: `Sim((…))`, `Sdh((…))`. Core knows no
/// backend's settings; the backend the name selects parses and checks what is inside
/// ([`crate::backend::Backend::scene_settings`], through [`Scene::backend_settings`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BackendSection {
    /// The value as written (comments and all), from its name to its closing parenthesis.
    ron: String,
    /// Byte offset of `ron` in the composed scene text.
    offset: usize,
}

impl BackendSection {
    /// The backend's name: the variant written (`Sim`, `Sdh`).
    pub fn name(&self) -> &str {
        let end = self.ron.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(self.ron.len());
        &self.ron[..end]
    }

    /// The section as written.
    pub fn as_ron(&self) -> &str {
        &self.ron
    }
}

impl<'de> Deserialize<'de> for BackendSection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw = Box::<ron::value::RawValue>::deserialize(d)?;
        Ok(Self { ron: raw.get_ron().to_owned(), offset: 0 })
    }
}

impl Serialize for BackendSection {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.ron)
    }
}

/// The hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandConfig {
    /// URDF of the hand, relative to the scene file.
    pub urdf: PathBuf,
    /// Pre-grasp posture θ(0), thesis order, rad (docs/design.md §2): seven angles.
    pub pregrasp_rad: Vec<f64>,
    /// Texel calibration of the pads.
    #[serde(default)]
    pub pads: PadCalibration,
}

/// Where the learner's visual features come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureSource {
    /// The spawned object's true size (debugging; explicit, never a silent fallback).
    GroundTruth,
    /// The vision pipeline on the camera's reference and object depth frames.
    Vision,
}

/// Camera presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CameraModel {
    /// Intel RealSense D435, 640×480 depth (the simulated cell, docs/design.md §7).
    RealSenseD435,
    /// Asus Xtion, 640×480 (the real cell).
    AsusXtion,
}

/// What a depth sensor model delivers: image size, intrinsics, usable range and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Intrinsics.
    pub intrinsics: crate::vision::Intrinsics,
    /// Nearest valid depth, m.
    pub min_range_m: f64,
    /// Farthest valid depth, m.
    pub max_range_m: f64,
    /// Depth noise standard deviation at 1 m, m; it grows with the distance squared.
    pub noise_at_1m_m: f64,
    /// Probability that a background pixel beside a foreground edge (more than 20 mm behind
    /// its horizontal neighbour: the stereo occlusion shadow) reads 0.
    pub edge_dropout: f64,
}

impl CameraModel {
    /// The sensor's datasheet-level model.
    pub fn spec(self) -> CameraSpec {
        use crate::vision::Intrinsics;
        match self {
            // D435 depth at 640×480: ≈ 87°×58° field of view, minimum range 0.3 m. Stereo
            // RMS error z²·σ_sub/(f·B) with Intel's typical sub-pixel error 0.08 px,
            // f = 385 px and the 50 mm baseline: 4.2 mm at 1 m.
            CameraModel::RealSenseD435 => CameraSpec {
                width: 640,
                height: 480,
                intrinsics: Intrinsics { fx: 385.0, fy: 385.0, cx: 320.0, cy: 240.0 },
                min_range_m: 0.3,
                max_range_m: 10.0,
                noise_at_1m_m: 0.0042,
                edge_dropout: 0.5,
            },
            // Asus Xtion (the real cell): 58°×45°, usable range 0.8–3.5 m (docs/design.md §7).
            // Structured light like the Kinect v1, whose random error grows from a few mm
            // at 1 m to ≈ 4 cm at 5 m (Khoshelham & Elberink 2012): ≈ 1.5 mm·z².
            CameraModel::AsusXtion => CameraSpec {
                width: 640,
                height: 480,
                intrinsics: Intrinsics { fx: 570.3, fy: 570.3, cx: 319.5, cy: 239.5 },
                min_range_m: 0.8,
                max_range_m: 3.5,
                noise_at_1m_m: 0.0015,
                edge_dropout: 0.7,
            },
        }
    }
}

/// The depth camera above the object's support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Sensor model.
    pub model: CameraModel,
    /// Camera position in the world, m (x, y, z).
    pub position_m: Vec<f64>,
    /// Point the optical axis goes through, m (x, y, z).
    pub look_at_m: Vec<f64>,
    /// Where the depth frames come from: the backend's simulated camera (`Simulated`, the
    /// default) or a ROS 2 camera driver (`Ros2(…)`, on any backend).
    #[serde(default)]
    pub source: CameraSource,
}

/// Where the cell's depth frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum CameraSource {
    /// The backend renders them (the simulation's camera model above the support).
    #[default]
    Simulated,
    /// A ROS 2 camera driver: `sensor_msgs/Image` depth frames (16UC1 in mm or 32FC1 in m,
    /// REP 118) and their `sensor_msgs/CameraInfo` (the intrinsics come from its K).
    Ros2(Ros2Camera),
}

impl CameraSource {
    /// The ROS 2 camera, if the frames come from one.
    pub fn ros2(&self) -> Option<&Ros2Camera> {
        match self {
            CameraSource::Ros2(r) => Some(r),
            CameraSource::Simulated => None,
        }
    }
}

/// A ROS 2 depth camera (docs/ros2.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Camera {
    /// The depth image topic, e.g. `/camera/depth/image_rect_raw`.
    pub depth: String,
    /// Its CameraInfo topic, e.g. `/camera/depth/camera_info`.
    pub info: String,
    /// The DDS domain; absent: `ROS_DOMAIN_ID`, else 0, as the ROS 2 tools read it.
    #[serde(default)]
    pub domain: Option<u16>,
    /// A frame whose time stamp is older than this when it is used is not used, s.
    #[serde(default = "default_max_age_s")]
    pub max_age_s: f64,
    /// How long the cell waits for a usable frame before the camera counts as lost (the
    /// episode ends as a fault, the study keeps what it has), s.
    #[serde(default = "default_camera_timeout_s")]
    pub timeout_s: f64,
}

fn default_max_age_s() -> f64 {
    0.5
}

fn default_camera_timeout_s() -> f64 {
    5.0
}

/// The cell live on ROS 2 (`live: Some((…))`): its joint states, transforms, pads, forces,
/// phase and episodes published while it runs (docs/ros2.md lists the topics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    /// The DDS domain; absent: `ROS_DOMAIN_ID`, else 0.
    #[serde(default)]
    pub domain: Option<u16>,
}

/// The DDS domain a ROS 2 tool would use: the scene's, else `ROS_DOMAIN_ID`, else 0. An
/// unreadable `ROS_DOMAIN_ID` is an error naming it.
pub fn ros_domain(scene_domain: Option<u16>) -> Result<u16, String> {
    if let Some(d) = scene_domain {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v.trim().parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| format!("ROS_DOMAIN_ID={v}: expected a domain id 0–232")),
        Err(_) => Ok(0),
    }
}

/// How the feed picks the next object's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FeedOrder {
    /// At random, in proportion to each type's weight (a mixed conveyor).
    #[default]
    Random,
    /// Each type in turn (a sorted conveyor).
    Cycle,
}

/// One food type of the feed, with any of its spec overridden.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FeedEntry {
    /// Registered food type name.
    #[serde(rename = "type")]
    pub food_type: String,
    /// Relative frequency with `order: Random`.
    #[serde(default = "one")]
    pub weight: f64,
    /// Override: shape and base size.
    #[serde(default)]
    pub shape: Option<FoodShape>,
    /// Override: mass or density.
    #[serde(default)]
    pub mass: Option<Mass>,
    /// Override: friction coefficient.
    #[serde(default)]
    pub friction: Option<f64>,
    /// Override: size distribution.
    #[serde(default)]
    pub scale: Option<ScaleDistribution>,
    /// Override: flesh compliance.
    #[serde(default)]
    pub compliance: Option<Compliance>,
    /// Override: damage threshold, kPa.
    #[serde(default)]
    pub damage_pressure_kpa: Option<f64>,
    /// Override: rigid or deformable body (`Some(Soft)` needs the type's tissue, or `soft`).
    #[serde(default)]
    pub body: Option<BodyKind>,
    /// Override: the tissue of the deformable body.
    #[serde(default)]
    pub soft: Option<SoftBody>,
    /// Override: largest grasp force ever commanded, N.
    #[serde(default)]
    pub max_grasp_force_n: Option<f64>,
    /// Override: the learner's ranges for this type.
    #[serde(default)]
    pub learning: Option<LearnerRanges>,
    /// Override: vision settings for this type.
    #[serde(default)]
    pub vision: Option<VisionParams>,
}

fn one() -> f64 {
    1.0
}

impl FeedEntry {
    /// The type's spec with this entry's overrides.
    pub fn apply(&self, mut spec: FoodSpec) -> FoodSpec {
        if let Some(v) = self.shape {
            spec.shape = v;
        }
        if let Some(v) = self.mass {
            spec.mass = v;
        }
        if let Some(v) = self.friction {
            spec.friction = v;
        }
        if let Some(v) = self.scale {
            spec.scale = v;
        }
        if let Some(v) = self.compliance {
            spec.compliance = v;
        }
        if let Some(v) = self.damage_pressure_kpa {
            spec.damage_pressure_kpa = v;
        }
        if let Some(v) = self.body {
            spec.body = v;
        }
        if let Some(v) = self.soft {
            spec.soft = Some(v);
        }
        if let Some(v) = self.max_grasp_force_n {
            spec.max_grasp_force_n = v;
        }
        if let Some(v) = &self.learning {
            spec.learning = v.clone();
        }
        if let Some(v) = self.vision {
            spec.vision = v;
        }
        spec
    }
}

/// The food feed: run-time plugins to load and the types objects are drawn from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FeedConfig {
    /// Run-time food plugins (`cdylib`s): a path relative to the scene file, or a bare library
    /// name (`liftcell_food_bell_pepper`) looked up beside the `liftcell` executable and in
    /// `LIFTCELL_PLUGIN_PATH`.
    #[serde(default)]
    pub plugins: Vec<PathBuf>,
    /// The food types, each with its overrides.
    pub types: Vec<FeedEntry>,
    /// How the next type is picked.
    #[serde(default)]
    pub order: FeedOrder,
}

/// One food type of a resolved feed: the plugin, its spec with the scene's overrides, and
/// the learner configuration for it.
#[derive(Clone)]
pub struct FeedType {
    /// The type's plugin.
    pub food: Arc<dyn FoodType>,
    /// The spec, overrides applied.
    pub spec: FoodSpec,
    /// Relative frequency.
    pub weight: f64,
    /// The learner for this type.
    pub learner: LearnerConfig,
}

impl std::fmt::Debug for FeedType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FeedType").field("spec", &self.spec).field("weight", &self.weight).finish()
    }
}

/// The experiment's size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Independent roll-outs (each with a fresh learner).
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Base seed; roll-out `r` uses stream `r` of it.
    pub seed: u64,
    /// Moving-average window of the success rate (docs/design.md §8: 30).
    pub success_window: usize,
    /// The published result this experiment reproduces, printed next to the measured one.
    #[serde(default)]
    pub reference: Option<String>,
    /// Which of the thesis's protocols the experiment reproduces, so which of its claims the
    /// report's claims table measures (`Simulation`, the default, or `RealWorld`).
    #[serde(default)]
    pub protocol: Protocol,
}

impl ExperimentConfig {
    /// Value checks of `experiment:`.
    fn check(&self, bad: &mut Issues) {
        let e = self;
        if let Some(m) = crate::limits::ROLLOUTS.check_count(e.rollouts as u64) {
            bad.push("experiment.rollouts", m);
        }
        if let Some(m) = crate::limits::EPISODES.check_count(e.episodes as u64) {
            bad.push("experiment.episodes", m);
        }
        if let Some(m) = crate::limits::check_study_size(e.rollouts as u64, e.episodes as u64) {
            bad.push("experiment", m);
        }
        if e.success_window == 0 {
            bad.push("experiment.success_window", "must be at least 1");
        }
    }
}

/// One cell and its experiment.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A name for reports.
    pub name: String,
    /// The backend.
    pub backend: BackendSection,
    /// The hand.
    pub hand: HandConfig,
    /// The camera.
    pub camera: CameraConfig,
    /// The cell live on ROS 2 (absent: nothing is published).
    #[serde(default)]
    pub live: Option<LiveConfig>,
    /// The food feed.
    pub food: FeedConfig,
    /// Where visual features come from.
    pub features: FeatureSource,
    /// The grasp controller.
    pub controller: ControllerConfig,
    /// Afferent options.
    #[serde(default)]
    pub afferents: AfferentOptions,
    /// The learner.
    pub learner: LearnerSettings,
    /// The experiment.
    pub experiment: ExperimentConfig,
    /// The scene file this was read from (set by the loader, not written in the file).
    #[serde(skip)]
    pub source: PathBuf,
    /// The composed document, for locating fields in their files.
    #[serde(skip)]
    pub composed: Arc<Composed>,
}

/// Which protocol of the thesis a study reproduces, so which of its claims apply (the
/// scene's `experiment.protocol`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Protocol {
    /// The simulated experiment (10 × 300, lettuce): claims of §8-1.
    #[default]
    Simulation,
    /// The real-world experiment (3 × 50, courgettes, 10-episode windows): claim of §8-2.
    RealWorld,
}

impl Scene {
    /// Reads, composes and checks a scene file (everything but the backend section and the
    /// food types, which need the backends and the foods a program has: see
    /// [`crate::backend::Backends::load_scene`]).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let composed = Composed::load(path).map_err(|issues| SceneError { issues })?;
        Self::from_composed(composed, path)
    }

    /// Parses and checks scene text that lives at `path` (for includes, relative paths and
    /// messages).
    pub fn from_str_at(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let composed = Composed::from_str_at(text, path).map_err(|issues| SceneError { issues })?;
        Self::from_composed(composed, path)
    }

    fn from_composed(composed: Composed, path: &Path) -> Result<Scene, SceneError> {
        let scene = Self::parse(composed, path)?;
        let issues = scene.value_issues();
        if issues.is_empty() { Ok(scene) } else { Err(SceneError { issues }) }
    }

    pub(crate) fn parse(composed: Composed, path: &Path) -> Result<Scene, SceneError> {
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let mut scene: Scene = options.from_str(&composed.text).map_err(|e| {
            let (line, col) = (e.span.start.line.max(1), e.span.start.col.max(1));
            let (file, l, c) = composed.position_of_line_col(line, col);
            // From one character before the stop: the sign of `-1`, the `1` of `1.5`.
            let at = composed.text_at_line_col(line, col.saturating_sub(1).max(1));
            let message = ron_message(&e.code, at, composed.field_path_at_line_col(line, col), |m| m);
            SceneError { issues: vec![SceneIssue { file, line: l, col: c, message }] }
        })?;
        scene.source = path.to_owned();
        // Paths resolve against the fragment that wrote them.
        scene.hand.urdf = resolve(composed.origin_of("hand.urdf"), &scene.hand.urdf);
        let plugin_origin = composed.origin_of("food.plugins").to_owned();
        for p in &mut scene.food.plugins {
            if p.components().count() > 1 || p.extension().is_some() {
                *p = resolve(&plugin_origin, p);
            }
        }
        scene.backend.offset = composed.value_offset("backend", &scene.backend.ron);
        scene.composed = Arc::new(composed);
        Ok(scene)
    }

    /// Replaces the scene's backend section with `NAME(settings)` (a program that points a
    /// loaded scene somewhere else: tests aiming the SDH backend at an emulator's ports).
    /// Problems found in it later are located at the scene's `backend` field.
    pub fn set_backend_settings(&mut self, name: &str, settings: &impl Serialize) -> Result<(), String> {
        let inner = ron::to_string(settings).map_err(|e| format!("backend {name}: {e}"))?;
        let ron = format!("{name}({inner})");
        self.backend = BackendSection { offset: self.composed.value_offset("backend", ""), ron };
        Ok(())
    }

    /// The settings inside the scene's `backend: NAME(…)`, parsed as `T` by the backend
    /// called `name`; syntax and type errors located at their `file:line:col` like those of
    /// the rest of the scene.
    pub fn backend_settings<T: serde::de::DeserializeOwned>(&self, name: &str) -> Result<T, SceneError> {
        let section = &self.backend;
        let whole = |message: String| {
            let (file, line, col) = self.composed.position(section.offset);
            SceneError { issues: vec![SceneIssue { file, line, col, message: format!("backend: {message}") }] }
        };
        if section.name() != name {
            return Err(whole(format!("the scene selects `{}`, not `{name}`", section.name())));
        }
        let rest = &section.ron[name.len()..];
        let inner = rest.trim_start().strip_prefix('(').and_then(|r| r.strip_suffix(')')).ok_or_else(|| whole(format!("expected `{name}((…settings…))`")))?;
        let inner_offset = section.offset + section.ron.len() - 1 - inner.len();
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        options.from_str(inner).map_err(|e| {
            let offset = inner_offset + byte_of_line_col(inner, e.span.start.line.max(1), e.span.start.col.max(1));
            let (file, line, col) = self.composed.position(offset);
            let before = self.composed.text.get(offset.saturating_sub(1)..).unwrap_or("");
            let message = ron_message(&e.code, before, self.composed.field_path_at_offset(offset), |m| format!("backend: {m}"));
            SceneError { issues: vec![SceneIssue { file, line, col, message }] }
        })
    }

    pub(crate) fn value_issues(&self) -> Vec<SceneIssue> {
        self.check().into_iter().map(|(field, message)| self.issue_at(&field, format!("{field}: {message}"))).collect()
    }

    /// An issue located at a field of the scene.
    pub fn issue_at(&self, field: &str, message: String) -> SceneIssue {
        let (file, line, col) = self.composed.locate(field);
        SceneIssue { file, line, col, message }
    }

    /// Loads the scene's plugins into `registry` and resolves every feed entry: the type's
    /// spec with the entry's overrides, checked, and its learner configuration.
    pub fn resolve_feed(&self, registry: &mut FoodRegistry) -> Result<Vec<FeedType>, SceneError> {
        let mut issues = Vec::new();
        let feed = self.resolve_feed_issues(registry, &mut issues);
        if issues.is_empty() { Ok(feed) } else { Err(SceneError { issues }) }
    }

    pub(crate) fn resolve_feed_issues(&self, registry: &mut FoodRegistry, issues: &mut Vec<SceneIssue>) -> Vec<FeedType> {
        for plugin in &self.food.plugins {
            match find_plugin(plugin) {
                Ok(path) => {
                    if let Err(e) = registry.load_plugin(&path) {
                        issues.push(self.issue_at("food.plugins", format!("food.plugins: {e}")));
                    }
                }
                Err(e) => issues.push(self.issue_at("food.plugins", format!("food.plugins: {e}"))),
            }
        }
        let mut feed = Vec::new();
        for (i, entry) in self.food.types.iter().enumerate() {
            let Some(food) = registry.get(&entry.food_type) else {
                issues.push(
                    self.issue_at(
                        "food.types",
                        format!("food.types[{i}]: unknown food type `{}`, registered: {}", entry.food_type, registry.names().join(", ")),
                    ),
                );
                continue;
            };
            let spec = entry.apply(food.spec());
            for (field, message) in spec.check(&format!("food.types[{i}]")) {
                issues.push(self.issue_at(&field, format!("{field}: {message} (type `{}`)", entry.food_type)));
            }
            let learner = self.learner.for_food(&spec.learning);
            if learner.n_inner_entries() as u64 > crate::limits::INNER_ENTRIES {
                issues.push(self.issue_at(
                    "food.types",
                    format!("food.types[{i}]: the inner table would have {} entries; at most {}", learner.n_inner_entries(), crate::limits::INNER_ENTRIES),
                ));
            }
            feed.push(FeedType { food, spec, weight: entry.weight, learner });
        }
        feed
    }

    /// The URDF path (resolved against the file that named it).
    pub fn urdf_path(&self) -> PathBuf {
        self.hand.urdf.clone()
    }

    /// The pre-grasp posture as a joint vector (validated to hold seven finite angles).
    pub fn pregrasp(&self) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.hand.pregrasp_rad.get(i).copied().unwrap_or(0.0))
    }

    /// Every value check, as `(field path, message)`.
    fn check(&self) -> Issues {
        let mut out = Issues::new();
        self.check_hand_and_camera(&mut out);
        self.check_controller(&mut out);
        self.check_feed(&mut out);
        self.learner.check(&mut out);
        self.experiment.check(&mut out);
        out
    }

    /// The URDF, the pre-grasp posture, the pads' calibration and the camera's placement.
    fn check_hand_and_camera(&self, bad: &mut Issues) {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let urdf = self.urdf_path();
        if !urdf.is_file() {
            bad.push("hand.urdf", format!("no URDF file at {} (paths are relative to the file that names them)", urdf.display()));
        }
        if self.hand.pregrasp_rad.len() != NUM_JOINTS {
            bad.push("hand.pregrasp_rad", format!("expected {NUM_JOINTS} joint angles (thesis order θ0…θ6), got {}", self.hand.pregrasp_rad.len()));
        }
        if self.hand.pregrasp_rad.iter().any(|v| !v.is_finite()) {
            bad.push("hand.pregrasp_rad", "every angle must be finite");
        }
        for (name, v) in [("camera.position_m", &self.camera.position_m), ("camera.look_at_m", &self.camera.look_at_m)] {
            if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                bad.push(name, format!("expected 3 finite coordinates [x, y, z] in metres, got {v:?}"));
            }
        }
        if let Some(r) = self.camera.source.ros2() {
            for (name, topic) in [("camera.source.depth", &r.depth), ("camera.source.info", &r.info)] {
                if let Err(m) = check_ros_topic(topic) {
                    bad.push(name, m);
                }
            }
            if r.depth == r.info {
                bad.push("camera.source.info", "must be another topic than the depth image's");
            }
            for (name, v) in [("camera.source.max_age_s", r.max_age_s), ("camera.source.timeout_s", r.timeout_s)] {
                if let Some(m) = crate::limits::CAMERA_WAIT_S.check(v) {
                    bad.push(name, m);
                }
            }
            if matches!(r.domain, Some(d) if d > 232) {
                bad.push("camera.source.domain", format!("must be a DDS domain id 0–232, got {}", r.domain.unwrap_or_default()));
            }
        }
        if let Some(LiveConfig { domain: Some(d) }) = &self.live
            && *d > 232
        {
            bad.push("live.domain", format!("must be a DDS domain id 0–232, got {d}"));
        }
        let pads = &self.hand.pads;
        for (name, v) in [("hand.pads.texel_width_mm", pads.texel_width_mm), ("hand.pads.texel_height_mm", pads.texel_height_mm)] {
            if !positive(v) {
                bad.push(name, format!("must be positive, got {v}"));
            }
        }
        // The same bound as `sdh-emulator --pa-per-count`.
        if let Some(m) = crate::limits::PAD_PA_PER_COUNT.check(pads.pressure_pa_per_count) {
            bad.push("hand.pads.pressure_pa_per_count", m);
        }
    }

    /// Rates, durations, gains, the load release, and the kinematics a preshape needs.
    fn check_controller(&self, bad: &mut Issues) {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let urdf = self.urdf_path();
        let c = &self.controller;
        if let Some(m) = crate::limits::CONTROL_RATE_HZ.check(c.rate_hz) {
            bad.push("controller.rate_hz", m);
        }
        for (name, v) in [
            ("controller.hold_s", c.hold_s),
            ("controller.closing_timeout_s", c.closing_timeout_s),
            ("controller.contact_lost_s", c.contact_lost_s),
            ("controller.opening_timeout_s", c.opening_timeout_s),
        ] {
            if let Some(m) = crate::limits::DURATION_S.check(v) {
                bad.push(name, m);
            }
        }
        for (name, v) in [
            ("controller.v_close_rad_s", c.v_close_rad_s),
            ("controller.kv_open", c.kv_open),
            ("controller.kv_close", c.kv_close),
            ("controller.opening_tolerance_rad", c.opening_tolerance_rad),
            ("controller.max_joint_velocity_rad_s", c.max_joint_velocity_rad_s),
        ] {
            if !positive(v) {
                bad.push(name, format!("must be positive, got {v}"));
            }
        }
        if let LoadRelease::AfterSettle { tolerance, ticks } = c.load_release
            && (!positive(tolerance) || ticks == 0)
        {
            bad.push("controller.load_release", "AfterSettle needs tolerance > 0 and ticks ≥ 1");
        }
        if c.preshape == crate::control::Preshape::ParallelPads
            && urdf.is_file()
            && let Err(e) = crate::kinematics::HandKinematics::cached(&urdf)
        {
            bad.push("controller.preshape", format!("ParallelPads needs the hand's kinematics: {e}"));
        }
    }

    /// The feed's entries (their types are checked against the registry later).
    fn check_feed(&self, bad: &mut Issues) {
        if self.food.types.is_empty() {
            bad.push("food.types", "the feed needs at least one food type");
        }
        for (i, t) in self.food.types.iter().enumerate() {
            if !(t.weight.is_finite() && t.weight > 0.0) {
                bad.push(format!("food.types[{i}].weight"), format!("must be positive, got {}", t.weight));
            }
            if self.food.types[..i].iter().any(|u| u.food_type == t.food_type) {
                bad.push(format!("food.types[{i}]"), format!("`{}` is listed twice", t.food_type));
            }
        }
    }
}

/// The byte offset of a 1-based line and column (in characters) of `text`.
fn byte_of_line_col(text: &str, line: usize, col: usize) -> usize {
    let start: usize = text.split_inclusive('\n').take(line - 1).map(str::len).sum();
    let line_text = &text[start.min(text.len())..];
    start + line_text.char_indices().nth(col - 1).map_or(line_text.len(), |(i, _)| i)
}

/// Resolves `relative` against the folder of `file`.
pub fn resolve(file: &Path, relative: &Path) -> PathBuf {
    if relative.is_absolute() { relative.to_owned() } else { file.parent().unwrap_or(Path::new(".")).join(relative) }
}

/// A RON syntax or type error in the scene's words ([`describe_ron_error`]), named by the
/// field it is in; the field errors that name their field themselves (unknown, missing,
/// duplicate) and errors outside any field are worded by `outside`. The scene's parse and the
/// backend section's both say their errors through here.
fn ron_message(code: &ron::Error, at: &str, field: Option<String>, outside: impl FnOnce(String) -> String) -> String {
    let message = describe_ron_error(code, at);
    match (code, field) {
        (ron::Error::NoSuchStructField { .. } | ron::Error::MissingStructField { .. } | ron::Error::DuplicateStructField { .. }, _) | (_, None) => {
            outside(message)
        }
        (_, Some(field)) => format!("{field}: {message}"),
    }
}

fn describe_ron_error(code: &ron::Error, at: &str) -> String {
    // What the parser met where it stopped, for the two messages RON words as syntax errors:
    // a fraction in a whole-number field ("Expected comma" at the `.5` of `1.5`) and a
    // negative or too large whole number ("Integer is out of bounds").
    let number: String = at.chars().take_while(|c| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')).collect();
    match code {
        ron::Error::ExpectedComma | ron::Error::ExpectedStructLikeEnd if number.contains('.') && number.len() > 1 => {
            return format!("expected a whole number, got a fraction ({number}); write it without a decimal point");
        }
        ron::Error::IntegerOutOfBounds => {
            return format!(
                "whole number out of range{}: this field takes a whole number ≥ 0 (a count or a size cannot be negative) that fits its type",
                if number.is_empty() { String::new() } else { format!(" ({number})") }
            );
        }
        _ => {}
    }
    match code {
        ron::Error::NoSuchStructField { expected, found, outer } => {
            format!("unknown field `{found}`{}, expected one of: {}", outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default(), expected.join(", "))
        }
        ron::Error::ExpectedFloat => "expected a number (e.g. 5.0)".into(),
        ron::Error::ExpectedInteger => "expected a whole number (e.g. 300)".into(),
        ron::Error::ExpectedString => "expected a string in double quotes".into(),
        ron::Error::ExpectedBoolean => "expected true or false".into(),
        ron::Error::MissingStructField { field, outer } => {
            format!("missing field `{field}`{}", outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default())
        }
        other => other.to_string(),
    }
}

/// The folders searched for plugins named without a path: beside the running executable and
/// in its `deps/` (cargo's layout: `cargo build` puts plugins beside the executable, `cargo
/// test` leaves them in `deps/`), then each folder of `LIFTCELL_PLUGIN_PATH`.
pub fn plugin_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(dir) = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_owned)) {
        if dir.ends_with("deps") {
            dirs.extend(dir.parent().map(Path::to_owned));
            dirs.push(dir);
        } else {
            dirs.push(dir.clone());
            dirs.push(dir.join("deps"));
        }
    }
    if let Some(paths) = std::env::var_os("LIFTCELL_PLUGIN_PATH") {
        dirs.extend(std::env::split_paths(&paths));
    }
    dirs
}

/// Finds a run-time plugin: a path (relative ones already resolved against the scene), or a
/// bare library name looked up beside the running executable (and in its `deps/`), then in
/// each folder of `LIFTCELL_PLUGIN_PATH`, with the platform's file name (`libNAME.so`,
/// `NAME.dll`, …).
pub fn find_plugin(entry: &Path) -> Result<PathBuf, String> {
    let is_name = entry.components().count() == 1 && entry.extension().is_none();
    if !is_name {
        return if entry.is_file() { Ok(entry.to_owned()) } else { Err(format!("no plugin file at {}", entry.display())) };
    }
    let file = liftcell_food_abi::plugin_file_name(&entry.to_string_lossy());
    let dirs = plugin_dirs();
    dirs.iter().map(|d| d.join(&file)).find(|p| p.is_file()).ok_or_else(|| {
        format!(
            "plugin `{}` not found: no {file} in {}; build it with `cargo build --release -p {}` or set LIFTCELL_PLUGIN_PATH",
            entry.display(),
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "),
            entry.to_string_lossy().replace('_', "-")
        )
    })
}

/// A ROS 2 topic name as the cell accepts it: absolute, of `[A-Za-z0-9_/]`, no empty or
/// digit-led token (the ROS 2 name rules, without substitutions).
pub fn check_ros_topic(topic: &str) -> Result<(), String> {
    let ok = topic.starts_with('/')
        && topic.len() > 1
        && !topic.ends_with('/')
        && topic
            .split('/')
            .skip(1)
            .all(|t| !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()) && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
    if ok { Ok(()) } else { Err(format!("`{topic}` is not an absolute ROS 2 topic name (for example /camera/depth/image_rect_raw)")) }
}
