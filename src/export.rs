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
//!
//! Time stamps are the simulated (or wall) tick times: tick / control rate.

use crate::view::Recorded;
use liftcell_core::hand::{FIRMWARE_TO_THESIS, NUM_JOINTS, NUM_PADS, pad_cells};
use liftcell_core::scene::Scene;
use liftcell_core::vision::DepthImage;
use std::collections::BTreeMap;
use std::path::Path;

/// A little-endian CDR buffer (XCDR1, the ROS 2 default) with its encapsulation header.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Self(vec![0x00, 0x01, 0x00, 0x00])
    }
    /// Pads to `n`-byte alignment, counted from after the 4-byte header.
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.align(2);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        v.iter().for_each(|x| self.f64(*x));
    }
    fn header(&mut self, stamp_ns: u64, frame: &str) {
        self.i32((stamp_ns / 1_000_000_000) as i32);
        self.u32((stamp_ns % 1_000_000_000) as u32);
        self.string(frame);
    }
}

const SEP: &str = "================================================================================";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id";

fn schema(main: &str, deps: &[&str]) -> String {
    let mut s = main.to_owned();
    for d in deps {
        s.push('\n');
        s.push_str(SEP);
        s.push('\n');
        s.push_str(d);
    }
    s
}

/// The schemas: `(type name, ros2msg text)`.
fn schemas() -> Vec<(&'static str, String)> {
    vec![
        ("sensor_msgs/msg/JointState", schema("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort", &[HEADER, TIME])),
        ("sensor_msgs/msg/Image", schema("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data", &[HEADER, TIME])),
        (
            "sensor_msgs/msg/CameraInfo",
            schema(
                "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi",
                &[HEADER, TIME, "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"],
            ),
        ),
        (
            "tf2_msgs/msg/TFMessage",
            schema(
                "geometry_msgs/TransformStamped[] transforms",
                &[
                    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
                    HEADER,
                    TIME,
                    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
                    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z",
                    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w",
                ],
            ),
        ),
        (
            "std_msgs/msg/UInt16MultiArray",
            schema(
                "std_msgs/MultiArrayLayout layout\nuint16[] data",
                &["MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset", "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride"],
            ),
        ),
        ("std_msgs/msg/Float64", "float64 data".to_owned()),
        ("std_msgs/msg/String", "string data".to_owned()),
    ]
}

/// The name of each thesis joint in the URDF (the revolute joint driving its firmware axis).
fn joint_names(urdf: &Path) -> Result<[String; NUM_JOINTS], String> {
    let robot = liftcell_core::kinematics::read_urdf(urdf).map_err(|e| e.to_string())?;
    let mut names: [String; NUM_JOINTS] = std::array::from_fn(|j| format!("theta_{j}"));
    for j in robot.joints.iter().filter(|j| matches!(j.joint_type, urdf_rs::JointType::Revolute)) {
        if let Ok(axis) = liftcell_core::kinematics::firmware_axis(j) {
            names[FIRMWARE_TO_THESIS[axis]] = j.name.clone();
        }
    }
    Ok(names)
}

/// The name of pad `m`'s topic: `/tactile/f<finger>_<proximal|distal>` (DSA matrix order).
pub fn pad_topic(m: usize) -> String {
    format!("/tactile/m{m}_{}", if m % 2 == 0 { "proximal" } else { "distal" })
}

struct Out<W: std::io::Write + std::io::Seek> {
    w: mcap::Writer<W>,
    channels: BTreeMap<String, u16>,
    schema_ids: BTreeMap<&'static str, u16>,
    sequence: u32,
}

impl<W: std::io::Write + std::io::Seek> Out<W> {
    fn channel(&mut self, topic: &str, ty: &'static str) -> Result<u16, String> {
        if let Some(&c) = self.channels.get(topic) {
            return Ok(c);
        }
        let schema = *self.schema_ids.get(ty).ok_or_else(|| format!("no schema {ty}"))?;
        let c = self.w.add_channel(schema, topic, "cdr", &BTreeMap::new()).map_err(|e| e.to_string())?;
        self.channels.insert(topic.to_owned(), c);
        Ok(c)
    }
    fn write(&mut self, topic: &str, ty: &'static str, t_ns: u64, data: Cdr) -> Result<(), String> {
        let channel_id = self.channel(topic, ty)?;
        self.sequence += 1;
        let header = mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time: t_ns, publish_time: t_ns };
        self.w.write_to_known_channel(&header, &data.0).map_err(|e| e.to_string())
    }
}

fn image(t_ns: u64, d: &DepthImage) -> Cdr {
    let mut c = Cdr::new();
    c.header(t_ns, "camera_depth_optical_frame");
    c.u32(d.height as u32);
    c.u32(d.width as u32);
    c.string("16UC1");
    c.u8(0);
    c.u32(2 * d.width as u32);
    c.u32(2 * d.data.len() as u32);
    for v in &d.data {
        c.0.extend_from_slice(&v.to_le_bytes());
    }
    c
}

fn camera_info(t_ns: u64, d: &DepthImage, k: &liftcell_core::vision::Intrinsics) -> Cdr {
    let mut c = Cdr::new();
    c.header(t_ns, "camera_depth_optical_frame");
    c.u32(d.height as u32);
    c.u32(d.width as u32);
    c.string("plumb_bob");
    c.f64s(&[0.0; 5]);
    [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0].iter().for_each(|v| c.f64(*v));
    [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].iter().for_each(|v| c.f64(*v));
    [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0].iter().for_each(|v| c.f64(*v));
    c.u32(0);
    c.u32(0);
    for _ in 0..4 {
        c.u32(0);
    }
    c.u8(0);
    c
}

fn float(v: f64) -> Cdr {
    let mut c = Cdr::new();
    c.f64(v);
    c
}

/// Writes the recording as MCAP; returns the number of messages.
pub fn export_mcap(dir: &Path, rec: &Recorded, scene: &Scene, out: &Path) -> Result<u32, String> {
    let urdf = scene.urdf_path();
    let names = joint_names(&urdf)?;
    let shapes = liftcell_core::kinematics::link_shapes(&urdf).map_err(|e| e.to_string())?;
    let file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(|e| e.to_string())?;
    let mut o = Out { w, channels: BTreeMap::new(), schema_ids: BTreeMap::new(), sequence: 0 };
    for (name, text) in schemas() {
        let id = o.w.add_schema(name, "ros2msg", text.as_bytes()).map_err(|e| e.to_string())?;
        o.schema_ids.insert(name, id);
    }
    let ns_per_tick = 1e9 / scene.controller.rate_hz;
    for t in &rec.ticks {
        let t_ns = (t.tick as f64 * ns_per_tick).round() as u64;
        if let Some(k) = t.intrinsics {
            let base = dir.join("frames").join(format!("gen-{}", t.generation));
            for (topic, file) in [("/camera/depth/image_raw", "object.png"), ("/camera/depth/reference/image_raw", "reference.png")] {
                let img = DepthImage::read_png(&base.with_extension(file))?;
                if topic == "/camera/depth/image_raw" {
                    o.write("/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo", t_ns, camera_info(t_ns, &img, &k))?;
                }
                o.write(topic, "sensor_msgs/msg/Image", t_ns, image(t_ns, &img))?;
            }
        }
        let mut c = Cdr::new();
        c.header(t_ns, "");
        c.u32(NUM_JOINTS as u32);
        names.iter().for_each(|n| c.string(n));
        c.f64s(&t.position_rad);
        c.f64s(&t.velocity_rad_s);
        c.f64s(&[]);
        o.write("/joint_states", "sensor_msgs/msg/JointState", t_ns, c)?;

        let mut frames: Vec<(&str, [f32; 7])> = shapes.iter().zip(&t.links).map(|(s, p)| (s.name.as_str(), *p)).collect();
        if let Some(p) = t.object_pose {
            frames.push(("object", p));
        }
        let mut c = Cdr::new();
        c.u32(frames.len() as u32);
        for (child, p) in frames {
            c.header(t_ns, "world");
            c.string(child);
            p.iter().for_each(|v| c.f64(f64::from(*v)));
        }
        o.write("/tf", "tf2_msgs/msg/TFMessage", t_ns, c)?;

        for (m, texels) in t.pads.iter().enumerate().take(NUM_PADS) {
            let (cols, rows) = pad_cells(m);
            let mut c = Cdr::new();
            c.u32(2);
            c.string("rows");
            c.u32(rows as u32);
            c.u32((rows * cols) as u32);
            c.string("cols");
            c.u32(cols as u32);
            c.u32(cols as u32);
            c.u32(0);
            c.u32(texels.len() as u32);
            texels.iter().for_each(|v| c.u16(*v));
            o.write(&pad_topic(m), "std_msgs/msg/UInt16MultiArray", t_ns, c)?;
        }
        if let Some(f) = t.forces {
            o.write("/grasp/desired_force", "std_msgs/msg/Float64", t_ns, float(f.desired_n))?;
            o.write("/grasp/grasp_force", "std_msgs/msg/Float64", t_ns, float(f.grasp_n))?;
            o.write("/grasp/disturbance", "std_msgs/msg/Float64", t_ns, float(f.disturbance_n))?;
        }
        if let Some(phase) = &t.phase {
            let mut c = Cdr::new();
            c.string(phase);
            o.write("/grasp/phase", "std_msgs/msg/String", t_ns, c)?;
        }
    }
    o.w.finish().map_err(|e| e.to_string())?;
    Ok(o.sequence)
}
