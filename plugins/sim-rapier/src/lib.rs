//! liftcell-sim-rapier: the simulation backend — the SDH as a rapier3d articulation (rigid
//! bodies and impulse joints) with texel contact sensors, a simulated depth camera, and the
//! thesis's placing protocol.
//!
//! # The backend contract (`liftcell_core::backend`), as the simulation keeps it
//! * `Sense`: joint state and raw texels from the physics; the food's own peak pressure and,
//!   for a soft food, its yielded volume (`FoodPressure`).
//! * `Act`: the hand's `JointCommand` to the servos; a `Load` message switches gravity on the
//!   object on (`Released`) or off (`Supported`): the placing protocol, docs/design.md §7.
//! * `Step`: one control tick of physics (several sub-steps).
//! * `Spawn`: on `ObjectDue`, a fresh world: the hand at the pre-grasp posture, the object
//!   between the distal pads, weightless; with `features: Vision`, the camera's `DepthFrames`.
//!   A soft food whose mesh cannot be built is a `BackendFault`.
// One `unsafe` block, the AVX2 dispatch of the camera's noise (camera.rs), is allowed.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod arm;
pub mod camera;
pub mod model;
pub mod sensing;
pub mod settings;
pub mod soft;
pub mod world;

use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use liftcell_core::backend::{Backend, BackendError, BackendFault, DepthFrames, FoodPressure, LinkPoses, Load, ObjectDue, ObjectPose};
use liftcell_core::error::Issues;
use liftcell_core::hand::{JointCommand, JointState, TactileFrame};
use liftcell_core::scene::FeatureSource;
use liftcell_core::schedule::{CellSystems, Hand, RolloutRng, SceneConfig, Tick};
use model::HandModel;
pub use settings::{Placement, SimSettings};
use std::sync::Arc;
use world::SimWorld;

/// The simulation backend plugin. Build it once per process from the scene (it parses the
/// URDF) and clone it into every roll-out's cell.
#[derive(Clone)]
pub struct SimRapierPlugin {
    model: Arc<HandModel>,
    settings: SimSettings,
    arm: Option<Arc<arm::SimArm>>,
}

impl SimRapierPlugin {
    /// The plugin for checked `settings`, reading the hand model the scene names (and its
    /// arm's, with `arm:`).
    pub fn new(settings: SimSettings, scene: &liftcell_core::scene::Scene) -> Result<Self, model::ModelError> {
        let arm = match &scene.arm {
            Some(config) => Some(Arc::new(arm::SimArm::new(config).map_err(|e| model::ModelError::Arm(e.to_string()))?)),
            None => None,
        };
        Ok(Self { model: Arc::new(HandModel::from_urdf(&scene.urdf_path())?), settings, arm })
    }

    /// The settings it runs with.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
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
    settings: SimSettings,
    camera: camera::DepthCamera,
    /// The arm carrying the palm (a scene with `arm:`).
    arm: Option<Arc<arm::SimArm>>,
    /// Where the arm is: the last trajectory point it reached.
    arm_now: Option<liftcell_core::backend::JointTrajectoryPoint>,
}

impl Backend for SimRapierPlugin {
    const NAME: &'static str = "Sim";
    type Settings = SimSettings;

    fn check(settings: &SimSettings, scene: &liftcell_core::scene::Scene) -> Issues {
        settings::check(settings, scene)
    }

    fn from_settings(settings: SimSettings, scene: &liftcell_core::scene::Scene) -> Result<Self, BackendError> {
        Self::new(settings, scene).map_err(|e| match e {
            model::ModelError::Arm(message) => BackendError::Field { field: "arm.urdf".into(), message },
            e => BackendError::Field { field: "hand.urdf".into(), message: e.to_string() },
        })
    }

    fn gravity_m_s2(settings: &SimSettings) -> f64 {
        settings.gravity_m_s2
    }
}

impl Plugin for SimRapierPlugin {
    fn build(&self, app: &mut App) {
        let scene = app.world().resource::<SceneConfig>().0.clone();
        app.insert_resource(SimBackend {
            model: self.model.clone(),
            world: None,
            settings: self.settings.clone(),
            camera: camera::DepthCamera::new(&scene.camera),
            arm: self.arm.clone(),
            arm_now: None,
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
    mut hands: Query<(&mut JointState, &mut TactileFrame, &mut FoodPressure, &mut LinkPoses), With<Hand>>,
    mut objects: Query<&mut ObjectPose>,
    mut arms: Query<&mut liftcell_core::backend::ArmState, With<liftcell_core::schedule::ArmMarker>>,
) {
    let sim = &mut *sim;
    let Some(world) = sim.world.as_mut() else { return };
    for mut pose in &mut objects {
        pose.0 = world.object_pose();
    }
    if let (Some(arm), Some(now)) = (&sim.arm, &sim.arm_now) {
        for mut state in &mut arms {
            *state = arm.state(now);
        }
    }
    for (mut joints, mut frame, mut pressure, mut links) in &mut hands {
        links.0 = sim.model.links.iter().map(|l| l.name.clone()).zip(world.link_poses()).collect();
        let (q, v) = world.joint_state();
        joints.position_rad = q;
        joints.velocity_rad_s = v;
        world.read_texels(&scene.0.hand.pads, &mut frame.pads);
        pressure.peak_kpa = Some(world.food_peak_pressure_kpa(&scene.0.hand.pads));
        pressure.plastic_mm3 = world.soft().map(|s| s.plastic_volume_mm3());
    }
}

/// Act: commands to the servos; gravity on the object while the load is released.
pub fn apply_joint_commands(
    mut sim: ResMut<SimBackend>,
    clock: Res<liftcell_core::schedule::Clock>,
    hands: Query<&JointCommand, With<Hand>>,
    arms: Query<&liftcell_core::backend::ArmCommand, With<liftcell_core::schedule::ArmMarker>>,
    mut load: MessageReader<Load>,
) {
    let sim = &mut *sim;
    let Some(world) = sim.world.as_mut() else { return };
    for m in load.read() {
        world.set_gravity(*m == Load::Released);
    }
    for cmd in &hands {
        world.command(&cmd.joints);
    }
    // The arm reaches this tick's trajectory point over the tick's sub-steps.
    if let Some(arm) = &sim.arm
        && let Some(Some(target)) = arms.iter().next().map(|c| c.0.clone())
    {
        let from = sim.arm_now.clone().unwrap_or_else(|| target.clone());
        world.carry_palm_through(&arm.palm_poses(&from, &target, clock.dt_s, world.substeps()));
        sim.arm_now = Some(target);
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
    mut due: MessageReader<ObjectDue>,
    mut sim: ResMut<SimBackend>,
    mut rng: ResMut<RolloutRng>,
    mut cameras: Query<&mut DepthFrames>,
    mut fault: ResMut<BackendFault>,
    arms: Query<&liftcell_core::backend::ArmCommand, With<liftcell_core::schedule::ArmMarker>>,
) {
    let Some(object) = due.read().last() else { return };
    let s = &scene.0;
    let world = SimWorld::build(&sim.model, &sim.settings, s.controller.rate_hz, &s.pregrasp(), Some(&object.sample));
    // A soft food whose mesh cannot be built is not silently simulated rigid: the study stops
    // with the reason (records and learners so far are kept, `summary.json` `stopped`).
    if let Some(e) = world.soft_error() {
        fault.0 = Some(format!("the soft body of `{}` could not be built: {e}", object.sample.type_name));
    }
    let mut world = world;
    if let Some(arm) = &sim.arm {
        world.mount_on_arm(&arm.boxes);
        // The episode starts where the cell's first point puts the arm (above the pick, for
        // the approach); without one, at rest at the pick.
        let first = arms.iter().next().and_then(|c| c.0.clone());
        if let Some(p) = &first {
            world.place_palm(&arm.palm(&p.positions_rad));
        }
        sim.arm_now = first.or_else(|| arm.at_pick.clone());
    }
    sim.world = Some(world);
    // With a camera source of its own (a ROS 2 driver) the frames come from there.
    let simulated = s.camera.source == liftcell_core::scene::CameraSource::Simulated;
    if let (FeatureSource::Vision, true, Ok(mut frames)) = (s.features, simulated, cameras.single_mut()) {
        let (reference, image) = render_frames(&sim.camera, &object.sample.shape, &mut rng.0);
        *frames = DepthFrames { reference, object: image, intrinsics: Some(sim.camera.intrinsics()), generation: object.generation, stamps_ns: None };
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
