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
//! Written once, in [`crate::backend`]: the sets a backend adds systems to (`Sense`, `Act`,
//! `Step`, `Spawn`), what it reads ([`JointCommand`], the [`ObjectDue`] and [`Load`]
//! messages) and what it writes ([`JointState`], [`TactileFrame`], and optionally
//! [`FoodPressure`], [`DepthFrames`], [`BackendFault`]). Nothing above the backend knows
//! which backend runs.

use crate::afferents::{AfferentEncoder, Afferents};
use crate::backend::{BackendFault, DepthFrames, FoodPressure, Gravity, Load, ObjectDue};
use crate::control::{EndReason, GraspController, Phase, clamp_force};
use crate::food::FoodSample;
use crate::hand::{Finger, JointCommand, JointState, PadPart, TactileFrame, pad_index};
use crate::learn::LearnerConfig;
use crate::learn::{EpisodeLearning, GraspLearner};
use crate::scene::{CameraConfig, FeatureSource, FeedOrder, FeedType, Scene};
use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SystemSet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The schedule that runs one control tick.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Tick;

/// The ordered phases of one tick (see the module docs).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CellSystems {
    /// Backend fills sensor components.
    Sense,
    /// Afferents.
    Perceive,
    /// Phase machine and episode judgement.
    Judge,
    /// Learning at episode end.
    Learn,
    /// Desired-force choice.
    Decide,
    /// Joint commands.
    Control,
    /// Backend sends commands.
    Act,
    /// Backend advances time.
    Step,
    /// Episode bookkeeping.
    Episode,
    /// A camera source that is not the backend's takes the new episode's reference frame
    /// (the empty support), before the object is placed.
    Reference,
    /// Backend spawns the new object.
    Spawn,
    /// A camera source that is not the backend's takes the frame with the object, and fills
    /// the camera's `DepthFrames`; live publishers read the finished tick.
    Observe,
}

/// The scene this cell runs.
#[derive(Resource, Clone)]
pub struct SceneConfig(pub Arc<Scene>);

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

/// The food feed: the resolved types, how the next is picked, and an optional fixed object
/// (min-force runs: type index and scale).
#[derive(Resource, Clone, Debug)]
pub struct FoodFeed {
    /// The types, in scene order.
    pub types: Vec<FeedType>,
    /// How the next type is picked.
    pub order: FeedOrder,
    /// Use this type and scale instead of drawing.
    pub fixed: Option<(usize, f64)>,
}

impl FoodFeed {
    /// The scene's feed.
    pub fn new(types: Vec<FeedType>, order: FeedOrder) -> Self {
        Self { types, order, fixed: None }
    }

    /// Always type `index` at scale `scale`.
    pub fn fixed(types: Vec<FeedType>, index: usize, scale: f64) -> Self {
        Self { types, order: FeedOrder::Cycle, fixed: Some((index, scale)) }
    }

    /// The learner configuration of type `index`.
    pub fn learner(&self, index: usize) -> &LearnerConfig {
        &self.types[index.min(self.types.len() - 1)].learner
    }

    /// Type `index`.
    pub fn get(&self, index: usize) -> &FeedType {
        &self.types[index.min(self.types.len() - 1)]
    }

    /// Draws the next object. A single-type feed draws nothing for the type, so its random
    /// stream is that of the object alone.
    fn draw(&self, episode: usize, rng: &mut dyn rand::RngCore) -> FoodSample {
        if let Some((i, s)) = self.fixed {
            let mut sample = FoodSample::at_scale(&self.get(i).spec, s);
            sample.type_index = i;
            return sample;
        }
        let index = match (self.types.len(), self.order) {
            (1, _) => 0,
            (n, FeedOrder::Cycle) => episode % n,
            (n, FeedOrder::Random) => {
                use rand::Rng;
                let total: f64 = self.types.iter().map(|t| t.weight).sum();
                let mut x = rng.random::<f64>() * total;
                self.types
                    .iter()
                    .position(|t| {
                        x -= t.weight;
                        x < 0.0
                    })
                    .unwrap_or(n - 1)
            }
        };
        let t = &self.types[index];
        let mut sample = t.food.sample(&t.spec, rng);
        sample.type_index = index;
        sample
    }
}

/// Simulated (or wall) time of the cell.
#[derive(Resource, Debug, Clone, Default)]
pub struct Clock {
    /// Ticks since start.
    pub tick: u64,
    /// Seconds per tick.
    pub dt_s: f64,
}

impl Clock {
    /// Seconds since start.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }
}

/// The roll-out's one seeded random generator: every random draw of the cell comes from it.
#[derive(Resource, Debug, Clone)]
pub struct RolloutRng(pub ChaCha8Rng);

impl RolloutRng {
    /// Stream `rollout` of `seed`: roll-outs are independent and each reproducible.
    pub fn new(seed: u64, rollout: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(rollout);
        Self(rng)
    }
}

/// State of the current episode.
#[derive(Resource, Debug, Clone, Default)]
pub struct EpisodeState {
    /// Index of the current episode (0-based); equals the number finished when idle.
    pub index: usize,
    /// Episodes to run.
    pub episodes: usize,
    /// Bumped each time a new object is due (the [`ObjectDue`] message and the camera's
    /// [`DepthFrames`] carry it).
    pub generation: u64,
    /// The current object.
    pub sample: Option<FoodSample>,
    /// The visual features of the current object (learner order, mm).
    pub features: Vec<f64>,
    /// Desired grasp force now, N.
    pub desired_force_n: f64,
    /// The first desired force of the episode, N.
    pub initial_force_n: f64,
    /// Sum of the grasp force over the loaded holding ticks, N (the episode's mean force).
    pub force_sum: f64,
    /// Loaded holding ticks so far.
    pub force_ticks: u32,
    /// Highest grasp force while holding, N.
    pub force_peak: f64,
    /// Sum over the loaded ticks of the distal pads' tilt, rad (the friction limit's φ).
    pub tilt_sum: f64,
    /// Highest pressure on the food sustained for [`PRESSURE_TICKS`] ticks so far this
    /// episode, kPa.
    pub peak_pressure_kpa: f64,
    recent_pressure: [f64; PRESSURE_TICKS],
    /// Yielded tissue so far this episode, mm³ (backends that model it).
    pub plastic_mm3: Option<f64>,
    /// The features are still to come from the camera (`features: Vision`).
    pub features_pending: bool,
    /// Consecutive draws the vision pipeline could not measure.
    pub vision_failures: u32,
    /// The hand has been idle for a whole tick: the next episode starts on the next tick.
    /// (Each episode starts on a tick of its own, the boundary a checkpoint is taken at.)
    pub idle_ready: bool,
    /// True when every episode has been run.
    pub done: bool,
}

/// Ticks (0.1 s at 30 Hz) a pressure must last to count for damage: a one-tick spike (the
/// closing impact, a contact on the very edge of a pad) does not bruise.
pub const PRESSURE_TICKS: usize = 3;

/// After this many consecutive vision failures the episode is counted as failed, so a
/// broken camera cannot stall a run.
pub const MAX_VISION_RETRIES: u32 = 20;

/// An episode whose object the vision pipeline could not measure: redrawn, and logged here.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkippedEpisode {
    /// Roll-out.
    pub rollout: usize,
    /// The episode index it would have had.
    pub episode: usize,
    /// The pipeline's answer.
    pub reason: String,
}

/// One finished episode: a row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// Roll-out index.
    pub rollout: usize,
    /// Episode index.
    pub episode: usize,
    /// Food type.
    pub food: String,
    /// Index of the food type in the feed.
    pub food_index: usize,
    /// Scale of the object.
    pub scale: f64,
    /// Visual features (mm), learner order.
    pub features: Vec<f64>,
    /// Initial action index.
    pub initial_action: usize,
    /// Initial desired force, N.
    pub initial_force_n: f64,
    /// Held for the hold time.
    pub success: bool,
    /// Why it ended.
    pub reason: EndReason,
    /// Learning metrics (zeros for a fixed policy).
    pub learning: EpisodeLearning,
    /// Mean grasp force while loaded, N.
    pub mean_force_n: f64,
    /// Peak grasp force while holding, N.
    pub peak_force_n: f64,
    /// Minimal holding force of this object as it was held, N: the friction limit
    /// `m·g / (2·(μ·cos φ + sin φ))` at the measured pad tilt φ (see [`friction_limit_n`]);
    /// `None` when the object was never loaded.
    pub min_force_n: Option<f64>,
    /// Highest pressure on the food sustained for 0.1 s during the episode, kPa.
    pub peak_pressure_kpa: f64,
    /// The peak pressure passed the food's damage threshold.
    pub damaged: bool,
    /// Volume of tissue that yielded, mm³ (a deformable food; `None` for a rigid one).
    #[serde(default)]
    pub plastic_volume_mm3: Option<f64>,
    /// Bruised: a deformable food's yielded volume passed its `bruise_volume_mm3`; a rigid
    /// food's pressure passed its damage threshold (= `damaged`).
    #[serde(default)]
    pub bruised: bool,
    /// Mean tilt of the distal pads while loaded, rad: `((θ3+θ4) + (θ5+θ6))/2`, the
    /// distal links' flexion from the finger axis; positive = fingertips converge (the
    /// pads cradle the object), 0 = pads parallel to gravity.
    pub pad_tilt_rad: f64,
}

/// Finished episodes, in order.
#[derive(Resource, Debug, Clone, Default)]
pub struct EpisodeLog {
    /// The rows.
    pub records: Vec<EpisodeRecord>,
    /// Draws skipped because vision failed.
    pub skipped: Vec<SkippedEpisode>,
    /// Roll-out index written into each row.
    pub rollout: usize,
    /// Why the run stopped early (a backend fault), if it did.
    pub stopped: Option<String>,
}

/// Marks the hand entity.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Hand;

/// The food object entity; its sample is the episode's object.
#[derive(Component, Debug, Clone, Default)]
pub struct FoodObject {
    /// The object currently spawned.
    pub sample: Option<FoodSample>,
}

/// The camera entity.
#[derive(Component, Debug, Clone)]
pub struct Camera(pub CameraConfig);

/// What chooses the desired grasp force (one per food type of the feed).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum ForcePolicy {
    /// A learner (LIFT or a baseline).
    Learn(Box<GraspLearner>),
    /// A constant force (min-force bisection, hand-tuned baselines).
    Fixed {
        /// The force, N.
        force_n: f64,
    },
    /// A Romano-style slip controller.
    Romano(RomanoController),
}

/// A Romano-style grasp force controller (Romano et al. 2011): no learning;
/// it starts each episode at `start_n` and multiplies the desired force by `k_slip` on every
/// tick the FA-I signal exceeds `slip_fraction` of the grip force (slip), up to `max_n`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RomanoController {
    /// Force at the start of each episode, N.
    pub start_n: f64,
    /// Factor the force is raised by on slip (KSLIP).
    pub k_slip: f64,
    /// Slip when F̃ exceeds this fraction of the grip force.
    pub slip_fraction: f64,
    /// Largest force, N.
    pub max_n: f64,
    /// The current desired force, N.
    pub force_n: f64,
}

impl RomanoController {
    /// KSLIP of the PR2 reimplementations (Romano et al. 2011).
    pub const K_SLIP: f64 = 1.08;
    /// The slip fraction of the PR2 reimplementations.
    pub const SLIP_FRACTION: f64 = 0.01;

    /// Starting at the middle action of `actions` (where the learners' outer loop starts).
    /// The PR2 controllers start low and raise the grip on slip while the object is still on
    /// its support; here the object is lifted once the grip has settled, and a grip raised by
    /// 8 % per 30 Hz tick cannot catch a head that is already falling (from the lowest force
    /// the controller held none, measured), so it starts where the learners do.
    pub fn for_actions(actions: &crate::learn::ActionSpace) -> Self {
        let start = actions.force_n(actions.middle());
        Self { start_n: start, k_slip: Self::K_SLIP, slip_fraction: Self::SLIP_FRACTION, max_n: actions.max_n, force_n: start }
    }

    /// One holding tick.
    pub fn step(&mut self, grasp_force_n: f64, disturbance_n: f64) -> f64 {
        if grasp_force_n > 0.0 && disturbance_n > self.slip_fraction * grasp_force_n {
            self.force_n = (self.force_n * self.k_slip).min(self.max_n);
        }
        self.force_n
    }
}

/// The learner entity's component: one policy per food type of the feed, so a mixed cell
/// keeps one pair of value functions per type.
#[derive(Component, Debug, Clone)]
pub struct Learner(pub Vec<ForcePolicy>);

impl Learner {
    /// The policy of food type `index`.
    pub fn policy_mut(&mut self, index: usize) -> Option<&mut ForcePolicy> {
        let n = self.0.len();
        self.0.get_mut(index.min(n.saturating_sub(1)))
    }
}

/// The smallest normal force per pad that holds a mass `m` against gravity by friction
/// between two pads tilted by `φ` (positive: the fingertips converge and cradle the object):
/// `m·g / (2·(μ·cos φ + sin φ))`; with parallel pads the textbook `m·g/(2μ)`.
pub fn friction_limit_n(mass_kg: f64, friction: f64, tilt_rad: f64, gravity_m_s2: f64) -> f64 {
    let k = friction * tilt_rad.cos() + tilt_rad.sin();
    if k > 1e-9 { mass_kg * gravity_m_s2 / (2.0 * k) } else { f64::INFINITY }
}

pub use crate::backend::BackendInstaller;

/// Builds one roll-out's cell: resources, the hand, object, camera and learner entities, the
/// core systems in their sets, and the backend. `app.update()` then runs one tick.
pub fn build_cell(
    scene: Arc<Scene>,
    feed: FoodFeed,
    policies: Vec<ForcePolicy>,
    rollout: usize,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
) -> App {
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
    app.add_systems(
        Tick,
        (
            (encode_afferents, track_pressure).in_set(CellSystems::Perceive),
            (advance_phase, extract_features).chain().in_set(CellSystems::Judge),
            finish_episode.in_set(CellSystems::Learn),
            choose_force.in_set(CellSystems::Decide),
            (announce_load, compute_joint_commands).in_set(CellSystems::Control),
            (advance_clock, start_episode).chain().in_set(CellSystems::Episode),
        ),
    );
    crate::backend::install_messages(&mut app);
    backend.install(&mut app);
    app
}

/// Runs ticks until every episode is done; `on_episode` sees each finished row.
pub fn run_cell(app: &mut App, on_episode: impl FnMut(&EpisodeRecord)) -> Vec<EpisodeRecord> {
    run_cell_checkpointed(app, on_episode, |_| {})
}

/// Everything a roll-out's cell carries from one episode to the next, taken on the idle tick
/// between episodes: restoring it into a fresh cell continues the roll-out exactly as if it
/// had never stopped (each episode builds its physics world anew).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CellSnapshot {
    /// Episodes finished.
    pub index: usize,
    /// Episode generation counter.
    pub generation: u64,
    /// Consecutive vision failures.
    pub vision_failures: u32,
    /// Clock ticks.
    pub tick: u64,
    /// The roll-out's generator.
    pub rng: ChaCha8Rng,
    /// The learners (one per food type).
    pub policies: Vec<ForcePolicy>,
    /// Finished episodes.
    pub records: Vec<EpisodeRecord>,
    /// Skipped draws.
    pub skipped: Vec<SkippedEpisode>,
    /// True when the roll-out is complete.
    pub done: bool,
}

/// The cell's state, if it is at an episode boundary (idle, the next episode due next tick)
/// or finished.
pub fn snapshot(app: &mut App) -> Option<CellSnapshot> {
    let world = app.world_mut();
    let idle = world.query_filtered::<&GraspController, With<Hand>>().iter(world).next().is_some_and(|c| c.phase == Phase::Idle);
    let e = world.resource::<EpisodeState>();
    if !(idle && (e.idle_ready || e.done)) {
        return None;
    }
    let (index, generation, vision_failures, done) = (e.index, e.generation, e.vision_failures, e.done);
    let tick = world.resource::<Clock>().tick;
    let rng = world.resource::<RolloutRng>().0.clone();
    let log = world.resource::<EpisodeLog>();
    let (records, skipped) = (log.records.clone(), log.skipped.clone());
    let policies = world.query::<&Learner>().iter(world).next().map(|l| l.0.clone()).unwrap_or_default();
    Some(CellSnapshot { index, generation, vision_failures, tick, rng, policies, records, skipped, done })
}

/// Puts a snapshot into a freshly built cell (same scene, feed, roll-out and seed).
pub fn restore(app: &mut App, snap: &CellSnapshot) {
    let world = app.world_mut();
    {
        let mut e = world.resource_mut::<EpisodeState>();
        let episodes = e.episodes;
        *e = EpisodeState {
            index: snap.index,
            episodes,
            generation: snap.generation,
            vision_failures: snap.vision_failures,
            idle_ready: true,
            done: snap.done,
            ..Default::default()
        };
    }
    world.resource_mut::<Clock>().tick = snap.tick;
    world.resource_mut::<RolloutRng>().0 = snap.rng.clone();
    {
        let mut log = world.resource_mut::<EpisodeLog>();
        log.records = snap.records.clone();
        log.skipped = snap.skipped.clone();
    }
    for mut l in world.query::<&mut Learner>().iter_mut(world) {
        l.0 = snap.policies.clone();
    }
}

/// [`run_cell`], calling `checkpoint` with a snapshot after every finished episode (on the
/// idle tick that follows it) and once at the end.
pub fn run_cell_checkpointed(app: &mut App, mut on_episode: impl FnMut(&EpisodeRecord), mut checkpoint: impl FnMut(&CellSnapshot)) -> Vec<EpisodeRecord> {
    let mut seen = app.world().resource::<EpisodeLog>().records.len();
    let mut saved = seen;
    loop {
        if app.world().resource::<EpisodeState>().done {
            break;
        }
        app.update();
        let log = app.world().resource::<EpisodeLog>();
        for r in &log.records[seen..] {
            on_episode(r);
        }
        seen = log.records.len();
        if (seen > saved || app.world().resource::<EpisodeState>().done)
            && let Some(snap) = snapshot(app)
        {
            saved = snap.records.len();
            checkpoint(&snap);
        }
    }
    std::mem::take(&mut app.world_mut().resource_mut::<EpisodeLog>().records)
}

/// Perceive: SA-I / FA-I and pad contact from the raw texels.
pub fn encode_afferents(scene: Res<SceneConfig>, mut hands: Query<(&TactileFrame, &mut AfferentEncoder, &mut Afferents), With<Hand>>) {
    let cal = &scene.0.hand.pads;
    for (frame, mut encoder, mut out) in &mut hands {
        let left = &frame.pads[pad_index(Finger::F3, PadPart::Distal)];
        let right = &frame.pads[pad_index(Finger::F1, PadPart::Distal)];
        *out = encoder.encode(cal.pad_force_n(left), cal.pad_force_n(right), cal.in_contact(left), cal.in_contact(right));
    }
}

/// Perceive: the highest pressure on the food of the episode (damage accounting): the
/// backend's [`FoodPressure`] if it has one, else the highest texel.
pub fn track_pressure(scene: Res<SceneConfig>, mut episode: ResMut<EpisodeState>, hands: Query<(&TactileFrame, &FoodPressure), With<Hand>>) {
    let Ok((frame, food)) = hands.single() else { return };
    let peak = frame.pads.iter().flat_map(|p| p.iter()).copied().max().unwrap_or(0);
    let kpa = food.peak_kpa.unwrap_or(f64::from(peak) * scene.0.hand.pads.pressure_pa_per_count * 1e-3);
    episode.recent_pressure.rotate_left(1);
    episode.recent_pressure[PRESSURE_TICKS - 1] = kpa;
    let sustained = episode.recent_pressure.iter().copied().fold(f64::INFINITY, f64::min);
    if sustained > episode.peak_pressure_kpa {
        episode.peak_pressure_kpa = sustained;
    }
    if let Some(v) = food.plastic_mm3 {
        episode.plastic_mm3 = Some(episode.plastic_mm3.map_or(v, |p| p.max(v)));
    }
}

/// Judge: one tick of the phase machine.
pub fn advance_phase(
    scene: Res<SceneConfig>,
    episode: Res<EpisodeState>,
    fault: Res<BackendFault>,
    mut hands: Query<(&mut GraspController, &Afferents, &JointState), With<Hand>>,
) {
    for (mut ctrl, aff, joints) in &mut hands {
        if fault.0.is_some() {
            match ctrl.phase {
                Phase::Closing | Phase::Holding => ctrl.fail(EndReason::LinkLost),
                // The hand cannot open without its link: the episode is over.
                Phase::Opening => ctrl.abandon(),
                Phase::Idle => {}
            }
            continue;
        }
        ctrl.advance(&scene.0.controller, aff, joints, &scene.0.pregrasp(), episode.desired_force_n);
    }
}

/// Learn: on the tick an episode is judged, the learner's terminal update and the log row.
pub fn finish_episode(
    gravity: Res<Gravity>,
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut log: ResMut<EpisodeLog>,
    hands: Query<(&GraspController, &Afferents), With<Hand>>,
    mut learners: Query<&mut Learner>,
) {
    let Ok((ctrl, aff)) = hands.single() else { return };
    let (true, Some(reason)) = (ctrl.just_ended, ctrl.outcome) else { return };
    let success = reason == EndReason::Held;
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let scene_features = feed.learner(type_index).features.len();
    let damaged = episode.sample.as_ref().is_some_and(|s| episode.peak_pressure_kpa > s.damage_pressure_kpa);
    // A deformable food is bruised when its yielded tissue passes the type's threshold; a
    // rigid one when the pressure rule says it is damaged.
    let bruised = match (episode.plastic_mm3, episode.sample.as_ref().and_then(|s| s.soft)) {
        (Some(v), Some(t)) => v > t.bruise_volume_mm3,
        _ => damaged,
    };
    let learning = match learners.single_mut().ok().and_then(|l| l.into_inner().policy_mut(type_index)) {
        // A fault (a non-finite reading, a lost link) says nothing about the force: the
        // episode is recorded with its reason and teaches the learner nothing — no terminal
        // failure backup, no outer update ("this force was too low" from a pulled cable).
        Some(ForcePolicy::Learn(l)) => match reason {
            r if r.is_fault() || matches!(r, EndReason::NoContact | EndReason::VisionFailed) => l.abort_episode(),
            _ => l.finish_episode(success, bruised, aff.disturbance_n),
        },
        _ => EpisodeLearning::default(),
    };
    let sample = episode.sample.clone();
    let tilt = if episode.force_ticks > 0 { episode.tilt_sum / f64::from(episode.force_ticks) } else { 0.0 };
    let min_force_n = sample.as_ref().filter(|_| episode.force_ticks > 0).map(|s| friction_limit_n(s.mass_kg, s.friction, tilt, gravity.0));
    let record = EpisodeRecord {
        rollout: log.rollout,
        episode: episode.index,
        food: sample.as_ref().map(|s| s.type_name.clone()).unwrap_or_default(),
        food_index: type_index,
        scale: sample.as_ref().map_or(0.0, |s| s.scale),
        features: if episode.features.len() == scene_features { episode.features.clone() } else { vec![f64::NAN; scene_features] },
        initial_action: learning.initial_action,
        initial_force_n: episode.initial_force_n,
        success,
        reason,
        mean_force_n: if episode.force_ticks > 0 { episode.force_sum / f64::from(episode.force_ticks) } else { 0.0 },
        peak_force_n: episode.force_peak,
        pad_tilt_rad: tilt,
        peak_pressure_kpa: episode.peak_pressure_kpa,
        damaged,
        plastic_volume_mm3: episode.plastic_mm3,
        bruised,
        learning,
        min_force_n,
    };
    log.records.push(record);
    episode.index += 1;
}

/// Decide: the learner re-picks the desired force every holding tick.
pub fn choose_force(
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut rng: ResMut<RolloutRng>,
    hands: Query<(&GraspController, &Afferents, &JointState), With<Hand>>,
    mut learners: Query<&mut Learner>,
) {
    let Ok((ctrl, aff, joints)) = hands.single() else { return };
    if ctrl.phase != Phase::Holding {
        return;
    }
    episode.force_peak = episode.force_peak.max(aff.grasp_force_n);
    // The force is chosen on the tick the pads grip and on every tick the object is loaded;
    // while a settled release waits for the squeeze to reach the chosen force, it stays.
    if !(ctrl.just_gripped || ctrl.load_released) {
        return;
    }
    let Ok(mut learner) = learners.single_mut() else { return };
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let Some(policy) = learner.policy_mut(type_index) else { return };
    let force = match policy {
        ForcePolicy::Learn(l) => {
            let a = l.step(aff.grasp_force_n, aff.disturbance_n, &mut rng.0);
            l.config().actions.force_n(a)
        }
        ForcePolicy::Fixed { force_n } => *force_n,
        ForcePolicy::Romano(r) => r.step(aff.grasp_force_n, aff.disturbance_n),
    };
    let force = clamp_force(force, feed.get(type_index).spec.max_grasp_force_n);
    if ctrl.just_gripped && matches!(policy, ForcePolicy::Learn(l) if l.config().settings.algorithm == crate::learn::Algorithm::FlatQLambda) {
        episode.initial_force_n = force;
    }
    episode.desired_force_n = force;
    if ctrl.load_released {
        use crate::hand::joint;
        let q = &joints.position_rad;
        episode.force_sum += aff.grasp_force_n;
        episode.force_ticks += 1;
        episode.tilt_sum += 0.5 * (q[joint::F1_PROXIMAL] + q[joint::F1_DISTAL] + q[joint::F3_PROXIMAL] + q[joint::F3_DISTAL]);
    }
}

/// Control: tells the backend when the controller releases the load or takes it back
/// ([`Load`], on the tick the state changes).
pub fn announce_load(mut released: Local<bool>, hands: Query<&GraspController, With<Hand>>, mut load: MessageWriter<Load>) {
    let Ok(ctrl) = hands.single() else { return };
    if ctrl.load_released != *released {
        *released = ctrl.load_released;
        load.write(if ctrl.load_released { Load::Released } else { Load::Supported });
    }
}

/// Control: joint commands for the current phase (safety-clamped inside).
pub fn compute_joint_commands(
    scene: Res<SceneConfig>,
    episode: Res<EpisodeState>,
    mut hands: Query<(&GraspController, &Afferents, &mut JointCommand), With<Hand>>,
) {
    for (ctrl, aff, mut cmd) in &mut hands {
        *cmd = ctrl.commands(&scene.0.controller, aff, episode.desired_force_n, &scene.0.pregrasp());
    }
}

/// Episode: the clock.
pub fn advance_clock(mut clock: ResMut<Clock>) {
    clock.tick += 1;
}

/// Episode: when the hand is idle, draw the next object, observe its features and let the
/// learner pick the initial force; then start closing.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn start_episode(
    scene: Res<SceneConfig>,
    kinematics: Res<PinchKinematics>,
    feed: Res<FoodFeed>,
    fault: Res<BackendFault>,
    mut log: ResMut<EpisodeLog>,
    mut episode: ResMut<EpisodeState>,
    mut rng: ResMut<RolloutRng>,
    mut hands: Query<(&mut GraspController, &mut AfferentEncoder), With<Hand>>,
    mut objects: Query<&mut FoodObject>,
    mut learners: Query<&mut Learner>,
    mut due: MessageWriter<ObjectDue>,
) {
    let Ok((mut ctrl, mut encoder)) = hands.single_mut() else { return };
    if ctrl.phase != Phase::Idle || episode.done {
        return;
    }
    if !episode.idle_ready {
        // One whole idle tick between episodes: a clean boundary for checkpoints.
        episode.idle_ready = true;
        return;
    }
    if episode.index >= episode.episodes {
        episode.done = true;
        return;
    }
    if let Some(reason) = &fault.0 {
        log.stopped = Some(reason.clone());
        episode.done = true;
        return;
    }
    let sample = feed.draw(episode.index, &mut rng.0);
    let (features, pending) = match scene.0.features {
        FeatureSource::GroundTruth => {
            (feed.learner(sample.type_index).features.iter().map(|f| sample.ground_truth_feature_mm(&f.name).unwrap_or(f64::NAN)).collect(), false)
        }
        // The backend renders the frames at Spawn; `extract_features` measures them next tick.
        FeatureSource::Vision => (Vec::new(), true),
    };
    let initial = if pending { None } else { begin_learning(sample.type_index, &features, &mut learners, &mut rng) };
    let initial = clamp_force(initial.unwrap_or(0.0), feed.get(sample.type_index).spec.max_grasp_force_n);
    let closing_distal = if pending { None } else { kinematics.closing_distal_rad(&scene.0, sample.ground_truth_feature_mm("w_a")) };
    if let Ok(mut obj) = objects.single_mut() {
        obj.sample = Some(sample.clone());
    }
    let (index, episodes, generation, failures) = (episode.index, episode.episodes, episode.generation, episode.vision_failures);
    due.write(ObjectDue { generation: generation + 1, episode: index, sample: sample.clone() });
    *episode = EpisodeState {
        index,
        episodes,
        generation: generation + 1,
        sample: Some(sample),
        features,
        desired_force_n: initial,
        initial_force_n: initial,
        features_pending: pending,
        vision_failures: failures,
        ..Default::default()
    };
    encoder.reset();
    ctrl.start();
    ctrl.closing_distal_rad = closing_distal;
}

/// The learner's outer pick for an episode's features; the initial desired force, N.
fn begin_learning(type_index: usize, features: &[f64], learners: &mut Query<&mut Learner>, rng: &mut RolloutRng) -> Option<f64> {
    let mut learner = learners.single_mut().ok()?;
    match learner.policy_mut(type_index)? {
        ForcePolicy::Learn(l) => {
            let a0 = l.begin_episode(features, &mut rng.0)?;
            Some(l.config().actions.force_n(a0))
        }
        ForcePolicy::Fixed { force_n } => Some(*force_n),
        ForcePolicy::Romano(r) => {
            r.force_n = r.start_n;
            Some(r.start_n)
        }
    }
}

/// Judge: once per episode, the vision pipeline on the camera's frames gives the
/// features and the learner picks the initial force. A failed measurement skips the draw
/// (logged in [`EpisodeLog::skipped`]); after [`MAX_VISION_RETRIES`] in a row the episode is
/// counted as failed.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads and writes as its parameters")]
pub fn extract_features(
    scene: Res<SceneConfig>,
    kinematics: Res<PinchKinematics>,
    feed: Res<FoodFeed>,
    mut episode: ResMut<EpisodeState>,
    mut log: ResMut<EpisodeLog>,
    mut rng: ResMut<RolloutRng>,
    cameras: Query<&DepthFrames>,
    mut hands: Query<&mut GraspController, With<Hand>>,
    mut learners: Query<&mut Learner>,
) {
    if !episode.features_pending {
        return;
    }
    let Ok(frames) = cameras.single() else { return };
    if frames.generation != episode.generation {
        return;
    }
    episode.features_pending = false;
    let type_index = episode.sample.as_ref().map_or(0, |s| s.type_index);
    let food = feed.get(type_index);
    let measured = match frames.intrinsics {
        Some(k) => crate::vision::detect(&frames.reference, &frames.object, &k, &food.spec.vision),
        None => Err(crate::vision::VisionError::EmptyImage),
    };
    let mut width_mm = None;
    let features: Result<Vec<f64>, String> = measured.map_err(|e| e.to_string()).and_then(|objects| {
        let o = &objects[0];
        width_mm = o.get("w_a");
        food.learner.features.iter().map(|f| o.get(&f.name).ok_or_else(|| format!("no feature `{}`", f.name))).collect()
    });
    match features {
        Ok(features) => {
            if let Ok(mut ctrl) = hands.single_mut() {
                ctrl.closing_distal_rad = kinematics.closing_distal_rad(&scene.0, width_mm);
            }
            episode.vision_failures = 0;
            let initial = begin_learning(type_index, &features, &mut learners, &mut rng);
            let initial = clamp_force(initial.unwrap_or(0.0), food.spec.max_grasp_force_n);
            episode.features = features;
            episode.desired_force_n = initial;
            episode.initial_force_n = initial;
        }
        Err(reason) => {
            episode.vision_failures += 1;
            let rollout = log.rollout;
            log.skipped.push(SkippedEpisode { rollout, episode: episode.index, reason: reason.clone() });
            let Ok(mut ctrl) = hands.single_mut() else { return };
            if episode.vision_failures >= MAX_VISION_RETRIES {
                // Judged as failed: the row is written by `finish_episode` this tick.
                episode.vision_failures = 0;
                ctrl.fail(EndReason::VisionFailed);
            } else {
                // Redraw: back to idle, the next tick starts a new object.
                ctrl.abandon();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::friction_limit_n;

    #[test]
    fn the_friction_limit_is_m_g_over_2_mu_between_parallel_pads() {
        assert!((friction_limit_n(0.6, 0.5, 0.0, 9.81) - 5.886).abs() < 1e-12);
        // A cradle (fingertips converging) needs less, diverging pads need more.
        assert!(friction_limit_n(0.6, 0.5, 0.2, 9.81) < 5.886);
        assert!(friction_limit_n(0.6, 0.5, -0.2, 9.81) > 5.886);
        // Pads diverging past the friction angle cannot hold at all.
        assert!(friction_limit_n(0.6, 0.5, -0.5, 9.81).is_infinite());
    }
}
