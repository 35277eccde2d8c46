//! The backend contract: what a backend is, in one place.
//!
//! A backend turns the cell's joint commands into motion and fills the cell's sensor
//! components; nothing above it knows which backend runs. liftcell has three: the rapier
//! simulation (`liftcell-sim-rapier`), the real SDH2 with its DSACON32m pads (`liftcell-sdh`,
//! or the emulator behind it) and the replay of a recording ([`crate::replay::ReplayPlugin`]).
//!
//! # Where it runs
//! A backend adds systems to four of the cell's sets ([`crate::schedule::CellSystems`]) only,
//! every tick, in this order within the pipeline:
//!
//! | set | the backend … |
//! |---|---|
//! | `Sense` (first) | fills the hand's [`JointState`] and [`TactileFrame`]; optionally [`FoodPressure`] and the object's [`ObjectPose`]; sets [`BackendFault`] when its hardware is gone |
//! | `Act` | reads the hand's [`JointCommand`] and the [`Load`] messages, and sends them on |
//! | `Step` | advances time by one control tick (physics sub-steps, or waiting for the tick's deadline) |
//! | `Spawn` (last) | reads [`ObjectDue`] and puts that object in place; with `features: Vision`, fills the camera's [`DepthFrames`] for it |
//!
//! # What it reads
//! * The hand entity's [`JointCommand`] (`Act`): one [`crate::hand::JointMode`] per thesis
//!   joint, already through the safety clamp.
//! * [`ObjectDue`] (`Spawn`): a new episode's object, with its sample (type, size, mass,
//!   friction, tissue). Written once per episode by the cell.
//! * [`Load`] (`Act`): the controller released the load (the simulation switches gravity on,
//!   a real cell's support is taken away) or took it back at the episode's end. Written on
//!   the tick the state changes.
//! * With `arm:` in the scene, the arm entity's [`ArmCommand`] (`Act`): the trajectory point the
//!   arm must reach by the end of the tick ([`crate::cell::arm`] plans the trip). On the tick
//!   an object is due it already holds the episode's first point (`Spawn`): the backend puts
//!   the arm there with the new object, before the episode's first step.
//! * [`crate::schedule::SceneConfig`], [`crate::schedule::RolloutRng`] (the roll-out's one random
//!   stream: a backend that draws from it, as the simulated camera does, draws in `Spawn`).
//!
//! # What it writes
//! * [`JointState`] (thesis order, rad, rad/s) and [`TactileFrame`] (six pads of raw 12-bit
//!   texels in the DSA's matrix order), every tick, on the hand entity.
//! * [`FoodPressure`], when it can tell the food's own pressure (the simulation can; a real
//!   hand cannot, and the cell then uses the texels).
//! * [`ObjectPose`], on the object entity, and [`LinkPoses`], on the hand, when it knows them
//!   (the recording and the viewer show them).
//! * [`DepthFrames`] on the camera entity, at `Spawn`, stamped with the episode's generation.
//! * With `arm:`, [`ArmState`] on the arm entity (`Sense`): its joints and the palm's pose,
//!   every tick once it knows them (the simulation: from the first episode's world on, at rest
//!   at the pick until the first point arrives; then the point commanded on the tick before,
//!   reached). A backend that cannot move an arm refuses a scene that has one.
//! * [`BackendFault`] (`Sense`), once the hardware is gone: the running episode ends as
//!   `link_lost`, no new one starts, the run ends with what it has.
//!
//! * [`Gravity`]: its world's gravity (set by its installer), which the cell's friction limits
//!   use.
//!
//! # Its settings and its plugin
//! A scene selects a backend with one line, `backend: Sim((…))` or `backend: Sdh((…))`. Core
//! does not know what is inside: it keeps the section as written
//! ([`crate::scene::BackendSection`]). The [`Backend`] trait gives each backend its own
//! settings type, their checks (located at `file:line:col` like every other scene value) and
//! its plugin; [`Backends`] finds the backend a scene names, and [`BackendInstaller`] puts it
//! into each roll-out's cell. The conformance suite in `tests/backends.rs` runs the same
//! scripted episode through every backend.

use crate::error::Issues;
use crate::error::{SceneError, SceneIssue};
use crate::food::FoodRegistry;
use crate::food::FoodSample;
use crate::scene::compose::Composed;
use crate::scene::{FeedType, Scene};
use crate::schedule::CellSystems;
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use std::path::Path;

pub use crate::hand::{JointCommand, JointState, TactileFrame};

/// One point of the arm's joint trajectory: where the arm must be at the end of this control
/// tick (`time_from_start_s` into the trip), with its speeds and accelerations there. The
/// cell writes one per tick on the arm entity (`Control`); the backend reaches it over the
/// tick's time (`Act`, `Step`). Joint order: the arm URDF's chain, base outward.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointTrajectoryPoint {
    /// Time into the trip at which the point is due, s.
    pub time_from_start_s: f64,
    /// Joint angles, rad.
    pub positions_rad: Vec<f64>,
    /// Joint speeds, rad/s.
    pub velocities_rad_s: Vec<f64>,
    /// Joint accelerations, rad/s².
    pub accelerations_rad_s2: Vec<f64>,
}

/// The arm's command for this tick (`None` before the first: the arm holds still).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ArmCommand(pub Option<JointTrajectoryPoint>);

/// The arm's state as the backend reports it (`Sense`): its joints under their URDF names and
/// the pose of the hand's palm in the cell (`[x, y, z, qx, qy, qz, qw]`).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ArmState {
    /// Joint names, base outward.
    pub names: Vec<String>,
    /// Joint angles, rad.
    pub position_rad: Vec<f64>,
    /// Joint speeds, rad/s.
    pub velocity_rad_s: Vec<f64>,
    /// The palm's pose in the cell.
    pub tool_pose: [f64; 7],
}

/// A new episode's object is due (written by the cell in `Episode`, read by the backend in
/// `Spawn` of the same tick).
#[derive(Message, Debug, Clone)]
pub struct ObjectDue {
    /// The episode's generation (the same stamp [`DepthFrames::generation`] carries).
    pub generation: u64,
    /// The episode index within the roll-out.
    pub episode: usize,
    /// What to put between the fingers.
    pub sample: FoodSample,
}

/// The controller released the load onto the grip, or took it back (written by the cell in
/// `Control` on the tick the state changes, read by the backend in `Act`).
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Load {
    /// The object now hangs in the grip: gravity on, the support taken away.
    Released,
    /// The episode ended: the object is supported again (weightless in simulation).
    Supported,
}

/// A backend that lost its hardware (link gone, no replies, a controller fault) says so
/// here, in `Sense`: the cell fails the running episode ([`crate::control::EndReason::LinkLost`]),
/// starts no new one, and ends the run with what it has (records, learner state).
#[derive(Resource, Debug, Clone, Default)]
pub struct BackendFault(pub Option<String>);

/// The highest pressure on the food this tick, kPa, when the backend can tell (the
/// simulation knows the food's own contact patch); otherwise the cell uses the texels.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct FoodPressure {
    /// Peak pressure, kPa.
    pub peak_kpa: Option<f64>,
    /// Volume of the food's tissue that has yielded so far this episode, mm³ (a deformable
    /// food in simulation; `None` where the backend cannot know it).
    pub plastic_mm3: Option<f64>,
}

/// Where the episode's object is, in the cell's world frame
/// ([`crate::kinematics::palm_mount`]): position (m) and orientation as a unit quaternion
/// `[x, y, z, qx, qy, qz, qw]`, its body frame's y axis along the object's length (x across
/// it, the pinch direction when placed; z up). Written in
/// `Sense` by a backend that knows it (the simulation); `None` where it cannot (a real hand
/// with no tracker). On the object entity.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct ObjectPose(pub Option<[f64; 7]>);

/// Hand links' world poses `[x, y, z, qx, qy, qz, qw]` by URDF link name, for the links the
/// backend knows (the simulation's bodies: every moving link). The recording takes the rest
/// (links fixed to one of these, such as the pads) and, where this is empty, all of them from
/// the joint angles through the URDF's kinematics. On the hand entity, written in `Sense`.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct LinkPoses(pub Vec<(String, [f64; 7])>);

/// The camera's depth frames of the current episode (filled by the backend at `Spawn`).
#[derive(Component, Debug, Clone, Default)]
pub struct DepthFrames {
    /// Support without the object.
    pub reference: crate::vision::DepthImage,
    /// Support with the object.
    pub object: crate::vision::DepthImage,
    /// Intrinsics of both frames.
    pub intrinsics: Option<crate::vision::Intrinsics>,
    /// The episode generation these frames belong to.
    pub generation: u64,
    /// The frames' own time stamps (reference, object), ns since the Unix epoch, where a
    /// camera gave them (a ROS 2 driver's header stamps; the simulated camera has none).
    pub stamps_ns: Option<[u64; 2]>,
}

/// A person runs the cell (`operator: Manual` on a real hand): a camera source asks them to
/// clear the support before it takes the reference frame. Inserted by the backend.
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct ManualOperator;

/// Standard gravity, m/s²: what the cell's friction limits use unless the backend says
/// otherwise ([`Gravity`]).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.81;

/// The gravity the backend's world has, m/s² (the cell's friction limits, and so every
/// minimal holding force, use it). The cell starts with standard gravity; a backend's
/// installer sets its own.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct Gravity(pub f64);

impl Default for Gravity {
    fn default() -> Self {
        Self(STANDARD_GRAVITY_M_S2)
    }
}

/// Why a backend could not be built for a scene.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BackendError {
    /// The scene's `backend:` section is wrong, or names no backend this program has
    /// (located at `file:line:col`).
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// A file or value the scene names cannot be used by the backend (the simulation cannot
    /// read the hand's URDF): the scene's field, and why.
    #[error("{field}: {message}")]
    Field {
        /// The scene's field path (`hand.urdf`).
        field: String,
        /// What is wrong.
        message: String,
    },
}

impl BackendError {
    /// The error located in the scene's file: a [`BackendError::Field`] at its field.
    pub fn located(self, scene: &Scene) -> SceneError {
        match self {
            BackendError::Scene(e) => e,
            BackendError::Field { field, message } => SceneError { issues: vec![scene.issue_at(&field, format!("{field}: {message}"))] },
        }
    }
}

/// A backend a scene selects with `backend: NAME((settings…))`: a bevy plugin that keeps the
/// contract above, with its own settings type and their checks. Core knows no backend's
/// settings: it keeps the `backend:` section as written ([`crate::scene::BackendSection`]) and the backend
/// reads it. (Replay is started from a recording, not a scene:
/// [`crate::replay::ReplayPlugin::new`].)
pub trait Backend: Plugin + Clone {
    /// The scene's name for it (`Sim`, `Sdh`): the variant written in `backend:`.
    const NAME: &'static str;

    /// It drives hardware that serves one roll-out at a time: roll-outs run one after the
    /// other, and a fault ends the study (reconnecting is the user's decision). A simulation
    /// runs its roll-outs in parallel.
    const EXCLUSIVE: bool = false;

    /// The settings written inside `NAME(…)`.
    type Settings: serde::de::DeserializeOwned + serde::Serialize + Clone + std::fmt::Debug + Send + Sync + 'static;

    /// Every value check of the settings against the scene, as `(field path, message)`, the
    /// path starting with `backend.` (for example `backend.physics_hz`).
    fn check(settings: &Self::Settings, scene: &Scene) -> Issues;

    /// Builds the plugin from checked settings; an error when the backend's own files (a URDF)
    /// cannot be read.
    fn from_settings(settings: Self::Settings, scene: &Scene) -> Result<Self, BackendError>;

    /// The gravity of the backend's world, m/s².
    fn gravity_m_s2(_settings: &Self::Settings) -> f64 {
        STANDARD_GRAVITY_M_S2
    }

    /// The scene's settings for this backend, parsed and checked, every problem located at
    /// its `file:line:col`; an error too when the scene selects another backend.
    fn scene_settings(scene: &Scene) -> Result<Self::Settings, SceneError> {
        let settings: Self::Settings = scene.backend_settings(Self::NAME)?;
        let issues: Vec<SceneIssue> =
            Self::check(&settings, scene).into_iter().map(|(field, message)| scene.issue_at(&field, format!("{field}: {message}"))).collect();
        if issues.is_empty() { Ok(settings) } else { Err(SceneError { issues }) }
    }

    /// Writes `settings` into the scene's backend section, selecting this backend.
    fn set_settings(scene: &mut Scene, settings: &Self::Settings) {
        // Serialising plain settings structs into RON cannot fail.
        let _ = scene.set_backend_settings(Self::NAME, settings);
    }

    /// [`Backend::scene_settings`], then [`Backend::from_settings`].
    fn from_scene(scene: &Scene) -> Result<Self, BackendError> {
        let settings = Self::scene_settings(scene)?;
        Self::from_settings(settings, scene)
    }
}

/// Installs a backend into a cell's app: adds its systems to `Sense`, `Act`, `Step` and
/// `Spawn`, and sets its [`Gravity`]. Made once per process and used by every roll-out.
pub struct BackendInstaller {
    install: Box<dyn Fn(&mut App) + Send + Sync>,
    /// See [`Backend::EXCLUSIVE`].
    pub exclusive: bool,
    /// The backend's gravity, m/s².
    pub gravity_m_s2: f64,
}

impl BackendInstaller {
    /// An installer from a function (tests, tools that add their own systems); standard
    /// gravity, parallel roll-outs.
    pub fn new(install: impl Fn(&mut App) + Send + Sync + 'static) -> Self {
        Self { install: Box::new(install), exclusive: false, gravity_m_s2: STANDARD_GRAVITY_M_S2 }
    }

    /// The same installer for a world with this gravity, m/s².
    pub fn with_gravity(mut self, gravity_m_s2: f64) -> Self {
        self.gravity_m_s2 = gravity_m_s2;
        self
    }

    /// The same backend, then `extra` (a recorder, a probe) in the same cell.
    pub fn and_then(self, extra: impl Fn(&mut App) + Send + Sync + 'static) -> Self {
        let Self { install, exclusive, gravity_m_s2 } = self;
        Self {
            install: Box::new(move |app: &mut App| {
                install(app);
                extra(app);
            }),
            exclusive,
            gravity_m_s2,
        }
    }

    /// Installs the backend into `app`.
    pub fn install(&self, app: &mut App) {
        app.insert_resource(Gravity(self.gravity_m_s2));
        (self.install)(app);
    }
}

/// The cell's installer for a built backend plugin (cloned into every roll-out's cell).
pub fn installer<B: Backend>(backend: B) -> Box<BackendInstaller> {
    installer_with(backend, STANDARD_GRAVITY_M_S2)
}

fn installer_with<B: Backend>(backend: B, gravity_m_s2: f64) -> Box<BackendInstaller> {
    Box::new(BackendInstaller {
        install: Box::new(move |app: &mut App| {
            app.add_plugins(backend.clone());
        }),
        exclusive: B::EXCLUSIVE,
        gravity_m_s2,
    })
}

/// The backends a program knows, by name: a scene's `backend:` section is checked and built
/// by the one it names. The CLI's list is `liftcell::backends()`; a program with a third
/// backend adds it with [`Backends::with`].
#[derive(Default, Clone)]
pub struct Backends {
    entries: Vec<BackendEntry>,
}

#[derive(Clone, Copy)]
struct BackendEntry {
    name: &'static str,
    check: fn(&Scene) -> Vec<SceneIssue>,
    build: fn(&Scene) -> Result<Box<BackendInstaller>, BackendError>,
}

impl Backends {
    /// Adds backend `B`.
    pub fn with<B: Backend>(mut self) -> Self {
        fn check<B: Backend>(scene: &Scene) -> Vec<SceneIssue> {
            B::scene_settings(scene).err().map(|e| e.issues).unwrap_or_default()
        }
        fn build<B: Backend>(scene: &Scene) -> Result<Box<BackendInstaller>, BackendError> {
            let settings = B::scene_settings(scene)?;
            let gravity = B::gravity_m_s2(&settings);
            Ok(installer_with(B::from_settings(settings, scene)?, gravity))
        }
        self.entries.push(BackendEntry { name: B::NAME, check: check::<B>, build: build::<B> });
        self
    }

    /// Reads and checks a scene, its backend section with the backend it names among these,
    /// and resolves its feed against `registry` (loading the plugins it lists): every problem
    /// of the file, its backend and its food types, reported together.
    pub fn load_scene(&self, path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let composed = Composed::load(path).map_err(|issues| SceneError { issues })?;
        self.scene_with_feed(composed, path, registry)
    }

    /// [`Backends::load_scene`] on scene text that lives at `path` (the scene-loader fuzz
    /// target and its bounded run in the test suite feed it arbitrary text).
    pub fn scene_from_str(&self, text: &str, path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let composed = Composed::from_str_at(text, path).map_err(|issues| SceneError { issues })?;
        self.scene_with_feed(composed, path, registry)
    }

    fn scene_with_feed(&self, composed: Composed, path: &Path, registry: &mut FoodRegistry) -> Result<(Scene, Vec<FeedType>), SceneError> {
        let scene = Scene::parse(composed, path)?;
        let mut issues = self.check(&scene);
        issues.extend(scene.value_issues());
        let feed = scene.resolve_feed_issues(registry, &mut issues);
        if issues.is_empty() { Ok((scene, feed)) } else { Err(SceneError { issues }) }
    }

    /// The names, in the order added.
    pub fn names(&self) -> Vec<&'static str> {
        self.entries.iter().map(|e| e.name).collect()
    }

    fn entry(&self, scene: &Scene) -> Result<&BackendEntry, SceneIssue> {
        let name = scene.backend.name();
        self.entries
            .iter()
            .find(|e| e.name == name)
            .ok_or_else(|| scene.issue_at("backend", format!("backend: unknown backend `{name}`, expected one of: {}", self.names().join(", "))))
    }

    /// Every problem of the scene's backend section, located (none when it is right).
    pub fn check(&self, scene: &Scene) -> Vec<SceneIssue> {
        match self.entry(scene) {
            Ok(e) => (e.check)(scene),
            Err(issue) => vec![issue],
        }
    }

    /// The installer of the backend the scene selects.
    pub fn installer(&self, scene: &Scene) -> Result<Box<BackendInstaller>, BackendError> {
        let entry = self.entry(scene).map_err(|i| BackendError::Scene(SceneError { issues: vec![i] }))?;
        (entry.build)(scene)
    }

    /// Whether the scene selects backend `B`.
    pub fn selects<B: Backend>(scene: &Scene) -> bool {
        scene.backend.name() == B::NAME
    }
}

/// Registers the contract's messages in a cell and rotates their buffers once per tick,
/// after `Observe` (the cell's schedule is not bevy's main one, so nothing else would).
pub(crate) fn install_messages(app: &mut App) {
    app.init_resource::<Messages<ObjectDue>>().init_resource::<Messages<Load>>();
    app.add_systems(crate::schedule::Tick, rotate_messages.after(CellSystems::Observe));
}

fn rotate_messages(mut due: ResMut<Messages<ObjectDue>>, mut load: ResMut<Messages<Load>>) {
    due.update();
    load.update();
}
