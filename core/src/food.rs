//! Food types: what the cell must know about one kind of produce, and the registry that
//! holds the compiled-in ones.
//!
//! A food type is a plugin: it names itself, gives its base geometry, mass, friction and
//! size distribution ([`FoodSpec`]), and draws one object per episode ([`FoodType::sample`]).
//! The scene may override any number of the spec; the draw always comes from the roll-out's
//! seeded generator, so runs are reproducible.

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Collision shape family of a food object, base (unscaled) dimensions in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FoodShape {
    /// A cylinder lying on its side (axis horizontal, across the pinch direction).
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Length along the axis, m.
        length_m: f64,
    },
}

impl FoodShape {
    /// The shape with every length multiplied by `s`.
    pub fn scaled(&self, s: f64) -> Self {
        match *self {
            FoodShape::Cylinder { radius_m, length_m } => FoodShape::Cylinder { radius_m: radius_m * s, length_m: length_m * s },
        }
    }
}

/// Everything the cell needs to know about one kind of produce.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoodSpec {
    /// Type name, as scenes refer to it.
    pub name: String,
    /// Base geometry (scale 1).
    pub shape: FoodShape,
    /// Mass at scale 1, kg (scales with `s³`).
    pub mass_kg: f64,
    /// Coulomb friction coefficient against the pad material.
    pub friction: f64,
    /// Mean of the per-episode scale `s ~ Normal(mean, std)`.
    pub scale_mean: f64,
    /// Standard deviation of the scale.
    pub scale_std: f64,
    /// Draws are clamped to `[scale_min, scale_max]` so that no episode spawns an object
    /// that cannot fit the open hand or has a non-positive size.
    pub scale_min: f64,
    /// Upper clamp of the scale.
    pub scale_max: f64,
    /// The largest grasp force ever commanded for this food, N (SPEC §5 safety).
    pub max_grasp_force_n: f64,
}

/// One object drawn for one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct FoodSample {
    /// Food type name.
    pub type_name: String,
    /// Scale factor `s` of this object.
    pub scale: f64,
    /// Scaled geometry.
    pub shape: FoodShape,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient.
    pub friction: f64,
}

impl FoodSample {
    /// A sample of `spec` at scale `s`: lengths × s, mass × s³ (SPEC §7).
    pub fn at_scale(spec: &FoodSpec, s: f64) -> Self {
        Self {
            type_name: spec.name.clone(),
            scale: s,
            shape: spec.shape.scaled(s),
            mass_kg: spec.mass_kg * s * s * s,
            friction: spec.friction,
        }
    }

    /// The true value of a visual feature (mm), for `features: GroundTruth`: the object as
    /// the camera would see it from above. `None` for a feature this shape cannot answer.
    pub fn ground_truth_feature_mm(&self, name: &str) -> Option<f64> {
        match self.shape {
            FoodShape::Cylinder { radius_m, length_m } => match name {
                "l_a" => Some(length_m * 1e3),
                "w_a" | "w_b" | "w_c" | "h_a" | "h_b" | "h_c" => Some(2.0 * radius_m * 1e3),
                _ => None,
            },
        }
    }
}

/// A food-type plugin compiled into the binary.
pub trait FoodType: Send + Sync {
    /// The type name scenes use (`"lettuce"`).
    fn name(&self) -> &str;
    /// The plugin's version.
    fn version(&self) -> &str;
    /// The type's default specification.
    fn spec(&self) -> FoodSpec;
    /// Draws one object. The default draws `s ~ Normal(scale_mean, scale_std)`, clamped.
    fn sample(&self, spec: &FoodSpec, rng: &mut dyn rand::RngCore) -> FoodSample {
        let s = match Normal::new(spec.scale_mean, spec.scale_std) {
            Ok(n) => n.sample(rng),
            Err(_) => spec.scale_mean,
        };
        FoodSample::at_scale(spec, s.clamp(spec.scale_min, spec.scale_max))
    }
}

/// The food types a cell can use.
#[derive(Clone, Default)]
pub struct FoodRegistry {
    types: Vec<Arc<dyn FoodType>>,
}

impl FoodRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a food type (a later one with the same name replaces the earlier).
    pub fn register(&mut self, food: Arc<dyn FoodType>) -> &mut Self {
        self.types.retain(|t| t.name() != food.name());
        self.types.push(food);
        self
    }

    /// Looks a type up by name.
    pub fn get(&self, name: &str) -> Option<Arc<dyn FoodType>> {
        self.types.iter().find(|t| t.name() == name).cloned()
    }

    /// Names of every registered type.
    pub fn names(&self) -> Vec<String> {
        self.types.iter().map(|t| t.name().to_owned()).collect()
    }
}
