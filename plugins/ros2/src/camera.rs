//! The ROS 2 camera source: the cell's depth frames from any ROS 2 camera driver, on any
//! backend (`camera: (source: Ros2((depth: …, info: …)))`).
//!
//! Per episode, as the thesis takes them (a reference frame without the object, then the
//! object arrives and a frame with it):
//! * `Reference` (after the cell drew the episode's object, before the backend places it):
//!   with `operator: Manual` the person is asked to clear the support first; then the first
//!   frame captured after that moment is the reference.
//! * `Observe` (after the backend placed it): the first frame captured after the placement is
//!   the object frame; the pair, with the intrinsics from CameraInfo's K and both header
//!   stamps, becomes the camera's `DepthFrames`, which the cell's vision measures next.
//!
//! A frame is used only if its header stamp is after the request and no older than
//! `max_age_s` when it is used; a frame that is malformed ([`crate::frames::FrameError`]) is
//! skipped. When no usable frame comes within `timeout_s` the camera counts as lost: the
//! backend fault ends the episode (`link_lost`) and the study keeps what it has done, as a
//! lost hand link does. Before each wait the cell says on `/liftcell/camera_request` what it
//! waits for, for an operator's screen or a conveyor's controller.
//!
//! The subscription is best effort with a history of one, which matches drivers that publish
//! best effort (sensor data QoS) and reliable alike, and keeps at most one frame of each
//! topic in memory however fast the driver publishes.

use crate::Ros2Error;
use crate::frames::depth_frame;
use crate::msgs::{CameraInfo, Image, StringMsg};
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use liftcell_core::backend::{BackendFault, DepthFrames, ManualOperator, ObjectDue};
use liftcell_core::scene::{FeatureSource, Ros2Camera};
use liftcell_core::schedule::{CellSystems, SceneConfig, Tick};
use liftcell_core::vision::{DepthImage, Intrinsics};
use ros2_client::qos::{Durability, History};
use ros2_client::{MessageTypeName, Name, Node, Publisher, QosProfile, Subscription};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The camera's DDS entities, shared by the cell's systems.
pub struct CameraLink {
    config: Ros2Camera,
    // Kept alive with the subscriptions.
    _node: Mutex<Node>,
    image: Mutex<Subscription<Image>>,
    info: Mutex<Subscription<CameraInfo>>,
    request: Mutex<Publisher<StringMsg>>,
    latest_info: Mutex<Option<CameraInfo>>,
}

/// A usable frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Depth, mm.
    pub image: DepthImage,
    /// From CameraInfo's K.
    pub intrinsics: Intrinsics,
    /// The header stamp, ns since the Unix epoch.
    pub stamp_ns: u64,
}

/// An absolute topic as the client's name: namespace and base name.
pub(crate) fn ros_name(topic: &str) -> Result<Name, Ros2Error> {
    let (ns, base) = topic.rsplit_once('/').ok_or_else(|| Ros2Error::Name(format!("`{topic}` is not an absolute topic name")))?;
    Name::new(if ns.is_empty() { "/" } else { ns }, base).map_err(|e| Ros2Error::Name(format!("`{topic}`: {e:?}")))
}

/// `pkg/msg/Name` as the client's type name.
pub(crate) fn type_name(ty: &str) -> MessageTypeName {
    let mut parts = ty.split('/');
    let pkg = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, name)
}

impl CameraLink {
    /// Subscribes to the camera's topics on `domain`.
    pub fn open(config: &Ros2Camera, domain: u16) -> Result<Self, Ros2Error> {
        let mut node = crate::dds::node(domain, "camera_source")?;
        let qos = QosProfile::subscription_default().reliability_best_effort().durability(Durability::Volatile).history(History::KeepLast { depth: 1 });
        let image_topic = crate::dds::topic(&mut node, &config.depth, crate::msgs::types::IMAGE, &qos)?;
        let info_topic = crate::dds::topic(&mut node, &config.info, crate::msgs::types::CAMERA_INFO, &qos)?;
        let image = node.create_subscription::<Image>(&image_topic, Some(qos.clone())).map_err(|e| Ros2Error::Dds(format!("{}: {e:?}", config.depth)))?;
        let info = node.create_subscription::<CameraInfo>(&info_topic, Some(qos.clone())).map_err(|e| Ros2Error::Dds(format!("{}: {e:?}", config.info)))?;
        let request_qos = QosProfile::publisher_default().durability(Durability::Volatile).history(History::KeepLast { depth: 10 });
        let request_topic = crate::dds::topic(&mut node, crate::topics::CAMERA_REQUEST, crate::msgs::types::STRING, &request_qos)?;
        let request = node.create_publisher::<StringMsg>(&request_topic, None).map_err(|e| Ros2Error::Dds(format!("{e:?}")))?;
        Ok(Self {
            config: config.clone(),
            _node: Mutex::new(node),
            image: Mutex::new(image),
            info: Mutex::new(info),
            request: Mutex::new(request),
            latest_info: Mutex::new(None),
        })
    }

    /// Waits until the driver is discovered and a frame of any age has arrived (bounded by
    /// `timeout_s`), so that the first episode's waits are one frame long, not a DDS
    /// discovery: a real hand's dead-man timer would otherwise stop it while the cell waits.
    pub fn warm_up(&self) -> Result<(), Ros2Error> {
        let start = Instant::now();
        let timeout = Duration::from_secs_f64(self.config.timeout_s);
        loop {
            if let Ok(sub) = self.image.lock() {
                // A sample that arrived but does not decode still says the driver is there.
                if !matches!(sub.take(), Ok(None)) {
                    return Ok(());
                }
            }
            if start.elapsed() >= timeout {
                return Err(Ros2Error::Camera(format!(
                    "camera: no frame arrived on {} within timeout_s = {} s (is the driver running on this DDS domain? `ros2 topic hz {}` shows it)",
                    self.config.depth, self.config.timeout_s, self.config.depth
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Says what the cell waits for (`reference 12`, `object 12`).
    pub fn announce(&self, what: &str) {
        if let Ok(p) = self.request.lock() {
            let _ = p.publish(StringMsg { data: what.to_owned() });
        }
    }

    /// The first usable frame captured after `after_ns` (by its header stamp), no older than
    /// `max_age_s` when taken; an error after `timeout_s` without one, with the last reason a
    /// frame was not used.
    pub fn wait_frame(&self, after_ns: u64) -> Result<Frame, Ros2Error> {
        let start = Instant::now();
        let timeout = Duration::from_secs_f64(self.config.timeout_s);
        let max_age_ns = (self.config.max_age_s * 1e9) as u64;
        let mut last_problem: Option<String> = None;
        let mut frames_seen = 0u64;
        loop {
            if let Ok(sub) = self.info.lock() {
                while let Ok(Some((info, _))) = sub.take() {
                    if let Ok(mut l) = self.latest_info.lock() {
                        *l = Some(info);
                    }
                }
            }
            let mut newest: Option<Image> = None;
            if let Ok(sub) = self.image.lock() {
                loop {
                    match sub.take() {
                        Ok(Some((img, _))) => newest = Some(img),
                        Ok(None) => break,
                        Err(e) => {
                            // A sample that does not decode (a bound, a wrong type): skipped.
                            last_problem = Some(format!("a sample did not decode: {e:?}"));
                            frames_seen += 1;
                        }
                    }
                }
            }
            if let Some(img) = newest {
                frames_seen += 1;
                let stamp = img.header.stamp.ns();
                let now = crate::dds::now_ns();
                if stamp <= after_ns {
                    last_problem = Some(format!("frames were captured before the request ({:.3} s earlier)", (after_ns - stamp) as f64 / 1e9));
                } else if now.saturating_sub(stamp) > max_age_ns {
                    last_problem = Some(format!("a frame stamped {:.3} s ago is older than max_age_s = {}", (now - stamp) as f64 / 1e9, self.config.max_age_s));
                } else {
                    let info = self.latest_info.lock().ok().and_then(|l| l.clone());
                    match depth_frame(&img, info.as_ref()) {
                        Ok((image, intrinsics)) => return Ok(Frame { image, intrinsics, stamp_ns: stamp }),
                        Err(e) => last_problem = Some(e.to_string()),
                    }
                }
            }
            if start.elapsed() >= timeout {
                let why = match (frames_seen, last_problem) {
                    (0, _) => format!("no frame arrived on {}", self.config.depth),
                    (_, Some(p)) => format!("no usable frame on {} ({frames_seen} seen; the last: {p})", self.config.depth),
                    (_, None) => format!("no usable frame on {}", self.config.depth),
                };
                return Err(Ros2Error::Camera(format!("camera lost: {why} within timeout_s = {} s", self.config.timeout_s)));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The camera source's state in a cell: the link and the reference frame of the episode in
/// progress.
#[derive(Resource, Clone)]
pub struct CameraSource {
    /// The link (shared by the cell's systems).
    pub link: Arc<CameraLink>,
    reference: Arc<Mutex<Option<(u64, Frame)>>>,
}

/// Installs the ROS 2 camera source in a cell.
#[derive(Clone)]
pub struct Ros2CameraPlugin {
    /// The opened link.
    pub link: Arc<CameraLink>,
}

impl Plugin for Ros2CameraPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(CameraSource { link: self.link.clone(), reference: Arc::new(Mutex::new(None)) });
        app.add_systems(Tick, (take_reference.in_set(CellSystems::Reference), take_object.in_set(CellSystems::Observe)));
    }
}

/// Reference: the empty support, before the object is placed.
pub fn take_reference(
    scene: Res<SceneConfig>,
    source: Res<CameraSource>,
    operator: Option<Res<ManualOperator>>,
    mut fault: ResMut<BackendFault>,
    mut due: MessageReader<ObjectDue>,
) {
    let Some(object) = due.read().last() else { return };
    if scene.0.features != FeatureSource::Vision || fault.0.is_some() {
        return;
    }
    if operator.is_some() {
        eprintln!("episode {}: take everything off the support (the camera's reference frame), then press Enter", object.episode);
        let mut line = String::new();
        if std::io::stdin().read_line(&mut line).map_or(true, |n| n == 0) {
            fault.0 = Some("the operator's input closed".into());
            return;
        }
    }
    source.link.announce(&format!("reference {}", object.generation));
    match source.link.wait_frame(crate::dds::now_ns()) {
        Ok(frame) => {
            if let Ok(mut r) = source.reference.lock() {
                *r = Some((object.generation, frame));
            }
        }
        Err(e) => fault.0 = Some(e.to_string()),
    }
}

/// Observe: the frame with the object, after it was placed; the pair becomes `DepthFrames`.
pub fn take_object(
    scene: Res<SceneConfig>,
    source: Res<CameraSource>,
    mut fault: ResMut<BackendFault>,
    mut due: MessageReader<ObjectDue>,
    mut cameras: Query<&mut DepthFrames>,
) {
    let Some(object) = due.read().last() else { return };
    if scene.0.features != FeatureSource::Vision || fault.0.is_some() {
        return;
    }
    let Some((generation, reference)) = source.reference.lock().ok().and_then(|mut r| r.take()) else { return };
    if generation != object.generation {
        return;
    }
    source.link.announce(&format!("object {}", object.generation));
    match source.link.wait_frame(crate::dds::now_ns()) {
        Ok(frame) => {
            let Ok(mut frames) = cameras.single_mut() else { return };
            if (frame.image.width, frame.image.height) != (reference.image.width, reference.image.height) {
                fault.0 = Some(format!(
                    "camera: the object frame is {}×{} px, the reference {}×{}",
                    frame.image.width, frame.image.height, reference.image.width, reference.image.height
                ));
                return;
            }
            *frames = DepthFrames {
                reference: reference.image,
                object: frame.image,
                intrinsics: Some(frame.intrinsics),
                generation,
                stamps_ns: Some([reference.stamp_ns, frame.stamp_ns]),
            };
        }
        Err(e) => fault.0 = Some(e.to_string()),
    }
}
