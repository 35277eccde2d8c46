//! liftcell-sim-rapier: the simulation backend — the SDH as a rapier3d articulation (rigid
//! bodies and impulse joints) with texel contact sensors, a simulated depth camera, and the
//! thesis's placing protocol.
//!
//! # Contract (the same for every backend, see `liftcell_core::cell`)
//! * `Sense`: fill the hand's `JointState` (thesis order, rad) and `TactileFrame` (six pads,
//!   raw 12-bit texels) from the physics.
//! * `Act`: take the hand's `JointCommand` (velocity or position per thesis joint).
//! * `Step`: advance the physics by one control tick (several sub-steps).
//! * `Spawn`: when `EpisodeState::generation` changes, build the episode's world: the hand at
//!   the pre-grasp posture, the object between the distal pads, weightless; and, with
//!   `features: Vision`, fill the camera's `DepthFrames` (reference and object frames).
//! * The placing protocol (docs/design.md §7): gravity comes on for the object when the controller says
//!   the load is released (`GraspController::load_released`).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod camera;
pub mod model;
pub mod sensing;
pub mod soft;
pub mod world;

use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use liftcell_core::cell::{BackendFault, CellSystems, DepthFrames, EpisodeState, FoodPressure, Hand, RolloutRng, SceneConfig, Tick};
use liftcell_core::scene::FeatureSource;
use liftcell_core::control::GraspController;
use liftcell_core::hand::{JointCommand, JointState, TactileFrame};
use liftcell_core::scene::{BackendConfig, SimSettings};
use model::HandModel;
use std::sync::Arc;
use world::SimWorld;

/// The simulation backend plugin. Build it once per process from the scene (it parses the
/// URDF) and clone it into every roll-out's cell.
#[derive(Clone)]
pub struct SimRapierPlugin {
    model: Arc<HandModel>,
    settings: SimSettings,
}

impl SimRapierPlugin {
    /// Reads the hand model named by the scene (whose backend must be `Sim`).
    pub fn from_scene(scene: &liftcell_core::scene::Scene) -> Result<Self, model::ModelError> {
        let BackendConfig::Sim(settings) = &scene.backend else { return Err(model::ModelError::NotSimulation) };
        Ok(Self { model: Arc::new(HandModel::from_urdf(&scene.urdf_path())?), settings: settings.clone() })
    }

    /// The parsed hand model.
    pub fn model(&self) -> &HandModel {
        &self.model
    }
}

/// The backend's state in the cell: the current episode's physics.
#[derive(Resource)]
pub struct SimBackend {
    model: Arc<HandModel>,
    /// The physics of the current episode (`None` before the first).
    pub world: Option<SimWorld>,
    built_generation: u64,
    settings: SimSettings,
    camera: camera::DepthCamera,
}

impl Plugin for SimRapierPlugin {
    fn build(&self, app: &mut App) {
        let scene = app.world().resource::<SceneConfig>().0.clone();
        app.insert_resource(SimBackend {
            model: self.model.clone(),
            world: None,
            built_generation: 0,
            settings: self.settings.clone(),
            camera: camera::DepthCamera::new(&scene.camera),
        });
        app.add_systems(
            Tick,
            (
                sense_hand.in_set(CellSystems::Sense),
                apply_joint_commands.in_set(CellSystems::Act),
                step_physics.in_set(CellSystems::Step),
                spawn_episode_world.in_set(CellSystems::Spawn),
            ),
        );
    }
}

/// Sense: joint state and raw texels from the physics.
pub fn sense_hand(
    scene: Res<SceneConfig>,
    mut sim: ResMut<SimBackend>,
    mut hands: Query<(&mut JointState, &mut TactileFrame, &mut FoodPressure), With<Hand>>,
) {
    let Some(world) = sim.world.as_mut() else { return };
    for (mut joints, mut frame, mut pressure) in &mut hands {
        let (q, v) = world.joint_state();
        joints.position_rad = q;
        joints.velocity_rad_s = v;
        world.read_texels(&scene.0.hand.pads, &mut frame.pads);
        pressure.peak_kpa = Some(world.food_peak_pressure_kpa(&scene.0.hand.pads));
        pressure.plastic_mm3 = world.soft().map(|s| s.plastic_volume_mm3());
    }
}

/// Act: commands to the servos; gravity on the object once the load is released.
pub fn apply_joint_commands(mut sim: ResMut<SimBackend>, hands: Query<(&JointCommand, &GraspController), With<Hand>>) {
    let Some(world) = sim.world.as_mut() else { return };
    for (cmd, ctrl) in &hands {
        world.command(&cmd.joints);
        world.set_gravity(ctrl.load_released);
    }
}

/// Step: one control tick of physics.
pub fn step_physics(mut sim: ResMut<SimBackend>) {
    if let Some(world) = sim.world.as_mut() {
        world.step_tick();
    }
}

/// Spawn: a fresh world for each new episode, and — when the learner reads vision — the
/// camera's two frames of the object lying on its support (the thesis's protocol: reference
/// frame, object in view, object frame, then the object goes into the hand).
pub fn spawn_episode_world(
    scene: Res<SceneConfig>,
    episode: Res<EpisodeState>,
    mut sim: ResMut<SimBackend>,
    mut rng: ResMut<RolloutRng>,
    mut cameras: Query<&mut DepthFrames>,
    mut fault: ResMut<BackendFault>,
) {
    if episode.generation == sim.built_generation {
        return;
    }
    let s = &scene.0;
    let world = SimWorld::build(&sim.model, &sim.settings, s.controller.rate_hz, &s.pregrasp(), episode.sample.as_ref());
    // A soft food whose mesh cannot be built is not silently simulated rigid: the study stops
    // with the reason (records and learners so far are kept, `summary.json` `stopped`).
    if let Some(e) = world.soft_error() {
        let food = episode.sample.as_ref().map_or("", |f| f.type_name.as_str());
        fault.0 = Some(format!("the soft body of `{food}` could not be built: {e}"));
    }
    sim.world = Some(world);
    sim.built_generation = episode.generation;
    if let (FeatureSource::Vision, Some(sample), Ok(mut frames)) = (s.features, episode.sample.as_ref(), cameras.single_mut()) {
        let (reference, object) = render_frames(&sim.camera, &sample.shape, &mut rng.0);
        *frames = DepthFrames { reference, object, intrinsics: Some(sim.camera.intrinsics()), generation: episode.generation };
    }
}

/// The reference frame and the frame with the object lying on the support at a random spot
/// (±3 cm) and yaw, both with the sensor's noise.
pub fn render_frames(
    cam: &camera::DepthCamera,
    shape: &liftcell_core::food::FoodShape,
    rng: &mut impl rand::Rng,
) -> (liftcell_core::vision::DepthImage, liftcell_core::vision::DepthImage) {
    let reference = cam.render(None, rng);
    let (x, y) = (rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03));
    let yaw = rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2);
    let object = cam.render(Some(&camera::LyingObject::on_support(shape, x, y, yaw)), rng);
    (reference, object)
}
