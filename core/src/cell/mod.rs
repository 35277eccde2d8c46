//! The cell: one ECS world per roll-out, and the one ordered tick pipeline every plugin adds
//! its systems into.
//!
//! # The tick (30 Hz)
//! [`CellSystems`] is chained once, here, and never re-ordered by a plugin:
//!
//! | set | who | what |
//! |---|---|---|
//! | `Sense` | backend | fill [`JointState`] and [`TactileFrame`] from the hand |
//! | `Perceive` | core | afferents: SA-I `F_g`, FA-I `F̃_g`, pad contact |
//! | `Judge` | core | advance the phase machine; success / failure; once per episode, the vision pipeline on the frames |
//! | `Learn` | core | at an episode's end: terminal backup, outer update, log the row |
//! | `Decide` | core | the learner re-picks the desired force (holding ticks) |
//! | `Control` | core | joint commands for the phase, through the safety clamp |
//! | `Act` | backend | send the commands (sim: motor targets; real hand: the wire) |
//! | `Step` | backend | advance time by one tick (sim: physics sub-steps) |
//! | `Episode` | core | start the next episode when the hand is back at pre-grasp |
//! | `Spawn` | backend | put the new episode's object in place; with `features: Vision`, fill the camera's [`DepthFrames`] |
//!
//! # The backend contract
//! Written once, in [`crate::backend`] and [`crate::schedule`]: the sets a backend adds systems to (`Sense`, `Act`,
//! `Step`, `Spawn`), what it reads ([`JointCommand`], the [`ObjectDue`](crate::backend::ObjectDue) and [`Load`](crate::backend::Load)
//! messages) and what it writes ([`JointState`], [`TactileFrame`], and optionally
//! [`FoodPressure`], [`DepthFrames`], [`BackendFault`]). Nothing above the backend knows
//! which backend runs.
//!
//! # Its parts
//! * [`CellBuilder`] and [`run_cell`] (here): one roll-out's world and its loop;
//! * [`feed`]: which object comes next;
//! * [`policy`]: what chooses the force (a learner, a constant, Romano's controller);
//! * [`mod@snapshot`]: the state carried between episodes (checkpoints);
//! * [`systems`]: the core systems of the tick, in their sets.

pub mod arm;
pub mod feed;
pub mod policy;
pub mod snapshot;
pub mod systems;

pub use feed::FoodFeed;
pub use policy::{ForcePolicy, Learner, RomanoController};
pub use snapshot::{CellSnapshot, restore, run_cell_checkpointed, snapshot};

use crate::afferents::{AfferentEncoder, Afferents};
use crate::backend::{BackendFault, BackendInstaller, DepthFrames, FoodPressure, Gravity};
use crate::control::GraspController;
use crate::episode::{EpisodeLog, EpisodeRecord, EpisodeState};
use crate::hand::{JointCommand, JointState, TactileFrame};
use crate::scene::Scene;
use crate::schedule::{Camera, CellSystems, Clock, FoodObject, Hand, RolloutRng, SceneConfig, Tick};
use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use std::sync::Arc;
use systems::*;

/// The hand's kinematics, read from the scene's URDF when the controller needs them
/// ([`Preshape::ParallelPads`](crate::control::Preshape::ParallelPads)).
#[derive(Resource, Clone, Default)]
pub struct PinchKinematics(pub Option<Arc<crate::kinematics::HandKinematics>>);

impl PinchKinematics {
    /// The distal angle at which the pinch's pads meet an object `width_mm` wide parallel,
    /// when the scene asks for that preshape and the width is within reach.
    pub fn closing_distal_rad(&self, scene: &Scene, width_mm: Option<f64>) -> Option<f64> {
        let k = self.0.as_ref()?;
        k.parallel_pinch(&scene.pregrasp(), width_mm? * 1e-3).map(|p| p.distal_rad)
    }
}

/// One roll-out's cell, as a study, a tool, a test or Python builds it: the scene, its feed
/// and one force policy per food type; roll-out 0, one episode and the scene's seed unless
/// set.
///
/// ```no_run
/// # use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy};
/// # fn f(scene: std::sync::Arc<liftcell_core::scene::Scene>, feed: FoodFeed, backend: &liftcell_core::backend::BackendInstaller) {
/// let mut app = CellBuilder::new(scene, feed, vec![ForcePolicy::Fixed { force_n: 10.0 }]).episodes(3).seed(7).build(backend);
/// app.update(); // one tick
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct CellBuilder {
    scene: Arc<Scene>,
    feed: FoodFeed,
    policies: Vec<ForcePolicy>,
    rollout: usize,
    episodes: usize,
    seed: u64,
}

impl CellBuilder {
    /// A cell of `scene` fed by `feed`, its forces chosen by `policies` (one per food type).
    pub fn new(scene: Arc<Scene>, feed: FoodFeed, policies: Vec<ForcePolicy>) -> Self {
        let seed = scene.experiment.seed;
        Self { scene, feed, policies, rollout: 0, episodes: 1, seed }
    }

    /// Roll-out `rollout` of the study: its random stream and the index its rows carry.
    pub fn rollout(mut self, rollout: usize) -> Self {
        self.rollout = rollout;
        self
    }

    /// Episodes to run.
    pub fn episodes(mut self, episodes: usize) -> Self {
        self.episodes = episodes;
        self
    }

    /// The seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Builds the cell: resources, the hand, object, camera and learner entities, the core
    /// systems in their sets, and the backend. `app.update()` then runs one tick.
    pub fn build(self, backend: &BackendInstaller) -> App {
        let CellBuilder { scene, feed, policies, rollout, episodes, seed } = self;
        build_cell(scene, feed, policies, rollout, episodes, seed, backend)
    }
}

fn build_cell(scene: Arc<Scene>, feed: FoodFeed, policies: Vec<ForcePolicy>, rollout: usize, episodes: usize, seed: u64, backend: &BackendInstaller) -> App {
    let mut app = App::empty();
    app.add_schedule(Schedule::new(Tick));
    app.main_mut().update_schedule = Some(Tick.intern());
    app.configure_sets(
        Tick,
        (
            CellSystems::Sense,
            CellSystems::Perceive,
            CellSystems::Judge,
            CellSystems::Learn,
            CellSystems::Decide,
            CellSystems::Control,
            CellSystems::Act,
            CellSystems::Step,
            CellSystems::Episode,
            CellSystems::Reference,
            CellSystems::Spawn,
            CellSystems::Observe,
        )
            .chain(),
    );
    let rate = scene.controller.rate_hz;
    app.insert_resource(Clock { tick: 0, dt_s: 1.0 / rate })
        .insert_resource(RolloutRng::new(seed, rollout as u64))
        .insert_resource(EpisodeState { episodes, ..Default::default() })
        .insert_resource(EpisodeLog { records: Vec::new(), skipped: Vec::new(), rollout, stopped: None })
        .insert_resource(feed)
        .insert_resource(BackendFault::default())
        .init_resource::<Gravity>()
        .insert_resource(SceneConfig(scene.clone()));
    // `check` has read the URDF; a scene that cannot be read here keeps the thesis's law.
    let kinematics = (scene.controller.preshape == crate::control::Preshape::ParallelPads)
        .then(|| crate::kinematics::HandKinematics::cached(&scene.urdf_path()).ok())
        .flatten();
    app.insert_resource(PinchKinematics(kinematics));
    let world = app.world_mut();
    world.spawn((
        Hand,
        JointState { position_rad: scene.pregrasp(), ..Default::default() },
        JointCommand::default(),
        TactileFrame::default(),
        Afferents::default(),
        AfferentEncoder::new(&scene.afferents, rate),
        GraspController::default(),
        FoodPressure::default(),
        crate::backend::LinkPoses::default(),
    ));
    world.spawn((FoodObject::default(), crate::backend::ObjectPose::default()));
    world.spawn((Camera(scene.camera.clone()), DepthFrames::default()));
    world.spawn(Learner(policies));
    // `check` has read the arm's URDF too.
    let arm_model = scene.arm.as_ref().and_then(|a| crate::arm::ArmModel::from_urdf(&a.urdf, &a.tool_link).ok());
    if let Some(model) = arm_model {
        world.spawn((
            crate::schedule::ArmMarker,
            arm::ArmTrip {
                model: std::sync::Arc::new(model),
                path: None,
                place: None,
                started: None,
                approach_from: None,
                error: None,
                load_factor: 1.0,
                peak_acceleration_m_s2: 0.0,
            },
            crate::backend::ArmCommand::default(),
            crate::backend::ArmState::default(),
        ));
    }
    app.add_systems(
        Tick,
        (
            (encode_afferents, track_pressure).in_set(CellSystems::Perceive),
            (advance_phase, extract_features).chain().in_set(CellSystems::Judge),
            finish_episode.in_set(CellSystems::Learn),
            choose_force.in_set(CellSystems::Decide),
            (announce_load, compute_joint_commands, arm::drive_arm.after(announce_load).after(compute_joint_commands)).in_set(CellSystems::Control),
            (advance_clock, start_episode, arm::plan_episode_trip).chain().in_set(CellSystems::Episode),
        ),
    );
    crate::backend::install_messages(&mut app);
    backend.install(&mut app);
    app
}

/// Runs ticks until every episode is done; `on_episode` sees each finished row.
pub fn run_cell(app: &mut App, on_episode: impl FnMut(&EpisodeRecord)) -> Vec<EpisodeRecord> {
    snapshot::run_cell_with(app, on_episode, None)
}

/// The hand entity's state after a tick, read in one call: what tools, tests and Python look
/// at (its joints, the command sent, the raw texels, the afferents, the controller and the
/// food pressure its backend reported).
#[derive(Debug, Clone)]
pub struct HandState {
    /// Joint angles and velocities.
    pub joints: JointState,
    /// The joint command of this tick.
    pub command: JointCommand,
    /// Raw texels of the six pads.
    pub tactile: TactileFrame,
    /// SA-I / FA-I signals and pad contact.
    pub afferents: Afferents,
    /// The phase machine.
    pub controller: GraspController,
    /// The food's own pressure, where the backend knows it.
    pub food: FoodPressure,
}

/// The hand's state in `world` (a cell built by [`CellBuilder`]); `None` when the world holds
/// no single hand.
pub fn hand_state(world: &mut World) -> Option<HandState> {
    let mut q = world.query_filtered::<(&JointState, &JointCommand, &TactileFrame, &Afferents, &GraspController, &FoodPressure), With<Hand>>();
    let (joints, command, tactile, afferents, controller, food) = q.single(world).ok()?;
    Some(HandState {
        joints: joints.clone(),
        command: command.clone(),
        tactile: tactile.clone(),
        afferents: afferents.clone(),
        controller: controller.clone(),
        food: *food,
    })
}
