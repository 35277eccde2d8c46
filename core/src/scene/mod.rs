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
use crate::error::{SceneError, SceneIssue};
use crate::food::{BodyKind, Compliance, FoodLearning, FoodRegistry, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution, SoftBody};
use crate::hand::{NUM_JOINTS, PadCalibration};
use crate::learn::{Algorithm, InnerTies, LearnerConfig, TraceCut};
use crate::vision::VisionParams;
use compose::Composed;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the simulation puts each episode's object (docs/design.md §7: "placed between the open
/// fingers").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Placement {
    /// Midway between the distal pad centres of the open (pre-grasp) hand.
    #[default]
    OpenHand,
    /// Midway between the distal pad centres where the closing fingers will meet an object
    /// of this width (the proximal joints swept closed from the pre-grasp posture).
    PinchPoint,
    /// Midway between the distal pad faces in the posture where the pads are parallel and the
    /// object's width apart: where a hand closing with `controller.preshape: ParallelPads`
    /// meets it (the real cell's support puts the object there).
    ParallelPinch,
}

/// Settings of the rapier simulation backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// Physics rate, Hz; a multiple of the control rate.
    pub physics_hz: f64,
    /// Velocity solver iterations per physics step.
    pub solver_iterations: usize,
    /// Solver iterations of a step in which the object touches no part of the hand (the
    /// fingers closing through air, opening after a drop): the joints alone converge in a
    /// few, and a third of an episode's steps are such (capped by `solver_iterations`).
    #[serde(default = "default_free_iterations")]
    pub free_solver_iterations: usize,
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
    /// Reflected rotor inertia of each joint's drive (the "armature"), kg·m², added to every
    /// moving link: the SDH's geared motors make its joints far heavier than the links alone.
    /// A heavier joint is slower to ring, so the solver needs fewer iterations. Without it
    /// the light URDF links cannot carry the motors' torque through a pinch of a heavy
    /// object: the grip saturates near 8 N whatever is asked (README "The simulated hand").
    #[serde(default = "default_armature")]
    pub armature_kg_m2: f64,
    /// Fuse the joints a pinch never moves (base rotation, thumb) at their pre-grasp angle
    /// instead of simulating their servos: half the joint constraints, about twice as fast; the
    /// hand is then as stiff there as the SDH's self-locking gears (the default cell does this).
    #[serde(default)]
    pub lock_idle_joints: bool,
    /// The solver's length scale, m (rapier's `length_unit`): its slop (0.5 % of it), contact
    /// prediction distance (2 %) and corrective velocities scale with it. rapier is tuned for
    /// metre-sized bodies; a hand pinching 5–15 cm food wants 0.1 m, where the solver lets a
    /// pad sink at most 0.5 mm into the object before it pushes back.
    #[serde(default = "default_length_unit")]
    pub length_unit_m: f64,
    /// Warm-start the joint constraints with last step's impulses (rapier's
    /// `warmstart_joints`): the finger chains converge in fewer iterations.
    #[serde(default)]
    pub warmstart_joints: bool,
    /// Where the object is placed.
    #[serde(default)]
    pub placement: Placement,
    /// Radius of the distal (fingertip) pads' curved sensing face, mm; `None` = flat pads.
    /// The DSA fingertip pad curves toward the tip; a curved face keeps the contact normal
    /// level as the distal link tilts, instead of wedging the object out of the pinch.
    #[serde(default)]
    pub distal_pad_radius_mm: Option<f64>,
    /// The curved fingertip pad is domed (a spherical cap of `distal_pad_radius_mm`, curved
    /// across the finger too) instead of a cylinder across the finger. A cylinder meets a
    /// lying cylinder along a line whose contact points rapier picks at one end or the other
    /// from step to step: the object then tips about the pinch axis and slips at forces up to
    /// 20 % above its friction limit, and whether a force holds stops being monotone. A dome
    /// touches it at one point on the pinch axis through the object's centre (measured:
    /// README "The simulated hand").
    #[serde(default)]
    pub distal_pad_dome: bool,
    /// Width of the pad's elastic skin over which pressure spreads, mm: texels within this
    /// distance of the object surface share the contact force.
    pub pad_skin_mm: f64,
    /// Standard gravity, m/s².
    pub gravity_m_s2: f64,
}

fn default_holding_stiffness() -> f64 {
    600.0
}

fn default_free_iterations() -> usize {
    2
}

fn default_holding_torque() -> f64 {
    20.0
}

/// 0.001 kg·m²: the order of the SDH drives' reflected rotor inertia (a small DC motor's
/// rotor through its high-ratio gear); 0.0005–0.005 give the same grip (measured).
fn default_armature() -> f64 {
    0.001
}

fn default_length_unit() -> f64 {
    0.1
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            physics_hz: 240.0,
            solver_iterations: 16,
            free_solver_iterations: default_free_iterations(),
            contact_natural_frequency_hz: 100.0,
            servo_stiffness_nm_per_rad: 150.0,
            servo_damping_nms_per_rad: 0.4,
            max_joint_torque_nm: 6.0,
            holding_stiffness_nm_per_rad: default_holding_stiffness(),
            holding_torque_nm: default_holding_torque(),
            armature_kg_m2: default_armature(),
            lock_idle_joints: false,
            length_unit_m: default_length_unit(),
            warmstart_joints: false,
            placement: Placement::OpenHand,
            distal_pad_radius_mm: Some(60.0),
            distal_pad_dome: true,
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
    /// The real SCHUNK SDH2 hand and its DSACON32m tactile controller (or the emulator).
    Sdh(SdhSettings),
}

impl BackendConfig {
    /// Gravity the cell's friction limits use, m/s².
    pub fn gravity_m_s2(&self) -> f64 {
        match self {
            BackendConfig::Sim(s) => s.gravity_m_s2,
            BackendConfig::Sdh(_) => 9.81,
        }
    }
}

/// Where a controller is connected.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Endpoint {
    /// TCP (the SDH2 on port 23, the DSACON32m on port 13000).
    Tcp {
        /// Host address (no default: it always comes from the scene).
        host: String,
        /// Port.
        port: u16,
    },
    /// RS232 at 115200 8N1.
    Serial {
        /// Device (`/dev/ttyUSB0`, `COM3`).
        path: String,
    },
}

/// Which of the SDH2's wire protocols the driver speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SdhProtocol {
    /// The binary protocol (the vendor library's default for the per-tick commands).
    #[default]
    Binary,
    /// The ASCII line protocol.
    Ascii,
}

/// The SDH2's joint controller type (`con`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SdhController {
    /// 0: pose.
    Pose,
    /// 1: velocity.
    Velocity,
    /// 2: velocity with acceleration (what the thesis's real-world gains need).
    VelocityAcceleration,
}

/// How the driver paces its ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Timing {
    /// Wall-clock ticks at the control rate (the real hand).
    #[default]
    RealTime,
    /// One emulator physics tick per host tick, as fast as both can go (the emulator started
    /// with `--lockstep`): a learning run against the emulator in simulation time.
    Lockstep,
}

/// Who puts each episode's object between the fingers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Operator {
    /// A person: the run waits for Enter after saying which object to place.
    Manual,
    /// The emulator's world port places the episode's object.
    Emulator {
        /// The emulator's world-control port (127.0.0.1).
        port: u16,
    },
}

/// Settings of the real-hand backend (docs/sdh_protocol.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdhSettings {
    /// The hand controller's link.
    pub hand: Endpoint,
    /// The tactile controller's link.
    pub tactile: Endpoint,
    /// Wire protocol for the per-tick commands.
    #[serde(default)]
    pub protocol: SdhProtocol,
    /// Joint controller type.
    pub controller: SdhController,
    /// Tick pacing.
    #[serde(default)]
    pub timing: Timing,
    /// Who places the objects.
    pub operator: Operator,
    /// Dead-man time: with no command for this long the driver commands zero velocity, ms.
    pub dead_man_ms: u64,
    /// After the stop, power the axes off this much later if the loop is still silent, ms.
    pub power_off_ms: u64,
    /// How long to wait for a reply before a retry, ms.
    pub reply_timeout_ms: u64,
    /// Velocity limit per firmware axis, °/s (the firmware's `vlim` may be lower).
    pub max_velocity_deg_s: Vec<f64>,
    /// Acceleration limit per firmware axis, °/s².
    pub max_acceleration_deg_s2: Vec<f64>,
    /// Motor current limit for moving and gripping, A (0–1).
    pub current_limit_a: f64,
    /// Gain of the driver's position loop (opening back to the pre-grasp in a velocity
    /// controller mode): velocity = gain × angle error, 1/s.
    pub position_gain_per_s: f64,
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
    pub learning: Option<FoodLearning>,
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

/// The learner's algorithm and parameters (thesis table 7-4). The discretisation ranges come
/// from each food type ([`FoodLearning`]), so a mixed cell learns one pair of value functions
/// per type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSettings {
    /// Which algorithm.
    pub algorithm: Algorithm,
    /// Extra actions above the initial one the inner loop may take (`n_adapt`).
    pub n_adapt: usize,
    /// Outer learning rate α0.
    pub alpha0: f64,
    /// Inner learning rate α.
    pub alpha: f64,
    /// Per-episode learning-rate decay `c_α`.
    pub c_alpha: f64,
    /// Outer greedy probability ε0.
    pub epsilon0: f64,
    /// Inner greedy probability ε.
    pub epsilon: f64,
    /// Per-episode decay `c_ε` of `1 − ε`.
    pub c_epsilon: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Trace decay λ.
    pub lambda: f64,
    /// Initial value of every outer entry.
    pub q0_init: f64,
    /// Initial value of every inner entry.
    pub q_init: f64,
    /// Trace cutting after exploration.
    #[serde(default)]
    pub trace_cut: TraceCut,
    /// Which tied action the inner loop takes: `Lowest` (default), `Random` or `Middle`.
    #[serde(default)]
    pub inner_ties: InnerTies,
    /// Reward penalty for a held but damaged object (outer reward and terminal inner reward;
    /// 0 = off, the thesis's rewards).
    #[serde(default)]
    pub damage_penalty: f64,
}

impl LearnerSettings {
    /// The full learner configuration for one food type's ranges.
    pub fn for_food(&self, l: &FoodLearning) -> LearnerConfig {
        LearnerConfig {
            algorithm: self.algorithm,
            actions: l.actions,
            n_adapt: self.n_adapt,
            features: l.features.clone(),
            grasp_force: l.grasp_force,
            disturbance: l.disturbance,
            alpha0: self.alpha0,
            alpha: self.alpha,
            c_alpha: self.c_alpha,
            epsilon0: self.epsilon0,
            epsilon: self.epsilon,
            c_epsilon: self.c_epsilon,
            gamma: self.gamma,
            lambda: self.lambda,
            q0_init: self.q0_init,
            q_init: self.q_init,
            trace_cut: self.trace_cut,
            inner_ties: self.inner_ties,
            damage_penalty: self.damage_penalty,
        }
    }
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
}

/// One cell and its experiment.
#[derive(Debug, Clone, Serialize, Deserialize)]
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

impl Scene {
    /// Reads, composes and checks a scene file (everything but the food types, which need a
    /// registry: see [`Scene::load_with_feed`]).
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

    /// Reads and checks a scene and resolves its feed against `registry` (loading the
    /// plugins it lists): every problem of the file and of its food types, reported together.
    pub fn load_with_feed(path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let composed = Composed::load(path).map_err(|issues| SceneError { issues })?;
        Self::composed_with_feed(composed, path, registry)
    }

    /// [`Scene::load_with_feed`] on scene text that lives at `path` (the scene-loader fuzz
    /// target and its bounded run in the test suite feed it arbitrary text).
    pub fn from_str_with_feed(text: &str, path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let composed = Composed::from_str_at(text, path).map_err(|issues| SceneError { issues })?;
        Self::composed_with_feed(composed, path, registry)
    }

    fn composed_with_feed(composed: Composed, path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let scene = Self::parse(composed, path)?;
        let mut issues = scene.value_issues();
        let feed = scene.resolve_feed_issues(registry, &mut issues);
        if issues.is_empty() { Ok((scene, feed)) } else { Err(SceneError { issues }) }
    }

    fn from_composed(composed: Composed, path: &Path) -> Result<Scene, SceneError> {
        let scene = Self::parse(composed, path)?;
        let issues = scene.value_issues();
        if issues.is_empty() { Ok(scene) } else { Err(SceneError { issues }) }
    }

    fn parse(composed: Composed, path: &Path) -> Result<Scene, SceneError> {
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let mut scene: Scene = options.from_str(&composed.text).map_err(|e| {
            let (line, col) = (e.span.start.line.max(1), e.span.start.col.max(1));
            let (file, l, c) = composed.position_of_line_col(line, col);
            // From one character before the stop: the sign of `-1`, the `1` of `1.5`.
            let message = describe_ron_error(&e.code, composed.text_at_line_col(line, col.saturating_sub(1).max(1)));
            // Type errors name the field they are in; unknown/missing-field errors say it.
            let message = match (&e.code, composed.field_path_at_line_col(line, col)) {
                (ron::Error::NoSuchStructField { .. } | ron::Error::MissingStructField { .. } | ron::Error::DuplicateStructField { .. }, _) | (_, None) => message,
                (_, Some(field)) => format!("{field}: {message}"),
            };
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
        scene.composed = Arc::new(composed);
        Ok(scene)
    }

    fn value_issues(&self) -> Vec<SceneIssue> {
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

    fn resolve_feed_issues(&self, registry: &mut FoodRegistry, issues: &mut Vec<SceneIssue>) -> Vec<FeedType> {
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
                issues.push(self.issue_at(
                    "food.types",
                    format!("food.types[{i}]: unknown food type `{}`, registered: {}", entry.food_type, registry.names().join(", ")),
                ));
                continue;
            };
            let spec = entry.apply(food.spec());
            for (field, message) in spec.check(&format!("food.types[{i}]")) {
                issues.push(self.issue_at(&field, format!("{field}: {message} (type `{}`)", entry.food_type)));
            }
            let learner = self.learner.for_food(&spec.learning);
            if learner.n_inner_entries() > 50_000_000 {
                issues.push(self.issue_at(
                    "food.types",
                    format!("food.types[{i}]: the inner table would have {} entries; at most 50,000,000", learner.n_inner_entries()),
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
    fn check(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mut bad = |field: &str, msg: String| out.push((field.to_owned(), msg));
        let positive = |v: f64| v.is_finite() && v > 0.0;

        match &self.backend {
            BackendConfig::Sim(sim) => check_sim(sim, self.controller.rate_hz, &mut bad),
            BackendConfig::Sdh(sdh) => {
                check_sdh(sdh, &mut bad);
                if self.features == FeatureSource::Vision {
                    bad("features", "the SDH backend has no camera driver yet: use GroundTruth (the object placed by the operator) until one lands".into());
                }
            }
        }
        let _ = positive;
        let urdf = self.urdf_path();
        if !urdf.is_file() {
            bad("hand.urdf", format!("no URDF file at {} (paths are relative to the file that names them)", urdf.display()));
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
        for (name, v) in [("hand.pads.texel_width_mm", pads.texel_width_mm), ("hand.pads.texel_height_mm", pads.texel_height_mm)] {
            if !positive(v) {
                bad(name, format!("must be positive, got {v}"));
            }
        }
        // The same bound as `sdh-emulator --pa-per-count`.
        if let Some(m) = crate::limits::PAD_PA_PER_COUNT.check(pads.pressure_pa_per_count) {
            bad("hand.pads.pressure_pa_per_count", m);
        }

        let c = &self.controller;
        if let Some(m) = crate::limits::CONTROL_RATE_HZ.check(c.rate_hz) {
            bad("controller.rate_hz", m);
        }
        for (name, v) in [
            ("controller.hold_s", c.hold_s),
            ("controller.closing_timeout_s", c.closing_timeout_s),
            ("controller.contact_lost_s", c.contact_lost_s),
            ("controller.opening_timeout_s", c.opening_timeout_s),
        ] {
            if let Some(m) = crate::limits::DURATION_S.check(v) {
                bad(name, m);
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
                bad(name, format!("must be positive, got {v}"));
            }
        }
        if let LoadRelease::AfterSettle { tolerance, ticks } = c.load_release
            && (!positive(tolerance) || ticks == 0) {
                bad("controller.load_release", "AfterSettle needs tolerance > 0 and ticks ≥ 1".into());
            }
        if c.preshape == crate::control::Preshape::ParallelPads
            && urdf.is_file()
            && let Err(e) = crate::kinematics::HandKinematics::cached(&urdf)
        {
            bad("controller.preshape", format!("ParallelPads needs the hand's kinematics: {e}"));
        }
        if let BackendConfig::Sim(sim) = &self.backend
            && sim.placement == Placement::ParallelPinch
            && c.preshape != crate::control::Preshape::ParallelPads
        {
            bad("backend.placement", "ParallelPinch places the object where parallel pads meet it: it needs `controller: (preshape: ParallelPads)`".into());
        }

        if self.food.types.is_empty() {
            bad("food.types", "the feed needs at least one food type".into());
        }
        for (i, t) in self.food.types.iter().enumerate() {
            if !(t.weight.is_finite() && t.weight > 0.0) {
                bad(&format!("food.types[{i}].weight"), format!("must be positive, got {}", t.weight));
            }
            if self.food.types[..i].iter().any(|u| u.food_type == t.food_type) {
                bad(&format!("food.types[{i}]"), format!("`{}` is listed twice", t.food_type));
            }
        }

        let l = &self.learner;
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
        if !(l.damage_penalty.is_finite() && l.damage_penalty >= 0.0) {
            bad("learner.damage_penalty", format!("must be ≥ 0 (0 = off), got {}", l.damage_penalty));
        }
        for (name, v) in [("learner.q0_init", l.q0_init), ("learner.q_init", l.q_init)] {
            if let Some(m) = crate::limits::Q_INIT.check(v) {
                bad(name, m);
            }
        }
        if l.n_adapt > 1000 {
            bad("learner.n_adapt", format!("must be within [0, 1000] actions (it is capped by the food's action count anyway), got {}", l.n_adapt));
        }

        let e = &self.experiment;
        if let Some(m) = crate::limits::ROLLOUTS.check_count(e.rollouts as u64) {
            bad("experiment.rollouts", m);
        }
        if let Some(m) = crate::limits::EPISODES.check_count(e.episodes as u64) {
            bad("experiment.episodes", m);
        }
        if let Some(m) = crate::limits::check_study_size(e.rollouts as u64, e.episodes as u64) {
            bad("experiment", m);
        }
        if e.success_window == 0 {
            bad("experiment.success_window", "must be at least 1".into());
        }
        out
    }
}

/// Checks of the simulation backend's settings.
fn check_sim(sim: &SimSettings, rate_hz: f64, bad: &mut impl FnMut(&str, String)) {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    use crate::limits;
    if let Some(m) = limits::PHYSICS_RATE_HZ.check(sim.physics_hz) {
            bad("backend.physics_hz", m);
        } else if positive(rate_hz) {
            let ratio = sim.physics_hz / rate_hz;
            if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() < 1.0 {
                bad("backend.physics_hz", format!("must be a whole multiple of controller.rate_hz ({}), got {}", rate_hz, sim.physics_hz));
            }
        }
        if let Some(m) = limits::SOLVER_ITERATIONS.check_count(sim.solver_iterations as u64) {
            bad("backend.solver_iterations", m);
        }
        if let Some(m) = limits::SOLVER_ITERATIONS.check_count(sim.free_solver_iterations as u64) {
            bad("backend.free_solver_iterations", m);
        }
        for (name, v) in [
            ("backend.contact_natural_frequency_hz", sim.contact_natural_frequency_hz),
            ("backend.servo_stiffness_nm_per_rad", sim.servo_stiffness_nm_per_rad),
            ("backend.max_joint_torque_nm", sim.max_joint_torque_nm),
            ("backend.holding_stiffness_nm_per_rad", sim.holding_stiffness_nm_per_rad),
            ("backend.holding_torque_nm", sim.holding_torque_nm),
            ("backend.gravity_m_s2", sim.gravity_m_s2),
            ("backend.length_unit_m", sim.length_unit_m),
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

}

/// Checks of the real-hand backend's settings: limits inside the SDH's own (docs/sdh_protocol.md §1).
fn check_sdh(sdh: &SdhSettings, bad: &mut impl FnMut(&str, String)) {
    for (name, e) in [("backend.hand", &sdh.hand), ("backend.tactile", &sdh.tactile)] {
        match e {
            Endpoint::Tcp { host, port } => {
                if host.trim().is_empty() {
                    bad(name, "a TCP endpoint needs a host address".into());
                }
                if *port == 0 {
                    bad(name, "port 0 is not a port".into());
                }
            }
            Endpoint::Serial { path } if path.trim().is_empty() => bad(name, "a serial endpoint needs a device path".into()),
            Endpoint::Serial { .. } => {}
        }
    }
    const VELOCITY: [f64; 7] = [80.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0];
    const ACCELERATION: [f64; 7] = [5000.0, 400.0, 1500.0, 400.0, 1500.0, 400.0, 1500.0];
    for (name, v, hw) in [("backend.max_velocity_deg_s", &sdh.max_velocity_deg_s, VELOCITY), ("backend.max_acceleration_deg_s2", &sdh.max_acceleration_deg_s2, ACCELERATION)] {
        if v.len() != 7 {
            bad(name, format!("expected 7 values (firmware axes 0–6), got {}", v.len()));
        } else if let Some((i, x)) = v.iter().enumerate().find(|(i, x)| !(x.is_finite() && **x > 0.0 && **x <= hw[*i])) {
            bad(name, format!("axis {i}: {x} is outside (0, {}] (the SDH's own limit)", hw[i]));
        }
    }
    if !(sdh.current_limit_a.is_finite() && sdh.current_limit_a > 0.0 && sdh.current_limit_a <= 1.0) {
        bad("backend.current_limit_a", format!("must be in (0, 1] A, got {}", sdh.current_limit_a));
    }
    if sdh.dead_man_ms == 0 || sdh.dead_man_ms > 1000 {
        bad("backend.dead_man_ms", format!("must be in 1–1000 ms, got {}", sdh.dead_man_ms));
    }
    if sdh.power_off_ms == 0 || sdh.power_off_ms > 5000 {
        bad("backend.power_off_ms", format!("must be in 1–5000 ms, got {}", sdh.power_off_ms));
    }
    if sdh.reply_timeout_ms == 0 || sdh.reply_timeout_ms > 5000 {
        bad("backend.reply_timeout_ms", format!("must be in 1–5000 ms, got {}", sdh.reply_timeout_ms));
    }
    if !(sdh.position_gain_per_s.is_finite() && sdh.position_gain_per_s > 0.0) {
        bad("backend.position_gain_per_s", format!("must be positive, got {}", sdh.position_gain_per_s));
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
            return format!("whole number out of range{}: this field takes a whole number ≥ 0 (a count or a size cannot be negative) that fits its type", if number.is_empty() { String::new() } else { format!(" ({number})") });
        }
        _ => {}
    }
    match code {
        ron::Error::NoSuchStructField { expected, found, outer } => format!(
            "unknown field `{found}`{}, expected one of: {}",
            outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default(),
            expected.join(", ")
        ),
        ron::Error::ExpectedFloat => "expected a number (e.g. 5.0)".into(),
        ron::Error::ExpectedInteger => "expected a whole number (e.g. 300)".into(),
        ron::Error::ExpectedString => "expected a string in double quotes".into(),
        ron::Error::ExpectedBoolean => "expected true or false".into(),
        ron::Error::MissingStructField { field, outer } => format!(
            "missing field `{field}`{}",
            outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default()
        ),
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

