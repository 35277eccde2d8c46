//! The camera node over the emulator's world (`liftcell sdh-emulator --ros2-camera`); what
//! adds a scene's ROS 2 camera source and live topics to its cells is the study crate's
//! (`liftcell_study::ros2`).

#[cfg(feature = "ros2")]
use liftcell_core::scene::Scene;

/// Runs a camera node over the emulator's world until the process ends: the scene's
/// simulated camera renders the support as the emulator's operator left it (the empty
/// support, or the placed object lying on it), published as a camera driver would.
#[cfg(feature = "ros2")]
pub fn emulator_camera(
    scene: &Scene,
    watch: liftcell_sdh_emulator::SupportWatch,
    config: liftcell_ros2::node::CameraNodeConfig,
) -> Result<liftcell_ros2::node::CameraNode, liftcell_ros2::Ros2Error> {
    use rand::SeedableRng;
    let camera = liftcell_sim_rapier::camera::DepthCamera::new(&scene.camera);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scene.experiment.seed);
    liftcell_ros2::node::CameraNode::start(config, move || {
        let object = watch.view().map(|v| liftcell_sim_rapier::camera::LyingObject::on_support(&v.shape, v.x_m, v.y_m, v.yaw_rad));
        (camera.render(object.as_ref(), &mut rng), camera.intrinsics())
    })
}
