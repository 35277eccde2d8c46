//! What the benchmarks share: the shipped scenes and a world squeezing a lettuce.
#![allow(dead_code, reason = "each bench binary uses only some of these")]

use liftcell_core::food::FoodType;
use liftcell_core::hand::JointMode;
use liftcell_core::scene::Scene;
use liftcell_sim_rapier::model::HandModel;
use liftcell_sim_rapier::world::SimWorld;
use std::path::Path;

pub fn scene() -> (Scene, Vec<liftcell_core::scene::FeedType>) {
    scene_file("scenes/lettuce_sim.ron")
}

pub fn scene_file(path: &str) -> (Scene, Vec<liftcell_core::scene::FeedType>) {
    let mut registry = liftcell::foods();
    liftcell::backends().load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(path), &mut registry).expect("scene")
}

/// `path` with every food of its feed given `body`.
pub fn scene_with_body(path: &str, body: liftcell_core::food::BodyKind) -> (Scene, Vec<liftcell_core::scene::FeedType>) {
    let mut registry = liftcell::foods();
    let mut scene = Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).expect("scene");
    scene.food.types.iter_mut().for_each(|t| t.body = Some(body));
    let feed = scene.resolve_feed(&mut registry).expect("feed");
    (scene, feed)
}

/// The scene's simulated hand at its pre-grasp around a lettuce of scale `scale`, with the
/// command that keeps every joint there, and the hand's model.
fn lettuce_world(scene: &Scene, scale: f64) -> (SimWorld, [JointMode; 7], HandModel, liftcell_core::food::FoodSample) {
    use liftcell_core::backend::Backend;
    let settings = &liftcell_sim_rapier::SimRapierPlugin::scene_settings(scene).expect("lettuce_sim.ron selects the simulation");
    let model = HandModel::from_urdf(&scene.urdf_path()).expect("urdf");
    let sample = liftcell_core::food::FoodSample::at_scale(&liftcell_food_lettuce::Lettuce.spec(), scale);
    let pre = scene.pregrasp();
    let world = SimWorld::build(&model, settings, scene.controller.rate_hz, &pre, Some(&sample));
    (world, std::array::from_fn(|j| JointMode::Position { position_rad: pre[j] }), model, sample)
}

/// A world squeezing a lettuce, as in the holding phase.
pub fn squeezing_world(scene: &Scene) -> SimWorld {
    let (mut world, mut cmd, _, _) = lettuce_world(scene, 1.0);
    cmd[3] = JointMode::Velocity { velocity_rad_s: 0.4, acceleration_rad_s2: None };
    cmd[5] = cmd[3];
    cmd[4] = JointMode::HOLD;
    cmd[6] = JointMode::HOLD;
    world.command(&cmd);
    for _ in 0..60 {
        world.step_tick();
    }
    world
}

/// A world holding a lettuce as an episode's hold does: the distal joints set so the
/// fingertip pads meet it parallel (the scene's `ParallelPads` preshape), the proximal joints
/// closing on a head of the mean scale (0.9) under [`Hold::tick`]'s force loop at 25 N, and
/// the load released once the grip settled. Its contacts are those of a real hold, the two
/// fingertip domes on the head, where [`squeezing_world`] (distal joints at the pre-grasp,
/// closing at full torque) presses the distal links' boxes on it too.
pub struct Hold {
    pub world: SimWorld,
    cmd: [JointMode; 7],
    /// The scene's closing gain (rad/s per N) and closing speed (rad/s).
    kv_close: f64,
    v_close: f64,
}

impl Hold {
    pub fn new(scene: &Scene) -> Self {
        let (world, mut cmd, model, sample) = lettuce_world(scene, 0.9);
        let [_, width, _] = sample.shape.extents_m();
        let pinch = model.kinematics.parallel_pinch(&scene.pregrasp(), width).expect("a head of the mean scale is within the pinch");
        cmd[4] = JointMode::Position { position_rad: pinch.distal_rad };
        cmd[6] = cmd[4];
        let (kv_close, v_close) = (scene.controller.kv_close, scene.controller.v_close_rad_s);
        let mut hold = Self { world, cmd, kv_close, v_close };
        for _ in 0..90 {
            hold.tick();
        }
        hold.world.set_gravity(true);
        for _ in 0..30 {
            hold.tick();
        }
        let (l, r) = (hold.world.pad_force_n(1), hold.world.pad_force_n(5));
        assert!(l > 20.0 && r > 20.0, "the pads do not hold the head: {l} / {r} N");
        hold
    }

    /// One control tick: the proximal joints closing at the scene's closing gain per newton
    /// short of 25 N (0.025 rad/s per N, at most its closing speed), then the physics.
    pub fn tick(&mut self) {
        let force = 0.5 * (self.world.pad_force_n(1) + self.world.pad_force_n(5));
        let close = JointMode::Velocity { velocity_rad_s: (self.kv_close * (25.0 - force)).clamp(-self.v_close, self.v_close), acceleration_rad_s2: None };
        self.cmd[3] = close;
        self.cmd[5] = close;
        self.world.command(&self.cmd);
        self.world.step_tick();
    }
}
