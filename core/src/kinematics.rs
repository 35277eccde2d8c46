//! The hand's forward kinematics from its URDF, backend-independent: link poses for joint
//! angles, the distal pad faces, and the *parallel pinch* — the posture in which the two
//! fingertip pads of the pinch (F1 and F3) are parallel and a given width apart.
//!
//! The parallel pinch is what the controller's [`Preshape::ParallelPads`] closes into
//! (docs/design.md §"The pinch"): with the thesis's fixed pre-grasp distal angle (π/6) the
//! proximal joints of this hand reach a 50–90 mm head with the fingertips converging by
//! 10–20°, and a head pushed by gravity into that V holds itself whatever force is asked.
//! Setting the distal joints, before contact, to the angle that makes the pads parallel at
//! the measured width removes the V: the object is then held by friction alone, the force
//! closure the thesis studies.
//!
//! Conventions (those of `assets/sdh/sdh.urdf`, written at its top): revolute joints are
//! named `axis_<firmware axis>_…`; pads are links `pad_m<K>` fixed to a finger link, whose
//! box's face toward the palm centre (−x on fingers, +x on the thumb) is the sensing
//! surface; the proximal and distal axes of a finger are parallel, so the distal pad's tilt
//! from the finger's straight line is `θ_proximal + θ_distal` (0 = pads parallel, the same
//! tilt the cell logs per episode).
//!
//! [`Preshape::ParallelPads`]: crate::control::Preshape::ParallelPads

use crate::hand::{FIRMWARE_TO_THESIS, Finger, NUM_JOINTS, NUM_PADS, PadPart, joint, pad_index};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Errors reading the kinematics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The URDF could not be read or parsed.
    #[error("{path}: {message}")]
    Urdf {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// The URDF lacks something liftcell relies on.
    #[error("{path}: {message}")]
    Convention {
        /// The file.
        path: String,
        /// What is missing.
        message: String,
    },
}

/// One link of the kinematic tree.
#[derive(Debug, Clone)]
struct Link {
    parent: Option<usize>,
    /// Joint frame in the parent link's frame.
    origin: Isometry3<f64>,
    /// Revolute axis (joint frame) and the thesis joint that drives it; `None` for a fixed joint.
    revolute: Option<(Unit<Vector3<f64>>, usize, f64, f64)>,
}

/// A pad's sensing face: the link it rides on, the face centre and its inward normal in that
/// link's frame.
#[derive(Debug, Clone, Copy)]
struct PadFace {
    link: usize,
    centre: Point3<f64>,
    normal: Vector3<f64>,
}

/// The pinch posture in which the distal pads are parallel and `width` apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParallelPinch {
    /// Proximal angle of F1 and F3 (θ3 = θ5), rad.
    pub proximal_rad: f64,
    /// Distal angle of F1 and F3 (θ4 = θ6 = −θ3), rad.
    pub distal_rad: f64,
    /// Midpoint of the two distal pad face centres in the palm frame, m: where the object's
    /// centre sits when the pads meet it there.
    pub centre_palm_m: [f64; 3],
}

/// The hand's kinematic tree (palm frame at the root).
#[derive(Debug, Clone)]
pub struct HandKinematics {
    links: Vec<Link>,
    pads: Vec<PadFace>,
}

/// Height of the palm above the cell's floor (the object's support), m.
pub const PALM_HEIGHT_M: f64 = 0.5;

/// Where the hand is mounted in the cell: the palm upside down [`PALM_HEIGHT_M`] above the
/// support, fingers pointing down, so gravity pulls a held object out along the fingers. The
/// world frame of the cell (support plane `z = 0`, the camera's position) is this pose times
/// the URDF's palm frame.
pub fn palm_mount() -> Isometry3<f64> {
    Isometry3::from_parts(nalgebra::Translation3::new(0.0, 0.0, PALM_HEIGHT_M), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

/// Reads a URDF file; an error names the file.
pub fn read_urdf(path: &Path) -> Result<urdf_rs::Robot, KinematicsError> {
    urdf_rs::read_file(path).map_err(|e| KinematicsError::Urdf { path: path.display().to_string(), message: e.to_string() })
}

/// The firmware axis a revolute joint drives, from its name `axis_<0-6>_…` (the convention
/// above); `Err` is the message saying so.
pub fn firmware_axis(joint: &urdf_rs::Joint) -> Result<usize, String> {
    joint
        .name
        .strip_prefix("axis_")
        .and_then(|r| r.split('_').next())
        .and_then(|n| n.parse::<usize>().ok())
        .filter(|&n| n < NUM_JOINTS)
        .ok_or_else(|| format!("revolute joint `{}` must be named axis_<0-6>_…", joint.name))
}

/// The DSA matrix index a pad link `pad_m<K>` names (`None` for any other link).
pub fn pad_matrix(link: &urdf_rs::Link) -> Option<usize> {
    link.name.strip_prefix("pad_m").and_then(|k| k.parse::<usize>().ok())
}

/// The one root link of a URDF's tree; `conv` turns "not exactly one" into the caller's error.
pub fn urdf_root<E>(robot: &urdf_rs::Robot, conv: impl Fn(String) -> E) -> Result<&urdf_rs::Link, E> {
    let children: std::collections::HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let roots: Vec<&urdf_rs::Link> = robot.links.iter().filter(|l| !children.contains(l.name.as_str())).collect();
    match roots.as_slice() {
        [root] => Ok(root),
        _ => Err(conv(format!("expected exactly one root link, found {}", roots.len()))),
    }
}

/// Walks a URDF's tree from `root` (in state `state`), depth first, each link's joints in the
/// order the file lists them: `visit(parent's state, joint, child)` gives the child's state.
/// `conv` turns a joint naming a missing link into the caller's error.
pub fn walk_urdf<'r, S, E>(
    robot: &'r urdf_rs::Robot,
    root: &'r urdf_rs::Link,
    state: S,
    conv: impl Fn(String) -> E,
    mut visit: impl FnMut(&S, &'r urdf_rs::Joint, &'r urdf_rs::Link) -> Result<S, E>,
) -> Result<(), E> {
    let mut frontier = vec![(root.name.as_str(), state)];
    while let Some((name, state)) = frontier.pop() {
        for j in robot.joints.iter().filter(|j| j.parent.link == name) {
            let child = robot
                .links
                .iter()
                .find(|l| l.name == j.child.link)
                .ok_or_else(|| conv(format!("joint `{}` names a missing child link `{}`", j.name, j.child.link)))?;
            let next = visit(&state, j, child)?;
            frontier.push((child.name.as_str(), next));
        }
    }
    Ok(())
}

/// One link's collision boxes, for drawing the hand: its name, the DSA matrix it carries
/// (`pad_m<K>`), and each box's pose in the link frame (`[x, y, z, qx, qy, qz, qw]`) and size
/// (m).
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinkShape {
    /// URDF link name.
    pub name: String,
    /// The tactile matrix on this link, if it is a pad.
    pub pad: Option<usize>,
    /// `(pose in the link frame, size)` of each box.
    pub boxes: Vec<([f64; 7], [f64; 3])>,
}

/// The collision boxes of every link of a URDF, in the order [`HandKinematics::link_poses`]
/// returns the links.
pub fn link_shapes(path: &Path) -> Result<Vec<LinkShape>, KinematicsError> {
    let robot = read_urdf(path)?;
    let shown = path.display().to_string();
    let conv = |message: String| KinematicsError::Convention { path: shown.clone(), message };
    let shape = |l: &urdf_rs::Link| LinkShape {
        name: l.name.clone(),
        pad: pad_matrix(l),
        boxes: l
            .collision
            .iter()
            .filter_map(|c| match &c.geometry {
                urdf_rs::Geometry::Box { size } => {
                    let p = pose_of(&c.origin);
                    let (t, q) = (p.translation.vector, p.rotation.coords);
                    Some(([t.x, t.y, t.z, q.x, q.y, q.z, q.w], size.0))
                }
                _ => None,
            })
            .collect(),
    };
    let root = urdf_root(&robot, conv)?;
    let mut shapes = vec![shape(root)];
    walk_urdf(&robot, root, (), conv, |_, _, child| {
        shapes.push(shape(child));
        Ok(())
    })?;
    Ok(shapes)
}

/// A URDF origin (`xyz`, `rpy`: fixed-axis roll, pitch, yaw) as an isometry.
pub fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, pi, ya))
}

impl HandKinematics {
    /// Reads a URDF that follows the conventions above.
    pub fn from_urdf(path: &Path) -> Result<Self, KinematicsError> {
        Self::from_robot(&read_urdf(path)?, &path.display().to_string())
    }

    /// [`HandKinematics::from_urdf`], read once per process and URDF path: every cell of a
    /// study, a bisection or a force sweep builds with the same hand, and the simulation's
    /// model shares it. A URDF that fails to read is not remembered.
    pub fn cached(path: &Path) -> Result<Arc<Self>, KinematicsError> {
        static CACHE: OnceLock<Mutex<HashMap<PathBuf, Arc<HandKinematics>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(Default::default);
        if let Some(k) = cache.lock().unwrap_or_else(|p| p.into_inner()).get(path) {
            return Ok(k.clone());
        }
        let k = Arc::new(Self::from_urdf(path)?);
        cache.lock().unwrap_or_else(|p| p.into_inner()).insert(path.to_owned(), k.clone());
        Ok(k)
    }

    fn from_robot(robot: &urdf_rs::Robot, shown: &str) -> Result<Self, KinematicsError> {
        let conv = |message: String| KinematicsError::Convention { path: shown.to_owned(), message };
        let mut links = vec![Link { parent: None, origin: Isometry3::identity(), revolute: None }];
        let mut pads: Vec<Option<PadFace>> = vec![None; NUM_PADS];
        let root = urdf_root(robot, conv)?;
        walk_urdf(robot, root, 0usize, conv, |&index, j, child| {
            let revolute = match j.joint_type {
                urdf_rs::JointType::Fixed => None,
                urdf_rs::JointType::Revolute => {
                    let axis = firmware_axis(j).map_err(conv)?;
                    let [ax, ay, az] = j.axis.xyz.0;
                    let dir = Unit::try_new(Vector3::new(ax, ay, az), 1e-12).ok_or_else(|| conv(format!("joint `{}` has a zero axis", j.name)))?;
                    Some((dir, FIRMWARE_TO_THESIS[axis], j.limit.lower, j.limit.upper))
                }
                ref other => return Err(conv(format!("joint `{}` has unsupported type {other:?}", j.name))),
            };
            links.push(Link { parent: Some(index), origin: pose_of(&j.origin), revolute });
            let child_index = links.len() - 1;
            if let Some(k) = pad_matrix(child).filter(|&k| k < NUM_PADS)
                && let Some(c) = child.collision.iter().find_map(|c| match &c.geometry {
                    urdf_rs::Geometry::Box { size } => Some((pose_of(&c.origin), size.0)),
                    _ => None,
                })
            {
                // The sensing face: the box side toward the palm centre, as seen from the
                // finger link the pad is mounted on (the mount's x offset tells the side).
                let (box_pose, [sx, _, _]) = c;
                let mount_x = pose_of(&j.origin).translation.x + box_pose.translation.x;
                let sign = if mount_x < 0.0 { -1.0 } else { 1.0 };
                let centre = box_pose * Point3::new(sign * 0.5 * sx, 0.0, 0.0);
                let normal = box_pose.rotation * Vector3::new(sign, 0.0, 0.0);
                pads[k] = Some(PadFace { link: child_index, centre, normal });
            }
            Ok(child_index)
        })?;
        let pads = pads
            .into_iter()
            .enumerate()
            .map(|(k, p)| p.ok_or_else(|| conv(format!("no pad link `pad_m{k}` with a box collision"))))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { links, pads })
    }

    /// Pose of every link in the palm frame for joint angles `q` (thesis order, rad), angles
    /// clamped to the joint limits. Links are in the order the URDF tree is walked.
    pub fn link_poses(&self, q: &[f64; NUM_JOINTS]) -> Vec<Isometry3<f64>> {
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let pose = match l.parent {
                None => Isometry3::identity(),
                Some(p) => {
                    let rot = l.revolute.map_or_else(UnitQuaternion::identity, |(axis, j, lo, hi)| UnitQuaternion::from_axis_angle(&axis, q[j].clamp(lo, hi)));
                    poses[p] * l.origin * rot
                }
            };
            poses.push(pose);
        }
        poses
    }

    /// The parent of link `index` in [`HandKinematics::link_poses`]' order (`None`: the palm).
    pub fn parent(&self, index: usize) -> Option<usize> {
        self.links.get(index).and_then(|l| l.parent)
    }

    /// Centre and inward unit normal of pad `index`'s sensing face in the palm frame.
    pub fn pad_face(&self, q: &[f64; NUM_JOINTS], index: usize) -> Option<(Point3<f64>, Vector3<f64>)> {
        let pad = self.pads.get(index)?;
        let pose = *self.link_poses(q).get(pad.link)?;
        Some((pose * pad.centre, pose.rotation * pad.normal))
    }

    /// Distance between the two distal pad faces of the pinch (F1 and F3), m.
    pub fn pinch_gap_m(&self, q: &[f64; NUM_JOINTS]) -> Option<f64> {
        let (a, _) = self.pad_face(q, pad_index(Finger::F1, PadPart::Distal))?;
        let (b, _) = self.pad_face(q, pad_index(Finger::F3, PadPart::Distal))?;
        Some((a - b).norm())
    }

    /// The posture, from `pregrasp` (thesis order), in which the pinch's distal pads are
    /// parallel (`θ4 = −θ3`, `θ6 = −θ5`) and `width_m` apart; `None` when no proximal angle
    /// within the joint limits gets them that close or that far apart.
    pub fn parallel_pinch(&self, pregrasp: &[f64; NUM_JOINTS], width_m: f64) -> Option<ParallelPinch> {
        if !(width_m.is_finite() && width_m > 0.0) {
            return None;
        }
        let (lo, hi) = self.limits(joint::F1_PROXIMAL)?;
        let (dlo, dhi) = self.limits(joint::F1_DISTAL)?;
        let at = |theta: f64| {
            let mut q = *pregrasp;
            q[joint::F1_PROXIMAL] = theta;
            q[joint::F3_PROXIMAL] = theta;
            q[joint::F1_DISTAL] = -theta;
            q[joint::F3_DISTAL] = -theta;
            q
        };
        // Keep the distal angle −θ inside its limits too.
        let (mut a, mut b) = (lo.max(-dhi), hi.min(-dlo));
        // The signed gap along F1's inward normal: it goes negative once the fingertips pass
        // each other, so it falls monotonically as the parallel pads close.
        let gap = |t: f64| {
            let q = at(t);
            let (a, n) = self.pad_face(&q, pad_index(Finger::F1, PadPart::Distal))?;
            let (b, _) = self.pad_face(&q, pad_index(Finger::F3, PadPart::Distal))?;
            Some((b - a).dot(&n))
        };
        // Closing the proximal joints with the pads kept parallel narrows the gap.
        let (ga, gb) = (gap(a)?, gap(b)?);
        if !(gb <= width_m && width_m <= ga) {
            return None;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if gap(m)? > width_m {
                a = m;
            } else {
                b = m;
            }
        }
        let theta = 0.5 * (a + b);
        let q = at(theta);
        let (l, _) = self.pad_face(&q, pad_index(Finger::F3, PadPart::Distal))?;
        let (r, _) = self.pad_face(&q, pad_index(Finger::F1, PadPart::Distal))?;
        let c = nalgebra::center(&l, &r);
        Some(ParallelPinch { proximal_rad: theta, distal_rad: -theta, centre_palm_m: [c.x, c.y, c.z] })
    }

    /// Limits of thesis joint `j`, rad.
    fn limits(&self, j: usize) -> Option<(f64, f64)> {
        self.links.iter().find_map(|l| l.revolute.filter(|r| r.1 == j).map(|r| (r.2, r.3)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> HandKinematics {
        HandKinematics::from_urdf(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/sdh/sdh.urdf"))).unwrap()
    }

    const PRE: [f64; 7] = [
        std::f64::consts::FRAC_PI_2,
        -std::f64::consts::FRAC_PI_2,
        0.0,
        -std::f64::consts::FRAC_PI_4,
        std::f64::consts::FRAC_PI_6,
        -std::f64::consts::FRAC_PI_4,
        std::f64::consts::FRAC_PI_6,
    ];

    #[test]
    fn the_parallel_pinch_meets_the_width_with_facing_pads() {
        let k = shipped();
        for w in [0.045, 0.063, 0.084] {
            let p = k.parallel_pinch(&PRE, w).unwrap();
            let mut q = PRE;
            q[3] = p.proximal_rad;
            q[5] = p.proximal_rad;
            q[4] = p.distal_rad;
            q[6] = p.distal_rad;
            assert!((k.pinch_gap_m(&q).unwrap() - w).abs() < 1e-9, "gap at width {w}");
            // The faces look at each other across the pinch.
            let (a, na) = k.pad_face(&q, 1).unwrap();
            let (b, nb) = k.pad_face(&q, 5).unwrap();
            assert!(na.dot(&nb) < -0.999_999, "pads parallel and facing");
            assert!(na.dot(&(b - a).normalize()) > 0.999_999, "normal points across the gap");
            // Planar estimate of this hand: pad face 16 mm in from the link axis, fingers
            // 66 mm apart, proximal link 86.5 mm: w/2 = 33 − 16 − 86.5·sin θ.
            let expected = ((0.017 - 0.5 * w) / 0.0865_f64).asin();
            assert!((p.proximal_rad - expected).abs() < 1e-6, "θ3 {} vs {expected}", p.proximal_rad);
        }
        // Wider than the open hand: no such posture.
        assert!(k.parallel_pinch(&PRE, 0.5).is_none());
        assert!(k.parallel_pinch(&PRE, f64::NAN).is_none());
    }

    #[test]
    fn the_thesis_pregrasp_meets_a_lettuce_with_converging_tips() {
        // The cause the preshape removes: sweeping the proximal joints closed from the
        // thesis's pre-grasp until the distal pads are 63 mm apart (s = 0.9) leaves them
        // tilted by θ3 + θ4 > 10° (the fingertips converge).
        let k = shipped();
        let mut q = PRE;
        while k.pinch_gap_m(&q).unwrap() > 0.063 {
            q[3] += 1e-4;
            q[5] += 1e-4;
        }
        let tilt = (q[3] + q[4]).to_degrees();
        assert!(tilt > 10.0 && tilt < 20.0, "tilt {tilt}°");
    }
}
