//! The ROS 2 messages liftcell writes and reads, defined once: serde structs whose fields are
//! the `.msg` fields in order (what the CDR mapping of ROS 2 needs), with their `ros2msg`
//! schema text. `liftcell export --mcap` encodes them with [`encode`]; the live bridge and the
//! camera node publish the same structs through the DDS stack; the camera source reads
//! [`Image`] and [`CameraInfo`].

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch.
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }

    /// Nanoseconds since the epoch (a negative time is 0).
    pub fn ns(self) -> u64 {
        if self.sec < 0 { 0 } else { self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec.min(999_999_999)) }
    }

    /// Now, by the wall clock (what ROS 2 stamps with outside simulated time).
    pub fn now() -> Self {
        Self::from_ns(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64))
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Frame.
    pub frame_id: String,
}

/// The pixel bytes of an [`Image`] (`uint8[]`), written and read as one block (the CDR
/// serializer and deserializer of the DDS stack take a byte sequence whole, so a 640 × 480
/// frame is one copy, not 614,400 element calls), with a bound: a sample that declares more
/// than [`liftcell_core::limits::MAX_DEPTH_IMAGE_BYTES`] is refused before it is copied.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ImageData(pub Vec<u8>);

impl Serialize for ImageData {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(&self.0)
    }
}

impl<'de> Deserialize<'de> for ImageData {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Bounded;
        impl<'de> serde::de::Visitor<'de> for Bounded {
            type Value = ImageData;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "at most {} image bytes", liftcell_core::limits::MAX_DEPTH_IMAGE_BYTES)
            }
            fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<ImageData, E> {
                let cap = liftcell_core::limits::MAX_DEPTH_IMAGE_BYTES as usize;
                if v.len() > cap {
                    return Err(E::custom(format!("image of {} bytes: more than the {cap}-byte bound", v.len())));
                }
                Ok(ImageData(v.to_vec()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<ImageData, A::Error> {
                let cap = liftcell_core::limits::MAX_DEPTH_IMAGE_BYTES as usize;
                let n = seq.size_hint().unwrap_or(0);
                if n > cap {
                    return Err(serde::de::Error::custom(format!("image of {n} bytes: more than the {cap}-byte bound")));
                }
                let mut v = Vec::with_capacity(n);
                while let Some(b) = seq.next_element::<u8>()? {
                    if v.len() == cap {
                        return Err(serde::de::Error::custom(format!("image of more than the {cap}-byte bound")));
                    }
                    v.push(b);
                }
                Ok(ImageData(v))
            }
        }
        d.deserialize_bytes(Bounded)
    }
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Image {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (REP 118 for depth: `16UC1` mm, `32FC1` m).
    pub encoding: String,
    /// 1 when the data is big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels.
    pub data: ImageData,
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct RegionOfInterest {
    /// Left edge.
    pub x_offset: u32,
    /// Top edge.
    pub y_offset: u32,
    /// Height (0: the whole image).
    pub height: u32,
    /// Width (0: the whole image).
    pub width: u32,
    /// Whether to rectify.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CameraInfo {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, …
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major: `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub k: [f64; 9],
    /// Rectification.
    pub r: [f64; 9],
    /// Projection, row-major 3 × 4.
    pub p: [f64; 12],
    /// Binning.
    pub binning_x: u32,
    /// Binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

impl CameraInfo {
    /// A pinhole camera without distortion.
    pub fn pinhole(header: Header, width: u32, height: u32, k: &liftcell_core::vision::Intrinsics) -> Self {
        Self {
            header,
            height,
            width,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }
}

/// `sensor_msgs/JointState`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct JointState {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Efforts (none reported).
    pub effort: Vec<f64>,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Transform {
    /// Translation, m.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/MultiArrayDimension`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct MultiArrayDimension {
    /// Label.
    pub label: String,
    /// Size.
    pub size: u32,
    /// Stride.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct MultiArrayLayout {
    /// Dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Offset of the first element.
    pub data_offset: u32,
}

/// `std_msgs/UInt16MultiArray`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct UInt16MultiArray {
    /// Layout.
    pub layout: MultiArrayLayout,
    /// Values.
    pub data: Vec<u16>,
}

/// `std_msgs/Float64`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Float64 {
    /// Value.
    pub data: f64,
}

/// `std_msgs/String`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct StringMsg {
    /// Text.
    pub data: String,
}

/// The ROS 2 type name of each message (`pkg/msg/Name`).
pub mod types {
    /// `sensor_msgs/msg/JointState`.
    pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
    /// `sensor_msgs/msg/Image`.
    pub const IMAGE: &str = "sensor_msgs/msg/Image";
    /// `sensor_msgs/msg/CameraInfo`.
    pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
    /// `tf2_msgs/msg/TFMessage`.
    pub const TF: &str = "tf2_msgs/msg/TFMessage";
    /// `std_msgs/msg/UInt16MultiArray`.
    pub const U16_ARRAY: &str = "std_msgs/msg/UInt16MultiArray";
    /// `std_msgs/msg/Float64`.
    pub const FLOAT64: &str = "std_msgs/msg/Float64";
    /// `std_msgs/msg/String`.
    pub const STRING: &str = "std_msgs/msg/String";
    /// Every type, in the order the MCAP export registers their schemas.
    pub const ALL: [&str; 7] = [JOINT_STATE, IMAGE, CAMERA_INFO, TF, U16_ARRAY, FLOAT64, STRING];
}

const SEP: &str = "================================================================================";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id";

fn schema_with(main: &str, deps: &[&str]) -> String {
    let mut s = main.to_owned();
    for d in deps {
        s.push('\n');
        s.push_str(SEP);
        s.push('\n');
        s.push_str(d);
    }
    s
}

/// The `ros2msg` schema text of a type of [`types::ALL`] (`None` for another).
pub fn schema(ty: &str) -> Option<String> {
    Some(match ty {
        types::JOINT_STATE => schema_with("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort", &[HEADER, TIME]),
        types::IMAGE => {
            schema_with("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data", &[HEADER, TIME])
        }
        types::CAMERA_INFO => schema_with(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi",
            &[HEADER, TIME, "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"],
        ),
        types::TF => schema_with(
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
        types::U16_ARRAY => schema_with(
            "std_msgs/MultiArrayLayout layout\nuint16[] data",
            &[
                "MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset",
                "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride",
            ],
        ),
        types::FLOAT64 => "float64 data".to_owned(),
        types::STRING => "string data".to_owned(),
        _ => return None,
    })
}

/// One message of the cell, with its topic: what the MCAP export writes and the live bridge
/// publishes.
#[derive(Debug, Clone, PartialEq)]
pub enum CellMessage {
    /// `/joint_states`.
    Joints(JointState),
    /// `/tf`.
    Tf(TfMessage),
    /// `/tactile/m<M>_<proximal|distal>`.
    Pad(UInt16MultiArray),
    /// `/grasp/desired_force`, `/grasp/grasp_force`, `/grasp/disturbance`.
    Force(Float64),
    /// `/grasp/phase`; `/liftcell/episode` (the episode's `episodes.csv` header and row).
    Text(StringMsg),
    /// `/camera/depth/image_raw`, `/camera/depth/reference/image_raw`.
    Image(Image),
    /// `/camera/depth/camera_info`.
    Info(Box<CameraInfo>),
}

impl CellMessage {
    /// Its ROS 2 type name.
    pub fn type_name(&self) -> &'static str {
        match self {
            CellMessage::Joints(_) => types::JOINT_STATE,
            CellMessage::Tf(_) => types::TF,
            CellMessage::Pad(_) => types::U16_ARRAY,
            CellMessage::Force(_) => types::FLOAT64,
            CellMessage::Text(_) => types::STRING,
            CellMessage::Image(_) => types::IMAGE,
            CellMessage::Info(_) => types::CAMERA_INFO,
        }
    }

    /// Its CDR bytes with the encapsulation header (what an MCAP `cdr` channel holds).
    pub fn encode(&self) -> Result<Vec<u8>, String> {
        match self {
            CellMessage::Joints(m) => encode(m),
            CellMessage::Tf(m) => encode(m),
            CellMessage::Pad(m) => encode(m),
            CellMessage::Force(m) => encode(m),
            CellMessage::Text(m) => encode(m),
            CellMessage::Image(m) => encode(m),
            CellMessage::Info(m) => encode(m.as_ref()),
        }
    }
}

/// A message as little-endian CDR (XCDR1, the ROS 2 default) behind its 4-byte
/// encapsulation header.
pub fn encode<T: Serialize>(m: &T) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Reads what [`encode`] wrote (either byte order, as the header says).
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    if bytes.len() < 4 {
        return Err("shorter than the CDR encapsulation header".into());
    }
    let body = &bytes[4..];
    let r = match bytes[1] {
        0x01 => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        0x00 => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        k => return Err(format!("unknown CDR encapsulation {k:#04x}")),
    };
    r.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// A 16-bit depth image in mm (`16UC1`, REP 118) with its header.
pub fn depth_image(header: Header, d: &liftcell_core::vision::DepthImage) -> Image {
    let mut data = Vec::with_capacity(2 * d.data.len());
    for v in &d.data {
        data.extend_from_slice(&v.to_le_bytes());
    }
    Image { header, height: d.height as u32, width: d.width as u32, encoding: "16UC1".into(), is_bigendian: 0, step: 2 * d.width as u32, data: ImageData(data) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_round_trips_through_cdr() {
        let js = JointState {
            header: Header { stamp: Time { sec: 3, nanosec: 7 }, frame_id: String::new() },
            name: vec!["a".into(), "bc".into()],
            position: vec![0.5, -1.0],
            velocity: vec![0.0, 2.0],
            effort: vec![],
        };
        let b = encode(&js).unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(decode::<JointState>(&b).unwrap(), js);
        let info = CameraInfo::pinhole(Header::default(), 640, 480, &liftcell_core::vision::Intrinsics { fx: 385.0, fy: 386.0, cx: 320.0, cy: 240.0 });
        assert_eq!(decode::<CameraInfo>(&encode(&info).unwrap()).unwrap(), info);
    }

    #[test]
    fn the_cdr_layout_is_the_ros_2_one() {
        // std_msgs/String "hi": length 3 (with the NUL), then the bytes.
        assert_eq!(encode(&StringMsg { data: "hi".into() }).unwrap(), vec![0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        // Float64 aligns to 8 counted after the header: no padding at offset 0.
        assert_eq!(encode(&Float64 { data: 1.0 }).unwrap()[4..], 1.0f64.to_le_bytes());
        // A u32 after a 1-byte string pads to 4.
        let img = Image {
            header: Header { stamp: Time::default(), frame_id: String::new() },
            height: 1,
            width: 1,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 2,
            data: ImageData(vec![1, 2]),
        };
        let b = encode(&img).unwrap();
        assert_eq!(decode::<Image>(&b).unwrap(), img);
    }

    #[test]
    fn an_image_that_declares_more_than_the_bound_is_refused_before_it_is_read() {
        // A header, sizes and encoding, then a byte count of 100 MB with no bytes behind it.
        let mut b = encode(&Image { encoding: "16UC1".into(), ..Default::default() }).unwrap();
        b.truncate(b.len() - 4);
        b.extend_from_slice(&100_000_000u32.to_le_bytes());
        assert!(decode::<Image>(&b).is_err());
        // And one that holds more than the bound is refused before its pixels are copied.
        let big =
            Image { encoding: "16UC1".into(), data: ImageData(vec![0; (liftcell_core::limits::MAX_DEPTH_IMAGE_BYTES + 1) as usize]), ..Default::default() };
        let e = decode::<Image>(&encode(&big).unwrap()).unwrap_err();
        assert!(e.contains("byte bound"), "{e}");
    }

    #[test]
    fn every_type_has_a_schema() {
        for t in types::ALL {
            assert!(schema(t).is_some(), "{t}");
        }
        assert!(schema("x/msg/Y").is_none());
    }
}
