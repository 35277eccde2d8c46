//! `liftcell export DIR --mcap OUT.mcap`: a recording as an MCAP file of ROS 2 messages (CDR,
//! with their `ros2msg` schemas), for Foxglove and the ROS 2 tools. Topics
//! (docs/viewer.md lists them with their fields):
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState` | the seven joints (URDF names), rad, rad/s |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | every link and the object in `world` |
//! | `/camera/depth/image_raw` | `sensor_msgs/msg/Image` | the object frame, `16UC1`, mm |
//! | `/camera/depth/reference/image_raw` | `sensor_msgs/msg/Image` | the support without it |
//! | `/camera/depth/camera_info` | `sensor_msgs/msg/CameraInfo` | pinhole intrinsics |
//! | `/tactile/<pad>` | `std_msgs/msg/UInt16MultiArray` | raw texels, layout `rows` × `cols` |
//! | `/grasp/desired_force`, `/grasp/grasp_force`, `/grasp/disturbance` | `std_msgs/msg/Float64` | N |
//! | `/grasp/phase` | `std_msgs/msg/String` | `Idle`, `Closing`, `Holding`, `Opening` |
//! | `/arm/joint_states` | `sensor_msgs/msg/JointState` | with `arm:`: the arm's joints (URDF names), rad, rad/s |
//!
//! With `arm:`, `/tf` also carries the arm's links and its tool link.
//!
//! Time stamps are the simulated (or wall) tick times: tick / control rate.

use crate::view::Recorded;
use liftcell_core::scene::Scene;
use liftcell_core::vision::DepthImage;
use liftcell_ros2::msgs::{CellMessage, Time};
use liftcell_ros2::topics::{CellNames, frame_messages, tick_messages};
use std::collections::BTreeMap;
use std::path::Path;

pub use liftcell_ros2::topics::pad_topic;

/// Why an MCAP could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The scene's hand or arm (its URDF) cannot be read for the topics' names.
    #[error("the scene's hand or arm: {0}")]
    Hand(String),
    /// A depth frame the recording names cannot be read.
    #[error("the recording's depth frame is unreadable: {0}")]
    Frame(#[source] liftcell_core::vision::DepthError),
    /// A message that cannot be encoded.
    #[error("encoding a message: {0}")]
    Encode(String),
    /// The MCAP writer failed (the disk, most often).
    #[error("writing the MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// Flushing the file failed.
    #[error("writing the MCAP: {0}")]
    Io(#[from] std::io::Error),
}

struct Out<W: std::io::Write + std::io::Seek> {
    w: mcap::Writer<W>,
    channels: BTreeMap<String, u16>,
    schema_ids: BTreeMap<&'static str, u16>,
    sequence: u32,
}

impl<W: std::io::Write + std::io::Seek> Out<W> {
    fn channel(&mut self, topic: &str, ty: &'static str) -> Result<u16, ExportError> {
        if let Some(&c) = self.channels.get(topic) {
            return Ok(c);
        }
        let schema = *self.schema_ids.get(ty).ok_or_else(|| ExportError::Encode(format!("no schema {ty}")))?;
        let c = self.w.add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        self.channels.insert(topic.to_owned(), c);
        Ok(c)
    }
    fn write(&mut self, topic: &str, t_ns: u64, m: &CellMessage) -> Result<(), ExportError> {
        let channel_id = self.channel(topic, m.type_name())?;
        self.sequence += 1;
        let data = m.encode().map_err(ExportError::Encode)?;
        let header = mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time: t_ns, publish_time: t_ns };
        Ok(self.w.write_to_known_channel(&header, &data)?)
    }
}

/// Writes the recording as MCAP into `out` (the CLI gives it the temporary file of an atomic
/// write); returns the number of messages. The messages are the live
/// bridge's ([`liftcell_ros2::topics`]), stamped with the tick's time.
pub fn export_mcap(dir: &Path, rec: &Recorded, scene: &Scene, out: &mut std::fs::File) -> Result<u32, ExportError> {
    let names = CellNames::of_scene(scene).map_err(|e| ExportError::Hand(e.to_string()))?;
    let w = mcap::Writer::new(std::io::BufWriter::new(out))?;
    let mut o = Out { w, channels: BTreeMap::new(), schema_ids: BTreeMap::new(), sequence: 0 };
    for name in liftcell_ros2::msgs::types::ALL {
        let text = liftcell_ros2::msgs::schema(name).unwrap_or_default();
        let id = o.w.add_schema(name, "ros2msg", text.as_bytes())?;
        o.schema_ids.insert(name, id);
    }
    let ns_per_tick = 1e9 / scene.controller.rate_hz;
    for t in &rec.ticks {
        let t_ns = (t.tick as f64 * ns_per_tick).round() as u64;
        let stamp = Time::from_ns(t_ns);
        if let Some(k) = t.intrinsics {
            let base = dir.join("frames").join(format!("gen-{}", t.generation));
            let read = |name: &str| {
                let p = base.with_extension(name);
                DepthImage::read_png(&p).map_err(ExportError::Frame)
            };
            let (reference, object) = (read("reference.png")?, read("object.png")?);
            for (topic, m) in frame_messages([stamp, stamp], &reference, &object, &k) {
                o.write(&topic, t_ns, &m)?;
            }
        }
        for (topic, m) in tick_messages(t, &names, stamp) {
            o.write(&topic, t_ns, &m)?;
        }
    }
    o.w.finish()?;
    std::io::Write::flush(&mut o.w.into_inner())?;
    Ok(o.sequence)
}
