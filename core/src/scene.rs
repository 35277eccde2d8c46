//! Scene files: the RON description of one cell and its experiment.
//!
//! A scene is validated completely before anything runs: syntax and type errors come from the
//! RON parser with their position, and every value check afterwards is located in the file by
//! the path of its field, so each problem prints as `file:line:col: what is wrong, what was
//! expected`. Paths inside a scene (the URDF) resolve relative to the scene file.
//!
//! ```
//! let scene = liftcell_core::scene::Scene::from_str_at(
//!     include_str!("../../scenes/lettuce_sim.ron"),
//!     std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/lettuce_sim.ron")),
//! ).unwrap();
//! assert_eq!(scene.experiment.episodes, 300);
//! ```

use crate::afferents::AfferentOptions;
use crate::control::{ControllerConfig, LoadRelease};
use crate::error::{SceneError, SceneIssue};
use crate::hand::{NUM_JOINTS, PadCalibration};
use crate::learn::{Discretiser, LearnerConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where the simulation puts each episode's object (SPEC §7: "placed between the open
/// fingers").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Placement {
    /// Midway between the distal pad centres of the open (pre-grasp) hand.
    #[default]
    OpenHand,
    /// Midway between the distal pad centres where the closing fingers will meet an object
    /// of this width.
    PinchPoint,
}

/// Settings of the rapier simulation backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// Physics rate, Hz; a multiple of the control rate.
    pub physics_hz: f64,
    /// Velocity solver iterations per physics step.
    pub solver_iterations: usize,
    /// Natural frequency of the contact constraint, Hz (rapier's `contact_softness`):
    /// stiffer contacts sink less into the object.
    pub contact_natural_frequency_hz: f64,
    /// Stiffness of the simulated joint servos (the SDH's own position loop), N·m/rad.
    pub servo_stiffness_nm_per_rad: f64,
    /// Damping of the joint servos, N·m·s/rad.
    pub servo_damping_nms_per_rad: f64,
    /// Torque limit of the proximal and distal joint motors, N·m.
    pub max_joint_torque_nm: f64,
    /// Stiffness of a joint commanded to hold still (zero velocity), N·m/rad: the SDH's
    /// gears are self-locking, so a holding joint is far stiffer than a moving one.
    #[serde(default = "default_holding_stiffness")]
    pub holding_stiffness_nm_per_rad: f64,
    /// Torque a holding joint resists before it slips, N·m.
    #[serde(default = "default_holding_torque")]
    pub holding_torque_nm: f64,
    /// Fuse the joints a pinch never moves (base rotation, thumb) at their pre-grasp angle
    /// instead of simulating their servos: half the joint constraints, about twice as fast,
    /// but a stiffer hand (the base servos' compliance is gone), which changes the pinch.
    #[serde(default)]
    pub lock_idle_joints: bool,
    /// Where the object is placed.
    #[serde(default)]
    pub placement: Placement,
    /// Radius of the distal (fingertip) pads' curved sensing face, mm; `None` = flat pads.
    /// The DSA fingertip pad curves toward the tip; a curved face keeps the contact normal
    /// level as the distal link tilts, instead of wedging the object out of the pinch.
    #[serde(default)]
    pub distal_pad_radius_mm: Option<f64>,
    /// Width of the pad's elastic skin over which pressure spreads, mm: texels within this
    /// distance of the object surface share the contact force.
    pub pad_skin_mm: f64,
    /// Standard gravity, m/s².
    pub gravity_m_s2: f64,
}

fn default_holding_stiffness() -> f64 {
    600.0
}

fn default_holding_torque() -> f64 {
    20.0
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            physics_hz: 240.0,
            solver_iterations: 16,
            contact_natural_frequency_hz: 100.0,
            servo_stiffness_nm_per_rad: 150.0,
            servo_damping_nms_per_rad: 0.4,
            max_joint_torque_nm: 6.0,
            holding_stiffness_nm_per_rad: default_holding_stiffness(),
            holding_torque_nm: default_holding_torque(),
            lock_idle_joints: false,
            placement: Placement::OpenHand,
            distal_pad_radius_mm: Some(60.0),
            pad_skin_mm: 3.0,
            gravity_m_s2: 9.81,
        }
    }
}

/// Which backend drives the hand: the only line that changes between simulation and the
/// real cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BackendConfig {
    /// The rapier simulation.
    Sim(SimSettings),
}

/// The hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandConfig {
    /// URDF of the hand, relative to the scene file.
    pub urdf: PathBuf,
    /// Pre-grasp posture θ(0), thesis order, rad (SPEC §2): seven angles.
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
    /// Intel RealSense D435, 640×480 depth (the simulated cell, SPEC §7).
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
            // Asus Xtion (the real cell): 58°×45°, usable range 0.8–3.5 m (SPEC §7).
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
    /// Vision pipeline parameters (SPEC §3 defaults).
    #[serde(default)]
    pub vision: crate::vision::VisionParams,
}

/// The food feed: which food type, and any of its spec overridden.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FoodConfig {
    /// Registered food type name.
    #[serde(rename = "type")]
    pub food_type: String,
    /// Override: mass at scale 1, kg.
    #[serde(default)]
    pub mass_kg: Option<f64>,
    /// Override: friction coefficient.
    #[serde(default)]
    pub friction: Option<f64>,
    /// Override: cylinder radius at scale 1, mm.
    #[serde(default)]
    pub radius_mm: Option<f64>,
    /// Override: cylinder length at scale 1, mm.
    #[serde(default)]
    pub length_mm: Option<f64>,
    /// Override: mean of the scale distribution.
    #[serde(default)]
    pub scale_mean: Option<f64>,
    /// Override: standard deviation of the scale distribution.
    #[serde(default)]
    pub scale_std: Option<f64>,
    /// Override: largest grasp force ever commanded, N.
    #[serde(default)]
    pub max_grasp_force_n: Option<f64>,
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
    /// Moving-average window of the success rate (SPEC §8: 30).
    pub success_window: usize,
}

/// One cell and its experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A name for reports.
    pub name: String,
    /// The backend.
    pub backend: BackendConfig,
    /// The hand.
    pub hand: HandConfig,
    /// The camera.
    pub camera: CameraConfig,
    /// The food feed.
    pub food: FoodConfig,
    /// Where visual features come from.
    pub features: FeatureSource,
    /// The grasp controller.
    pub controller: ControllerConfig,
    /// Afferent options.
    #[serde(default)]
    pub afferents: AfferentOptions,
    /// The learner.
    pub learner: LearnerConfig,
    /// The experiment.
    pub experiment: ExperimentConfig,
    /// The scene file this was read from (set by the loader, not written in the file).
    #[serde(skip)]
    pub source: PathBuf,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            issues: vec![SceneIssue { file: path.to_owned(), line: 1, col: 1, message: format!("cannot read scene: {e}") }],
        })?;
        Self::from_str_at(&text, path)
    }

    /// Parses and validates scene text that lives at `path` (for relative paths and messages).
    pub fn from_str_at(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let mut scene: Scene = ron::Options::default().from_str(text).map_err(|e| SceneError {
            issues: vec![SceneIssue {
                file: path.to_owned(),
                line: e.span.start.line.max(1),
                col: e.span.start.col.max(1),
                message: describe_ron_error(&e.code),
            }],
        })?;
        scene.source = path.to_owned();
        let issues: Vec<SceneIssue> = scene
            .check()
            .into_iter()
            .map(|(field, message)| {
                let (line, col) = locate(text, &field);
                SceneIssue { file: path.to_owned(), line, col, message: format!("{field}: {message}") }
            })
            .collect();
        if issues.is_empty() { Ok(scene) } else { Err(SceneError { issues }) }
    }

    /// The URDF path resolved against the scene file's folder.
    pub fn urdf_path(&self) -> PathBuf {
        resolve(&self.source, &self.hand.urdf)
    }

    /// The pre-grasp posture as a joint vector (validated to hold seven finite angles).
    pub fn pregrasp(&self) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.hand.pregrasp_rad.get(i).copied().unwrap_or(0.0))
    }

    /// Every value check, as `(field path, message)`.
    fn check(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mut bad = |field: &str, msg: String| out.push((field.to_owned(), msg));
        let positive = |v: f64| v.is_finite() && v > 0.0;

        let BackendConfig::Sim(sim) = &self.backend;
        if !positive(sim.physics_hz) {
            bad("backend.physics_hz", format!("must be a positive rate in Hz, got {}", sim.physics_hz));
        } else if positive(self.controller.rate_hz) {
            let ratio = sim.physics_hz / self.controller.rate_hz;
            if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() < 1.0 {
                bad("backend.physics_hz", format!("must be a whole multiple of controller.rate_hz ({}), got {}", self.controller.rate_hz, sim.physics_hz));
            }
        }
        if sim.solver_iterations == 0 {
            bad("backend.solver_iterations", "must be at least 1".into());
        }
        for (name, v) in [
            ("backend.contact_natural_frequency_hz", sim.contact_natural_frequency_hz),
            ("backend.servo_stiffness_nm_per_rad", sim.servo_stiffness_nm_per_rad),
            ("backend.max_joint_torque_nm", sim.max_joint_torque_nm),
            ("backend.holding_stiffness_nm_per_rad", sim.holding_stiffness_nm_per_rad),
            ("backend.holding_torque_nm", sim.holding_torque_nm),
            ("backend.gravity_m_s2", sim.gravity_m_s2),
        ] {
            if !positive(v) {
                bad(name, format!("must be positive, got {v}"));
            }
        }
        if !(sim.servo_damping_nms_per_rad.is_finite() && sim.servo_damping_nms_per_rad >= 0.0) {
            bad("backend.servo_damping_nms_per_rad", format!("must be ≥ 0, got {}", sim.servo_damping_nms_per_rad));
        }
        if let Some(r) = sim.distal_pad_radius_mm.filter(|r| !(r.is_finite() && *r > 25.0)) {
            bad("backend.distal_pad_radius_mm", format!("must be above 25 mm (half the pad length) or None, got {r}"));
        }
        if !(sim.pad_skin_mm.is_finite() && sim.pad_skin_mm > 0.0) {
            bad("backend.pad_skin_mm", format!("must be positive, got {}", sim.pad_skin_mm));
        }

        let urdf = self.urdf_path();
        if !urdf.is_file() {
            bad("hand.urdf", format!("no URDF file at {} (paths are relative to the scene file)", urdf.display()));
        }
        if self.hand.pregrasp_rad.len() != NUM_JOINTS {
            bad("hand.pregrasp_rad", format!("expected {NUM_JOINTS} joint angles (thesis order θ0…θ6), got {}", self.hand.pregrasp_rad.len()));
        }
        if self.hand.pregrasp_rad.iter().any(|v| !v.is_finite()) {
            bad("hand.pregrasp_rad", "every angle must be finite".into());
        }
        for (name, v) in [("camera.position_m", &self.camera.position_m), ("camera.look_at_m", &self.camera.look_at_m)] {
            if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                bad(name, format!("expected 3 finite coordinates [x, y, z] in metres, got {v:?}"));
            }
        }
        let pads = &self.hand.pads;
        for (name, v) in [
            ("hand.pads.texel_width_mm", pads.texel_width_mm),
            ("hand.pads.texel_height_mm", pads.texel_height_mm),
            ("hand.pads.pressure_pa_per_count", pads.pressure_pa_per_count),
        ] {
            if !positive(v) {
                bad(name, format!("must be positive, got {v}"));
            }
        }

        let c = &self.controller;
        for (name, v) in [
            ("controller.rate_hz", c.rate_hz),
            ("controller.v_close_rad_s", c.v_close_rad_s),
            ("controller.kv_open", c.kv_open),
            ("controller.kv_close", c.kv_close),
            ("controller.contact_lost_s", c.contact_lost_s),
            ("controller.hold_s", c.hold_s),
            ("controller.closing_timeout_s", c.closing_timeout_s),
            ("controller.opening_tolerance_rad", c.opening_tolerance_rad),
            ("controller.opening_timeout_s", c.opening_timeout_s),
            ("controller.max_joint_velocity_rad_s", c.max_joint_velocity_rad_s),
        ] {
            if !positive(v) {
                bad(name, format!("must be positive, got {v}"));
            }
        }
        if let LoadRelease::AfterSettle { tolerance, ticks } = c.load_release {
            if !positive(tolerance) || ticks == 0 {
                bad("controller.load_release", "AfterSettle needs tolerance > 0 and ticks ≥ 1".into());
            }
        }

        let f = &self.food;
        for (name, v) in [
            ("food.mass_kg", f.mass_kg),
            ("food.radius_mm", f.radius_mm),
            ("food.length_mm", f.length_mm),
            ("food.scale_mean", f.scale_mean),
            ("food.max_grasp_force_n", f.max_grasp_force_n),
        ] {
            if let Some(v) = v.filter(|v| !positive(*v)) {
                bad(name, format!("must be positive, got {v}"));
            }
        }
        for (name, v) in [("food.friction", f.friction), ("food.scale_std", f.scale_std)] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                bad(name, format!("must be ≥ 0, got {v}"));
            }
        }

        let l = &self.learner;
        if l.actions.n < 2 {
            bad("learner.actions.n", format!("needs at least 2 actions, got {}", l.actions.n));
        }
        if !(l.actions.min_n.is_finite() && l.actions.max_n.is_finite() && l.actions.min_n >= 0.0 && l.actions.min_n < l.actions.max_n) {
            bad("learner.actions", format!("force range must satisfy 0 ≤ min_n < max_n, got [{}, {}]", l.actions.min_n, l.actions.max_n));
        }
        if let Some(max) = f.max_grasp_force_n {
            if l.actions.max_n > max {
                bad("learner.actions.max_n", format!("{} N exceeds the food's max_grasp_force_n ({max} N)", l.actions.max_n));
            }
        }
        let bins_issue = |d: &Discretiser| -> Option<String> {
            if d.bins == 0 {
                Some("a discretisation needs at least 1 bin".into())
            } else if !(d.min.is_finite() && d.max.is_finite() && d.min < d.max) {
                Some(format!("range must satisfy min < max, got [{}, {}]", d.min, d.max))
            } else {
                None
            }
        };
        for (field, d) in [("learner.grasp_force", &l.grasp_force), ("learner.disturbance", &l.disturbance)] {
            if let Some(msg) = bins_issue(d) {
                bad(field, msg);
            }
        }
        if l.features.is_empty() {
            bad("learner.features", "needs at least one visual feature".into());
        }
        for ft in &l.features {
            if let Some(msg) = bins_issue(&ft.bins) {
                bad("learner.features", format!("feature `{}`: {msg}", ft.name));
            }
            if !["l_a", "w_a", "w_b", "w_c", "h_a", "h_b", "h_c"].contains(&ft.name.as_str()) {
                bad("learner.features", format!("unknown feature `{}`, expected one of l_a, w_a, w_b, w_c, h_a, h_b, h_c", ft.name));
            }
        }
        for (name, v, lo, hi) in [
            ("learner.alpha0", l.alpha0, 0.0, 1.0),
            ("learner.alpha", l.alpha, 0.0, 1.0),
            ("learner.c_alpha", l.c_alpha, 0.0, 1.0),
            ("learner.epsilon0", l.epsilon0, 0.0, 1.0),
            ("learner.epsilon", l.epsilon, 0.0, 1.0),
            ("learner.c_epsilon", l.c_epsilon, 0.0, 1.0),
            ("learner.gamma", l.gamma, 0.0, 1.0),
            ("learner.lambda", l.lambda, 0.0, 1.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                bad(name, format!("must be in [{lo}, {hi}], got {v}"));
            }
        }
        if l.n_inner_entries() > 50_000_000 {
            bad("learner", format!("the inner table would have {} entries; at most 50,000,000", l.n_inner_entries()));
        }

        let e = &self.experiment;
        if e.rollouts == 0 {
            bad("experiment.rollouts", "must be at least 1".into());
        }
        if e.episodes == 0 {
            bad("experiment.episodes", "must be at least 1".into());
        }
        if e.success_window == 0 {
            bad("experiment.success_window", "must be at least 1".into());
        }
        out
    }
}

/// Resolves `relative` against the folder of `file`.
pub fn resolve(file: &Path, relative: &Path) -> PathBuf {
    if relative.is_absolute() {
        relative.to_owned()
    } else {
        file.parent().unwrap_or(Path::new(".")).join(relative)
    }
}

fn describe_ron_error(code: &ron::Error) -> String {
    match code {
        ron::Error::NoSuchStructField { expected, found, outer } => format!(
            "unknown field `{found}`{}, expected one of: {}",
            outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default(),
            expected.join(", ")
        ),
        ron::Error::MissingStructField { field, outer } => format!(
            "missing field `{field}`{}",
            outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default()
        ),
        other => other.to_string(),
    }
}

/// Finds the line and column of a dotted field path (`learner.actions.max_n`) in RON text:
/// each segment is searched for as `name:` after the previous one. Falls back to the deepest
/// segment found, then to the top of the file.
fn locate(text: &str, path: &str) -> (usize, usize) {
    let mut from = 0;
    for segment in path.split('.') {
        match find_key(&text[from..], segment) {
            Some(at) => from += at,
            None => break,
        }
    }
    let before = &text[..from];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(from, |nl| from - nl - 1) + 1;
    (line, col)
}

fn find_key(text: &str, key: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut start = 0;
    while let Some(pos) = text[start..].find(key) {
        let at = start + pos;
        let end = at + key.len();
        let boundary_before = at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
        let rest = text[end..].trim_start();
        let is_key = rest.starts_with(':') && !rest.starts_with("::");
        if boundary_before && is_key {
            return Some(at);
        }
        start = end;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_fields() {
        let text = "Scene(\n  learner: (\n    actions: (n: 20, min_n: 1.5, max_n: 30.0),\n  ),\n)";
        assert_eq!(locate(text, "learner.actions.max_n"), (3, 34));
        assert_eq!(locate(text, "learner"), (2, 3));
    }

    #[test]
    fn keys_need_a_word_boundary() {
        assert_eq!(find_key("alpha0: 1, alpha: 2", "alpha"), Some(11));
    }
}
