//! The cell live on ROS 2 (`live: Some((…))`): what a ROS 2 tool (RViz, Foxglove,
//! `ros2 topic echo`) sees while the cell runs. Every tick the cell hands a copy of the tick
//! (the recording's [`TickRecord`], made by the same function) to a publisher thread over a
//! bounded queue, so the control loop never waits for the network; the thread turns it into
//! the messages of [`crate::topics::tick_messages`] (the same as `export --mcap`) and
//! publishes them. Each episode's depth frames and its `episodes.csv` row follow when they
//! exist. A full queue drops ticks rather than slowing the tick (counted).

use crate::Ros2Error;
use crate::msgs::{CameraInfo, CellMessage, Float64, Image, JointState, StringMsg, TfMessage, Time, UInt16MultiArray};
use crate::topics::{CellNames, episode_message, frame_messages, tick_messages};
use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use liftcell_core::backend::{DepthFrames, FoodPressure, LinkPoses, ObjectPose};
use liftcell_core::control::GraspController;
use liftcell_core::episode::{EpisodeLog, EpisodeRecord, EpisodeState};
use liftcell_core::hand::{JointCommand, JointState as HandJoints, TactileFrame};
use liftcell_core::record::{TickRecord, tick_record};
use liftcell_core::schedule::{CellSystems, Clock, Hand, Tick};
use ros2_client::qos::{Durability, History};
use ros2_client::{Node, Publisher, QosProfile};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};

/// Formats an episode's `episodes.csv` header line and row (the CLI's results writer).
pub type EpisodeRow = Arc<dyn Fn(&EpisodeRecord) -> (String, String) + Send + Sync>;

/// What the cell hands the publisher thread.
pub enum LiveItem {
    /// A finished tick, with the links' poses the backend reported (the thread completes
    /// the rest through the kinematics, off the control loop).
    Tick(Box<TickRecord>, Time, Vec<(String, [f64; 7])>),
    /// An episode's depth frames (reference, object) with their stamps and intrinsics.
    Frames(Box<(liftcell_core::vision::DepthImage, liftcell_core::vision::DepthImage)>, liftcell_core::vision::Intrinsics, [Time; 2]),
    /// A finished episode's header line and row.
    Episode(String, String),
}

/// The publisher side: the queue into the thread, and what was dropped.
pub struct LiveLink {
    tx: Mutex<SyncSender<LiveItem>>,
    /// Items in the queue (the control loop skips a tick's copy when it is full).
    queued: Arc<AtomicU64>,
    /// Items dropped because the queue was full.
    pub dropped: AtomicU64,
    /// Items published.
    pub published: Arc<AtomicU64>,
}

/// Ticks the queue holds before it drops (about 8 s at 30 Hz).
pub const QUEUE: usize = 256;

impl LiveLink {
    /// Starts the publisher thread on `domain`.
    pub fn start(
        domain: u16,
        names: CellNames,
        kinematics: Option<(Arc<liftcell_core::kinematics::HandKinematics>, Vec<String>)>,
    ) -> Result<Arc<Self>, Ros2Error> {
        let mut node = crate::dds::node(domain, "cell")?;
        let mut publishers: HashMap<String, AnyPublisher> = HashMap::new();
        for (topic, m) in every_topic(names.arm.is_some()) {
            publishers.insert(topic.clone(), publisher(&mut node, &topic, &m)?);
        }
        let (tx, rx) = sync_channel(QUEUE);
        let published = Arc::new(AtomicU64::new(0));
        let queued = Arc::new(AtomicU64::new(0));
        let (count, q) = (published.clone(), queued.clone());
        std::thread::Builder::new()
            .name("liftcell-live".into())
            .spawn(move || publish_loop(node, publishers, names, kinematics, rx, &count, &q))
            .map_err(|source| Ros2Error::Thread { what: "live publisher", source })?;
        Ok(Arc::new(Self { tx: Mutex::new(tx), queued, dropped: AtomicU64::new(0), published }))
    }

    /// Whether the queue is full (the next item would be dropped).
    pub fn full(&self) -> bool {
        self.queued.load(Ordering::Relaxed) as usize >= QUEUE
    }

    /// Hands an item to the thread without waiting.
    pub fn send(&self, item: LiveItem) {
        let Ok(tx) = self.tx.lock() else { return };
        match tx.try_send(item) {
            Ok(()) => {
                self.queued.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

enum AnyPublisher {
    Joints(Publisher<JointState>),
    Tf(Publisher<TfMessage>),
    Pad(Publisher<UInt16MultiArray>),
    Force(Publisher<Float64>),
    Text(Publisher<StringMsg>),
    Image(Publisher<Image>),
    Info(Publisher<CameraInfo>),
}

/// The QoS of the live topics (docs/ros2.md): reliable, volatile, the last 10 kept (`/tf`
/// the last 100, as tf2's broadcaster).
pub fn live_qos(topic: &str) -> QosProfile {
    let depth = if topic == crate::topics::TF { 100 } else { 10 };
    QosProfile::publisher_default().durability(Durability::Volatile).history(History::KeepLast { depth })
}

fn publisher(node: &mut Node, topic: &str, m: &CellMessage) -> Result<AnyPublisher, Ros2Error> {
    let qos = live_qos(topic);
    let t = crate::dds::topic(node, topic, m.type_name(), &qos)?;
    let e = |e| Ros2Error::Dds(format!("{topic}: {e:?}"));
    Ok(match m {
        CellMessage::Joints(_) => AnyPublisher::Joints(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Tf(_) => AnyPublisher::Tf(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Pad(_) => AnyPublisher::Pad(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Force(_) => AnyPublisher::Force(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Text(_) => AnyPublisher::Text(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Image(_) => AnyPublisher::Image(node.create_publisher(&t, None).map_err(e)?),
        CellMessage::Info(_) => AnyPublisher::Info(node.create_publisher(&t, None).map_err(e)?),
    })
}

fn publish(p: &AnyPublisher, m: CellMessage) -> bool {
    match (p, m) {
        (AnyPublisher::Joints(p), CellMessage::Joints(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Tf(p), CellMessage::Tf(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Pad(p), CellMessage::Pad(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Force(p), CellMessage::Force(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Text(p), CellMessage::Text(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Image(p), CellMessage::Image(m)) => p.publish(m).is_ok(),
        (AnyPublisher::Info(p), CellMessage::Info(m)) => p.publish(*m).is_ok(),
        _ => false,
    }
}

/// Every live topic with a message of its type: the publishers are made before the first
/// tick, so that subscribers discover them while the cell starts and miss nothing of it.
fn every_topic(arm: bool) -> Vec<(String, CellMessage)> {
    use crate::topics as t;
    let mut v = vec![
        (t::JOINT_STATES.to_owned(), CellMessage::Joints(JointState::default())),
        (t::TF.to_owned(), CellMessage::Tf(TfMessage::default())),
        (t::DESIRED_FORCE.to_owned(), CellMessage::Force(Float64::default())),
        (t::GRASP_FORCE.to_owned(), CellMessage::Force(Float64::default())),
        (t::DISTURBANCE.to_owned(), CellMessage::Force(Float64::default())),
        (t::PHASE.to_owned(), CellMessage::Text(StringMsg::default())),
        (t::EPISODE.to_owned(), CellMessage::Text(StringMsg::default())),
        (t::DEPTH_IMAGE.to_owned(), CellMessage::Image(Image::default())),
        (t::DEPTH_REFERENCE.to_owned(), CellMessage::Image(Image::default())),
        (t::CAMERA_INFO.to_owned(), CellMessage::Info(Box::default())),
    ];
    v.extend((0..liftcell_core::hand::NUM_PADS).map(|m| (t::pad_topic(m), CellMessage::Pad(UInt16MultiArray::default()))));
    if arm {
        v.push((t::ARM_JOINT_STATES.to_owned(), CellMessage::Joints(JointState::default())));
    }
    v
}

fn publish_loop(
    mut node: Node,
    mut publishers: HashMap<String, AnyPublisher>,
    names: CellNames,
    kinematics: Option<(Arc<liftcell_core::kinematics::HandKinematics>, Vec<String>)>,
    rx: Receiver<LiveItem>,
    count: &AtomicU64,
    queued: &AtomicU64,
) {
    while let Ok(item) = rx.recv() {
        queued.fetch_sub(1, Ordering::Relaxed);
        let messages = match item {
            LiveItem::Tick(mut t, stamp, reported) => {
                if let Some((k, link_names)) = &kinematics {
                    t.links = liftcell_core::record::world_links(k, link_names, &t.position_rad, &reported, &t.palm());
                }
                tick_messages(&t, &names, stamp)
            }
            LiveItem::Frames(pair, k, stamps) => frame_messages(stamps, &pair.0, &pair.1, &k),
            LiveItem::Episode(header, row) => vec![(crate::topics::EPISODE.to_owned(), episode_message(&header, &row))],
        };
        for (topic, m) in messages {
            if !publishers.contains_key(&topic) {
                match publisher(&mut node, &topic, &m) {
                    Ok(p) => {
                        publishers.insert(topic.clone(), p);
                    }
                    Err(e) => {
                        eprintln!("live: {e}");
                        continue;
                    }
                }
            }
            if publishers.get(&topic).is_some_and(|p| publish(p, m)) {
                count.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// The live bridge in a cell.
#[derive(Resource, Clone)]
pub struct LiveBridge {
    /// The publisher side.
    pub link: Arc<LiveLink>,
    row: EpisodeRow,
    episodes_sent: usize,
    frames_sent: u64,
}

/// Installs the live bridge in a cell.
#[derive(Clone)]
pub struct LivePlugin {
    /// The publisher side (one per process, shared by its cells).
    pub link: Arc<LiveLink>,
    /// The `episodes.csv` row of an episode.
    pub row: EpisodeRow,
}

impl Plugin for LivePlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(LiveBridge { link: self.link.clone(), row: self.row.clone(), episodes_sent: 0, frames_sent: 0 });
        app.add_systems(Tick, publish_tick.in_set(CellSystems::Observe).after(crate::camera::take_object));
    }
}

type LiveHand<'a> =
    (&'a HandJoints, &'a TactileFrame, &'a JointCommand, &'a FoodPressure, &'a GraspController, &'a liftcell_core::afferents::Afferents, &'a LinkPoses);

/// Observe: hands the finished tick (and any new frames or finished episode) to the thread.
#[allow(clippy::too_many_arguments, reason = "a bevy system takes the resources and queries it reads as its parameters")]
pub fn publish_tick(
    mut bridge: ResMut<LiveBridge>,
    clock: Res<Clock>,
    episode: Res<EpisodeState>,
    log: Res<EpisodeLog>,
    hands: Query<LiveHand<'_>, With<Hand>>,
    objects: Query<&ObjectPose>,
    cameras: Query<&DepthFrames>,
    scene: Res<liftcell_core::schedule::SceneConfig>,
    arms: Query<liftcell_core::record::ArmView<'static>, With<liftcell_core::schedule::ArmMarker>>,
) {
    let now = Time::now();
    if let Ok(f) = cameras.single()
        && f.generation > bridge.frames_sent
        && f.intrinsics.is_some()
    {
        bridge.frames_sent = f.generation;
        let stamps = f.stamps_ns.map_or([now, now], |s| s.map(Time::from_ns));
        bridge.link.send(LiveItem::Frames(
            Box::new((f.reference.clone(), f.object.clone())),
            f.intrinsics.unwrap_or(liftcell_core::vision::Intrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0 }),
            stamps,
        ));
    }
    // A full queue drops this tick: skip copying it at all.
    if let (Ok(hand), false) = (hands.single(), bridge.link.full()) {
        let reported = hand.6.0.clone();
        let arm = liftcell_core::record::arm_of(&scene.0, &arms);
        let t = tick_record(&clock, &episode, hand, &objects, None, arm);
        bridge.link.send(LiveItem::Tick(Box::new(t), now, reported));
    }
    while bridge.episodes_sent < log.records.len() {
        let (header, row) = (bridge.row)(&log.records[bridge.episodes_sent]);
        bridge.episodes_sent += 1;
        bridge.link.send(LiveItem::Episode(header, row));
    }
}
