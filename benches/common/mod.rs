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

/// A world squeezing a lettuce, as in the holding phase.
pub fn squeezing_world(scene: &Scene) -> SimWorld {
    use liftcell_core::backend::Backend;
    let settings = &liftcell_sim_rapier::SimRapierPlugin::scene_settings(scene).expect("lettuce_sim.ron selects the simulation");
    let model = HandModel::from_urdf(&scene.urdf_path()).expect("urdf");
    let sample = liftcell_core::food::FoodSample::at_scale(&liftcell_food_lettuce::Lettuce.spec(), 1.0);
    let pre = scene.pregrasp();
    let mut world = SimWorld::build(&model, settings, scene.controller.rate_hz, &pre, Some(&sample));
    let mut cmd: [JointMode; 7] = std::array::from_fn(|j| JointMode::Position { position_rad: pre[j] });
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
