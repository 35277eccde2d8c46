//! The cell's topics: one recorded (or live) tick as ROS 2 messages. The MCAP export and the
//! live bridge both call [`tick_messages`] and [`frame_messages`], so a recording exported
//! and the same run watched live carry the same messages under the same names
//! (docs/ros2.md lists them with their QoS).

use crate::msgs::{
    CameraInfo, CellMessage, Float64, Header, JointState, MultiArrayDimension, MultiArrayLayout, Quaternion, StringMsg, TfMessage, Time, Transform,
    TransformStamped, UInt16MultiArray, Vector3, depth_image,
};
use liftcell_core::hand::{FIRMWARE_TO_THESIS, NUM_JOINTS, NUM_PADS, pad_cells};
use liftcell_core::record::TickRecord;
use liftcell_core::vision::{DepthImage, Intrinsics};
use std::path::Path;

/// `/joint_states`.
pub const JOINT_STATES: &str = "/joint_states";
/// `/tf`.
pub const TF: &str = "/tf";
/// The arm's joints (a scene with `arm:`), under the arm's URDF joint names.
pub const ARM_JOINT_STATES: &str = "/arm/joint_states";
/// The object frame of each episode.
pub const DEPTH_IMAGE: &str = "/camera/depth/image_raw";
/// The reference frame (the support without the object).
pub const DEPTH_REFERENCE: &str = "/camera/depth/reference/image_raw";
/// The intrinsics of both.
pub const CAMERA_INFO: &str = "/camera/depth/camera_info";
/// Desired grasp force, N.
pub const DESIRED_FORCE: &str = "/grasp/desired_force";
/// Measured grasp force `F_g` (SA-I), N.
pub const GRASP_FORCE: &str = "/grasp/grasp_force";
/// Force disturbance `F̃_g` (FA-I), N.
pub const DISTURBANCE: &str = "/grasp/disturbance";
/// The controller's phase.
pub const PHASE: &str = "/grasp/phase";
/// One message per finished episode: its `episodes.csv` header line and row.
pub const EPISODE: &str = "/liftcell/episode";
/// What the cell's camera source waits for (`reference <generation>`, `object <generation>`).
pub const CAMERA_REQUEST: &str = "/liftcell/camera_request";
/// The optical frame the depth images are in.
pub const OPTICAL_FRAME: &str = "camera_depth_optical_frame";

/// The name of pad `m`'s topic: `/tactile/m<M>_<proximal|distal>` (DSA matrix order).
pub fn pad_topic(m: usize) -> String {
    format!("/tactile/m{m}_{}", if m.is_multiple_of(2) { "proximal" } else { "distal" })
}

/// What naming a tick's messages needs from the hand's URDF: the joint of each thesis axis
/// and the links in the kinematics' walk order.
#[derive(Debug, Clone)]
pub struct CellNames {
    /// The URDF joint name of each thesis joint θ0…θ6.
    pub joints: [String; NUM_JOINTS],
    /// The links of the recorded poses, in order.
    pub links: Vec<String>,
    /// The arm's names, in a scene with `arm:`.
    pub arm: Option<ArmNames>,
}

/// The arm's joint names and the names of its recorded frames
/// ([`liftcell_core::arm::ArmModel::frame_names`]), from its URDF.
#[derive(Debug, Clone)]
pub struct ArmNames {
    /// Joint names, base outward.
    pub joints: Vec<String>,
    /// The frames of [`liftcell_core::record::ArmTick::links`], in order.
    pub frames: Vec<String>,
}

impl CellNames {
    /// From the hand's URDF.
    pub fn of_urdf(urdf: &Path) -> Result<Self, crate::Ros2Error> {
        let robot = liftcell_core::kinematics::read_urdf(urdf).map_err(|e| crate::Ros2Error::Urdf(e.to_string()))?;
        let mut joints: [String; NUM_JOINTS] = std::array::from_fn(|j| format!("theta_{j}"));
        for j in robot.joints.iter().filter(|j| matches!(j.joint_type, urdf_rs::JointType::Revolute)) {
            if let Ok(axis) = liftcell_core::kinematics::firmware_axis(j) {
                joints[FIRMWARE_TO_THESIS[axis]] = j.name.clone();
            }
        }
        let links = liftcell_core::kinematics::link_shapes(urdf).map_err(|e| crate::Ros2Error::Urdf(e.to_string()))?.into_iter().map(|s| s.name).collect();
        Ok(Self { joints, links, arm: None })
    }

    /// From the scene's hand and, where it has one, its arm.
    pub fn of_scene(scene: &liftcell_core::scene::Scene) -> Result<Self, crate::Ros2Error> {
        let mut names = Self::of_urdf(&scene.urdf_path())?;
        if let Some(a) = &scene.arm {
            let model = liftcell_core::arm::ArmModel::from_urdf(&a.urdf, &a.tool_link).map_err(|e| crate::Ros2Error::Urdf(e.to_string()))?;
            names.arm = Some(ArmNames { joints: model.joints.iter().map(|j| j.name.clone()).collect(), frames: model.frame_names() });
        }
        Ok(names)
    }
}

/// One tick's messages, stamped `stamp`: the joint states, the transforms of the links and
/// the object in `world`, the six pads' texels, the forces and the phase; with an arm, its
/// joint states and its frames in `/tf` too.
pub fn tick_messages(t: &TickRecord, names: &CellNames, stamp: Time) -> Vec<(String, CellMessage)> {
    let header = |frame: &str| Header { stamp, frame_id: frame.to_owned() };
    let mut out = Vec::with_capacity(12);
    out.push((
        JOINT_STATES.to_owned(),
        CellMessage::Joints(JointState {
            header: header(""),
            name: names.joints.to_vec(),
            position: t.position_rad.to_vec(),
            velocity: t.velocity_rad_s.to_vec(),
            effort: Vec::new(),
        }),
    ));
    let mut frames: Vec<(&str, [f32; 7])> = names.links.iter().zip(&t.links).map(|(n, p)| (n.as_str(), *p)).collect();
    if let Some(p) = t.object_pose {
        frames.push(("object", p));
    }
    if let (Some(a), Some(n)) = (&t.arm, &names.arm) {
        out.push((
            ARM_JOINT_STATES.to_owned(),
            CellMessage::Joints(JointState {
                header: header(""),
                name: n.joints.clone(),
                position: a.position_rad.clone(),
                velocity: a.velocity_rad_s.clone(),
                effort: Vec::new(),
            }),
        ));
        frames.extend(n.frames.iter().zip(&a.links).map(|(n, p)| (n.as_str(), *p)));
    }
    let transforms = frames
        .into_iter()
        .map(|(child, p)| {
            let v = p.map(f64::from);
            TransformStamped {
                header: header("world"),
                child_frame_id: child.to_owned(),
                transform: Transform { translation: Vector3 { x: v[0], y: v[1], z: v[2] }, rotation: Quaternion { x: v[3], y: v[4], z: v[5], w: v[6] } },
            }
        })
        .collect();
    out.push((TF.to_owned(), CellMessage::Tf(TfMessage { transforms })));
    for (m, texels) in t.pads.iter().enumerate().take(NUM_PADS) {
        let (cols, rows) = pad_cells(m);
        let layout = MultiArrayLayout {
            dim: vec![
                MultiArrayDimension { label: "rows".into(), size: rows as u32, stride: (rows * cols) as u32 },
                MultiArrayDimension { label: "cols".into(), size: cols as u32, stride: cols as u32 },
            ],
            data_offset: 0,
        };
        out.push((pad_topic(m), CellMessage::Pad(UInt16MultiArray { layout, data: texels.clone() })));
    }
    if let Some(f) = t.forces {
        for (topic, v) in [(DESIRED_FORCE, f.desired_n), (GRASP_FORCE, f.grasp_n), (DISTURBANCE, f.disturbance_n)] {
            out.push((topic.to_owned(), CellMessage::Force(Float64 { data: v })));
        }
    }
    if let Some(phase) = &t.phase {
        out.push((PHASE.to_owned(), CellMessage::Text(StringMsg { data: phase.clone() })));
    }
    out
}

/// An episode's depth frames as the camera topics: the intrinsics, the object frame and the
/// reference frame (16UC1, mm), each stamped with its own time.
pub fn frame_messages(stamps: [Time; 2], reference: &DepthImage, object: &DepthImage, k: &Intrinsics) -> Vec<(String, CellMessage)> {
    let header = |stamp| Header { stamp, frame_id: OPTICAL_FRAME.to_owned() };
    vec![
        (CAMERA_INFO.to_owned(), CellMessage::Info(Box::new(CameraInfo::pinhole(header(stamps[1]), object.width as u32, object.height as u32, k)))),
        (DEPTH_IMAGE.to_owned(), CellMessage::Image(depth_image(header(stamps[1]), object))),
        (DEPTH_REFERENCE.to_owned(), CellMessage::Image(depth_image(header(stamps[0]), reference))),
    ]
}

/// A finished episode as `/liftcell/episode`: `episodes.csv`'s header line and the row.
pub fn episode_message(header_line: &str, row: &str) -> CellMessage {
    CellMessage::Text(StringMsg { data: format!("{header_line}\n{row}") })
}
