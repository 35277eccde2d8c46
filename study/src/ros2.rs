//! The cell on ROS 2, put together: a scene's ROS 2 camera source and its live topics added
//! to each roll-out's cell ([`extend`]). The DDS stack is the `ros2` cargo feature; without
//! it a scene that asks for ROS 2 is refused with what to build.

use crate::StudyError;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeatureSource, FeedType, Scene};

/// Whether the scene needs the DDS stack: a ROS 2 camera that the learner reads, or live
/// topics.
pub fn wanted(scene: &Scene) -> bool {
    (scene.camera.source.ros2().is_some() && scene.features == FeatureSource::Vision) || scene.live.is_some()
}

/// `backend` with the scene's ROS 2 camera source and live bridge in each cell. A ROS 2
/// camera is one camera: its cells run one at a time (the installer becomes exclusive).
#[cfg(feature = "ros2")]
#[allow(clippy::boxed_local, reason = "the installer comes boxed from the registry and goes back boxed; the build without ROS 2 has the same signature")]
pub fn extend(scene: &Scene, feed: &[FeedType], algorithm: Algorithm, backend: Box<BackendInstaller>) -> Result<Box<BackendInstaller>, StudyError> {
    use liftcell_core::scene::ros_domain;
    use liftcell_ros2::camera::{CameraLink, Ros2CameraPlugin};
    use liftcell_ros2::live::{EpisodeRow, LiveLink, LivePlugin};
    use std::sync::Arc;
    let mut backend = *backend;
    if let (Some(cam), FeatureSource::Vision) = (scene.camera.source.ros2(), scene.features) {
        let domain = ros_domain(cam.domain).map_err(|e| StudyError::Ros2(format!("camera.source.domain: {e}")))?;
        let link = Arc::new(CameraLink::open(cam, domain)?);
        link.warm_up()?;
        backend = backend.and_then(move |app: &mut bevy_app::App| {
            app.add_plugins(Ros2CameraPlugin { link: link.clone() });
        });
        backend.exclusive = true;
    }
    if let Some(live) = &scene.live {
        let domain = ros_domain(live.domain).map_err(|e| StudyError::Ros2(format!("live.domain: {e}")))?;
        let urdf = scene.urdf_path();
        let names = liftcell_ros2::topics::CellNames::of_scene(scene)?;
        let kinematics = liftcell_core::kinematics::HandKinematics::cached(&urdf).ok().map(|k| (k, names.links.clone()));
        let link = LiveLink::start(domain, names, kinematics)?;
        let (columns, features_of) = crate::results::feature_columns(feed);
        let arm = scene.arm.is_some();
        let header = crate::results::csv_line(&crate::results::episode_header(&columns, arm));
        let row: EpisodeRow =
            Arc::new(move |r| (header.clone(), crate::results::csv_line(&crate::results::episode_row(algorithm, r, &columns, &features_of, arm))));
        backend = backend.and_then(move |app: &mut bevy_app::App| {
            app.add_plugins(LivePlugin { link: link.clone(), row: row.clone() });
        });
    }
    Ok(Box::new(backend))
}

/// Without the DDS stack: a scene that needs it is refused with what to build.
#[cfg(not(feature = "ros2"))]
pub fn extend(scene: &Scene, _feed: &[FeedType], _algorithm: Algorithm, backend: Box<BackendInstaller>) -> Result<Box<BackendInstaller>, StudyError> {
    if wanted(scene) {
        return Err(StudyError::Ros2(format!(
            "{} asks for ROS 2 ({}), but this liftcell was built without it: build with `cargo build --release --features ros2`",
            scene.source.display(),
            if scene.live.is_some() { "live topics" } else { "a ROS 2 camera" }
        )));
    }
    Ok(backend)
}
