//! The scene's `arm:` section: the hand on an industrial arm, carrying the food from the
//! support to a crate (docs/arm.md). Without it the cell is the fixed-frame cell.

use crate::error::Issues;
use crate::limits;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `[x, y, z]` in a scene for a fixed-size array (RON writes those as tuples otherwise).
mod seq {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer, const N: usize>(v: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter())
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let n = v.len();
        v.try_into().map_err(|_| D::Error::custom(format!("expected a list of {N} numbers, got {n}")))
    }
}

/// A pose in the cell: position and fixed-axis roll, pitch, yaw (URDF's convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Position, m.
    #[serde(default, with = "seq")]
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw, rad.
    #[serde(default, with = "seq")]
    pub rpy_rad: [f64; 3],
}

impl Placement {
    /// The pose as an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.position_m;
        let [r, p, w] = self.rpy_rad;
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, w))
    }

    fn check(&self, field: &str, bad: &mut Issues) {
        if self.position_m.iter().chain(&self.rpy_rad).any(|v| !v.is_finite()) {
            bad.push(field, "every coordinate and angle must be finite");
        }
    }
}

/// What the arm carries on its flange.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tool {
    /// The scene's hand (the SDH).
    Sdh,
}

/// Where the head is set down: one pose, or a box the cell draws each episode's from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PlaceTarget {
    /// The palm's centre above the crate, m, and the hand turned by `yaw_rad` about the
    /// vertical from its pick posture.
    Pose {
        /// Where the palm's origin ends, m.
        #[serde(with = "seq")]
        position_m: [f64; 3],
        /// Turn about the vertical, rad.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// Uniformly from the box `[min_m, max_m]` and the yaw interval, once per episode from
    /// the roll-out's generator.
    Region {
        /// One corner, m.
        #[serde(with = "seq")]
        min_m: [f64; 3],
        /// The opposite corner, m.
        #[serde(with = "seq")]
        max_m: [f64; 3],
        /// The yaw interval, rad.
        #[serde(default, with = "seq")]
        yaw_rad: [f64; 2],
    },
}

/// The path's limits; each joint's is also capped by its URDF speed limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathLimits {
    /// Largest joint speed, rad/s.
    pub joint_velocity_rad_s: f64,
    /// Largest joint acceleration, rad/s².
    pub joint_acceleration_rad_s2: f64,
    /// Largest joint jerk, rad/s³.
    pub joint_jerk_rad_s3: f64,
    /// Largest speed of the palm's origin, m/s.
    pub tool_speed_m_s: f64,
}

/// An axis-aligned box in the cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre, m.
    #[serde(with = "seq")]
    pub centre_m: [f64; 3],
    /// Full size, m.
    #[serde(with = "seq")]
    pub size_m: [f64; 3],
}

/// The crate the head goes into: an open box standing on the floor of the cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrateSpec {
    /// Centre of its floor's top face, m.
    #[serde(with = "seq")]
    pub floor_centre_m: [f64; 3],
    /// Inner length, width and wall height, m.
    #[serde(with = "seq")]
    pub inner_m: [f64; 3],
    /// Wall and floor thickness, m.
    pub wall_m: f64,
}

impl CrateSpec {
    /// The crate as boxes: floor, then the four walls.
    pub fn boxes(&self) -> [BoxSpec; 5] {
        let [cx, cy, cz] = self.floor_centre_m;
        let [l, w, h] = self.inner_m;
        let t = self.wall_m;
        [
            BoxSpec { centre_m: [cx, cy, cz - 0.5 * t], size_m: [l + 2.0 * t, w + 2.0 * t, t] },
            BoxSpec { centre_m: [cx + 0.5 * (l + t), cy, cz + 0.5 * h], size_m: [t, w + 2.0 * t, h] },
            BoxSpec { centre_m: [cx - 0.5 * (l + t), cy, cz + 0.5 * h], size_m: [t, w + 2.0 * t, h] },
            BoxSpec { centre_m: [cx, cy + 0.5 * (w + t), cz + 0.5 * h], size_m: [l, t, h] },
            BoxSpec { centre_m: [cx, cy - 0.5 * (w + t), cz + 0.5 * h], size_m: [l, t, h] },
        ]
    }

    /// Whether a point lies inside the crate (above its floor, within its walls).
    pub fn holds(&self, p: [f64; 3]) -> bool {
        let [cx, cy, cz] = self.floor_centre_m;
        let [l, w, h] = self.inner_m;
        (p[0] - cx).abs() <= 0.5 * l && (p[1] - cy).abs() <= 0.5 * w && p[2] >= cz && p[2] <= cz + h
    }
}

fn tool0() -> String {
    "tool0".into()
}

fn ur_home() -> Vec<f64> {
    // Elbow up, wrist down: the UR arms' usual home posture.
    let h = std::f64::consts::FRAC_PI_2;
    vec![0.0, -h, h, -h, -h, 0.0]
}

fn default_clearance() -> f64 {
    0.01
}

fn default_envelope() -> BoxSpec {
    // The SDH from its palm to below the fingertips with a head between them, in the palm
    // frame (fingers along +z): the pinched head's centre hangs 0.21 m below the palm, the
    // largest lettuce's radius is 38 mm (docs/arm.md).
    BoxSpec { centre_m: [0.0, 0.0, 0.13], size_m: [0.18, 0.18, 0.26] }
}

/// `arm:` — the hand on an arm, and the trip it makes with each head (docs/arm.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// The arm's URDF, relative to the file that names it.
    pub urdf: PathBuf,
    /// The link the tool is mounted on.
    #[serde(default = "tool0")]
    pub tool_link: String,
    /// The arm's base in the cell.
    pub mount: Placement,
    /// What is on the flange.
    pub tool: Tool,
    /// The hand's palm frame in the tool link's frame.
    #[serde(default)]
    pub tool_offset: Placement,
    /// The posture inverse kinematics starts from, rad (one angle per joint).
    #[serde(default = "ur_home")]
    pub home_rad: Vec<f64>,
    /// How far the palm rises straight up from the pick before it travels, and lowers
    /// straight down into the place, m.
    pub lift_m: f64,
    /// Where the head is set down.
    pub place: PlaceTarget,
    /// The path's limits.
    pub limits: PathLimits,
    /// The support the head is picked from.
    pub support: BoxSpec,
    /// The crate it is placed in.
    #[serde(rename = "crate")]
    pub crate_spec: CrateSpec,
    /// Least distance between the arm (and the hand's envelope) and the boxes, m.
    #[serde(default = "default_clearance")]
    pub clearance_m: f64,
    /// The hand and the head it holds, as a box in the palm frame, for the collision check.
    #[serde(default = "default_envelope")]
    pub hand_envelope: BoxSpec,
}

impl ArmConfig {
    /// Value checks of `arm:` (the URDF's chain is checked where it is read).
    pub fn check(&self, bad: &mut Issues) {
        if !self.urdf.is_file() {
            bad.push("arm.urdf", format!("no URDF file at {} (paths are relative to the file that names them)", self.urdf.display()));
        }
        self.mount.check("arm.mount", bad);
        self.tool_offset.check("arm.tool_offset", bad);
        if self.home_rad.iter().any(|v| !v.is_finite()) {
            bad.push("arm.home_rad", "every angle must be finite");
        }
        bad.bound("arm.lift_m", self.lift_m, limits::ARM_DISTANCE_M);
        bad.bound("arm.clearance_m", self.clearance_m, limits::ARM_DISTANCE_M);
        let l = &self.limits;
        bad.bound("arm.limits.joint_velocity_rad_s", l.joint_velocity_rad_s, limits::ARM_JOINT_VELOCITY_RAD_S);
        bad.bound("arm.limits.joint_acceleration_rad_s2", l.joint_acceleration_rad_s2, limits::ARM_JOINT_ACCELERATION_RAD_S2);
        bad.bound("arm.limits.joint_jerk_rad_s3", l.joint_jerk_rad_s3, limits::ARM_JOINT_JERK_RAD_S3);
        bad.bound("arm.limits.tool_speed_m_s", l.tool_speed_m_s, limits::ARM_TOOL_SPEED_M_S);
        let finite3 = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        let positive3 = |v: &[f64; 3]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        for (field, b) in [("arm.support", &self.support), ("arm.hand_envelope", &self.hand_envelope)] {
            if !finite3(&b.centre_m) || !positive3(&b.size_m) {
                bad.push(field, "centre_m must be finite and every side of size_m positive");
            }
        }
        let c = &self.crate_spec;
        if !(finite3(&c.floor_centre_m) && positive3(&c.inner_m) && c.wall_m.is_finite() && c.wall_m > 0.0) {
            bad.push("arm.crate", "floor_centre_m must be finite, inner_m and wall_m positive");
        }
        match self.place {
            PlaceTarget::Pose { position_m, yaw_rad } => {
                if !finite3(&position_m) || !yaw_rad.is_finite() {
                    bad.push("arm.place", "position_m and yaw_rad must be finite");
                }
            }
            PlaceTarget::Region { min_m, max_m, yaw_rad } => {
                if !finite3(&min_m)
                    || !finite3(&max_m)
                    || min_m.iter().zip(&max_m).any(|(a, b)| a > b)
                    || !yaw_rad.iter().all(|y| y.is_finite())
                    || yaw_rad[0] > yaw_rad[1]
                {
                    bad.push("arm.place", "a region needs finite corners with min_m ≤ max_m and yaw_rad[0] ≤ yaw_rad[1]");
                }
            }
        }
    }
}

/// The palm at `p` (m), turned by `yaw` (rad) about the vertical from its pick posture `pick`.
fn palm_at(p: [f64; 3], yaw: f64, pick: &Isometry3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * pick.rotation)
}

/// The palm's place pose: the scene's pose, or one drawn from its region (from `rng`), the
/// hand turned by the yaw from its pick posture `pick`; with the yaw.
pub fn place_pose(arm: &ArmConfig, pick: &Isometry3<f64>, rng: &mut impl Rng) -> (Isometry3<f64>, f64) {
    let (p, yaw) = match arm.place {
        PlaceTarget::Pose { position_m, yaw_rad } => (position_m, yaw_rad),
        PlaceTarget::Region { min_m, max_m, yaw_rad } => {
            let mut draw = |a: f64, b: f64| if b > a { rng.random_range(a..=b) } else { a };
            ([draw(min_m[0], max_m[0]), draw(min_m[1], max_m[1]), draw(min_m[2], max_m[2])], draw(yaw_rad[0], yaw_rad[1]))
        }
    };
    (palm_at(p, yaw, pick), yaw)
}

/// The place poses `liftcell check` plans a trip to: the pose, or every corner of the region
/// at both ends of its yaw interval.
pub fn checked_places(arm: &ArmConfig, pick: &Isometry3<f64>) -> Vec<Isometry3<f64>> {
    let at = |p: [f64; 3], yaw: f64| palm_at(p, yaw, pick);
    match arm.place {
        PlaceTarget::Pose { position_m, yaw_rad } => vec![at(position_m, yaw_rad)],
        PlaceTarget::Region { min_m, max_m, yaw_rad } => {
            let mut out = Vec::with_capacity(16);
            for corner in 0..8 {
                let pick_axis = |axis: usize| if corner >> axis & 1 == 1 { max_m[axis] } else { min_m[axis] };
                for yaw in yaw_rad {
                    out.push(at([pick_axis(0), pick_axis(1), pick_axis(2)], yaw));
                }
            }
            out
        }
    }
}
