//! The food feed: the types a scene lists, their overrides, and the feed resolved against
//! the registry (each type's spec checked and its learner configured).

use super::*;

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

impl Scene {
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
}
