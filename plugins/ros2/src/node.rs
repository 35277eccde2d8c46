//! A camera node: publishes depth frames and their CameraInfo on ROS 2 as a camera driver
//! does (`16UC1` in mm, header stamps of the capture time, the optical frame, CameraInfo with
//! the same stamp and size). `liftcell sdh-emulator --ros2-camera` runs one over the
//! emulator's world, so the thesis's real-world experiment runs end to end without hardware.

use crate::msgs::{CameraInfo, Header, Image, Time, depth_image};
use liftcell_core::vision::{DepthImage, Intrinsics};
use ros2_client::qos::{Durability, History};
use ros2_client::{Publisher, QosProfile};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Where and how the node publishes.
#[derive(Debug, Clone)]
pub struct CameraNodeConfig {
    /// DDS domain.
    pub domain: u16,
    /// Depth image topic.
    pub depth: String,
    /// CameraInfo topic.
    pub info: String,
    /// Frames per second.
    pub rate_hz: f64,
    /// Reliable (`true`) or best effort (the sensor-data QoS most drivers use).
    pub reliable: bool,
}

impl Default for CameraNodeConfig {
    fn default() -> Self {
        Self { domain: 0, depth: "/camera/depth/image_rect_raw".into(), info: "/camera/depth/camera_info".into(), rate_hz: 30.0, reliable: false }
    }
}

/// A running camera node; dropping it stops it.
pub struct CameraNode {
    stop: Arc<AtomicBool>,
    /// Frames published.
    pub frames: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl CameraNode {
    /// Starts publishing what `capture` sees, `rate_hz` times a second.
    pub fn start(config: CameraNodeConfig, mut capture: impl FnMut() -> (DepthImage, Intrinsics) + Send + 'static) -> Result<Self, crate::Ros2Error> {
        let mut node = crate::dds::node(config.domain, "camera_node")?;
        let base = QosProfile::publisher_default().durability(Durability::Volatile).history(History::KeepLast { depth: 1 });
        let qos = if config.reliable { base } else { base.reliability_best_effort() };
        let image_topic = crate::dds::topic(&mut node, &config.depth, crate::msgs::types::IMAGE, &qos)?;
        let info_topic = crate::dds::topic(&mut node, &config.info, crate::msgs::types::CAMERA_INFO, &qos)?;
        let image: Publisher<Image> = node.create_publisher(&image_topic, None).map_err(|e| crate::Ros2Error::Dds(format!("{e:?}")))?;
        let info: Publisher<CameraInfo> = node.create_publisher(&info_topic, None).map_err(|e| crate::Ros2Error::Dds(format!("{e:?}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(AtomicU64::new(0));
        let (s, f) = (stop.clone(), frames.clone());
        let period = Duration::from_secs_f64(1.0 / config.rate_hz.clamp(0.1, 1000.0));
        let thread = std::thread::Builder::new()
            .name("liftcell-camera-node".into())
            .spawn(move || {
                let _node = node;
                let mut next = Instant::now();
                while !s.load(Ordering::Relaxed) {
                    let stamp = Time::now();
                    let (frame, k) = capture();
                    let header = Header { stamp, frame_id: crate::topics::OPTICAL_FRAME.into() };
                    let _ = info.publish(CameraInfo::pinhole(header.clone(), frame.width as u32, frame.height as u32, &k));
                    let _ = image.publish(depth_image(header, &frame));
                    f.fetch_add(1, Ordering::Relaxed);
                    next += period;
                    let now = Instant::now();
                    if next > now {
                        std::thread::sleep(next - now);
                    } else {
                        next = now;
                    }
                }
            })
            .map_err(|source| crate::Ros2Error::Thread { what: "camera node", source })?;
        Ok(Self { stop, frames, thread: Some(thread) })
    }
}

impl Drop for CameraNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
