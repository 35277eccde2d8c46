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

pub mod backend_section;
pub mod camera;
mod checks;
pub mod compose;
pub mod feed;
pub mod plugins;
mod ron_errors;

pub use backend_section::BackendSection;
pub use camera::*;
pub use feed::*;
pub use plugins::{find_plugin, plugin_dirs};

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
use ron_errors::ron_message;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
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
    /// The hand on an arm, for pick-and-place (absent: the fixed-frame cell; docs/arm.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<crate::arm::config::ArmConfig>,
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
        if let Some(arm) = &mut scene.arm {
            arm.urdf = resolve(composed.origin_of("arm.urdf"), &arm.urdf);
        }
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

    /// An issue located at a field of the scene.
    pub fn issue_at(&self, field: &str, message: String) -> SceneIssue {
        let (file, line, col) = self.composed.locate(field);
        SceneIssue { file, line, col, message }
    }

    /// The URDF path (resolved against the file that named it).
    pub fn urdf_path(&self) -> PathBuf {
        self.hand.urdf.clone()
    }

    /// The pre-grasp posture as a joint vector (validated to hold seven finite angles).
    pub fn pregrasp(&self) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.hand.pregrasp_rad.get(i).copied().unwrap_or(0.0))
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
