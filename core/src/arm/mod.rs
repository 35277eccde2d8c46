//! An industrial arm from its URDF, backend-independent: the serial chain of revolute joints
//! from the base link to a tool link, forward kinematics, the geometric Jacobian and inverse
//! kinematics (damped least squares, within the joint limits), and the links' collision
//! shapes. docs/arm.md has the UR5e the cell ships (`assets/ur5e/ur5e.urdf`) and where each
//! of its numbers comes from.
//!
//! Conventions: the chain is the path through the URDF's tree from its root to the tool link;
//! fixed joints on it are folded into the next joint's origin (or into the flange), branches
//! off it are ignored. Link `0` is the base, link `i` the one joint `i` moves (1-based in
//! the text, 0-based in [`ArmModel::joints`]).
//!
//! ```
//! use liftcell_core::arm::ArmModel;
//! let ur5e = ArmModel::from_urdf(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/ur5e/ur5e.urdf")), "tool0").unwrap();
//! // At zero the UR5e lies stretched out: the flange at x = a₂ + a₃, y = −(d₄ + d₆), z = d₁ − d₅.
//! let p = ur5e.tool_pose(&[0.0; 6]).translation.vector;
//! assert!((p.x + 0.8172).abs() < 1e-6 && (p.y + 0.2329).abs() < 1e-6 && (p.z - 0.0628).abs() < 1e-6);
//! ```

pub mod config;
pub mod path;

use crate::kinematics::{KinematicsError, pose_of, read_urdf, urdf_root};
use nalgebra::{DMatrix, DVector, Isometry3, Unit, UnitQuaternion, Vector3, Vector6};
use std::path::Path;

/// One revolute joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmJoint {
    /// URDF joint name (the name its joint states carry).
    pub name: String,
    /// Joint frame in the previous link's frame (fixed joints before it folded in).
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit, rad.
    pub lower: f64,
    /// Upper limit, rad.
    pub upper: f64,
    /// Speed limit, rad/s.
    pub velocity: f64,
    /// Torque limit, N·m.
    pub effort: f64,
}

/// A collision primitive of a link.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum ArmShapeKind {
    /// A cylinder along its frame's z axis.
    Cylinder {
        /// Radius, m.
        radius_m: f64,
        /// Length, m.
        length_m: f64,
    },
    /// A box.
    Box {
        /// Full size, m.
        size_m: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius_m: f64,
    },
}

/// A collision shape on a link of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmShape {
    /// The link it rides on (0 = base, `i` = moved by joint `i`, 1-based).
    pub link: usize,
    /// Its pose in that link's frame.
    pub pose: Isometry3<f64>,
    /// The primitive.
    pub kind: ArmShapeKind,
}

/// The arm's chain, read from a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    /// The revolute joints from the base outward.
    pub joints: Vec<ArmJoint>,
    /// The tool link's frame in the last moving link's frame.
    pub flange: Isometry3<f64>,
    /// Every primitive collision shape of the chain's links (meshes are skipped).
    pub shapes: Vec<ArmShape>,
    /// The tool link's name.
    pub tool_link: String,
    /// The links whose frames [`ArmModel::link_poses`] gives: the root, then the link each
    /// joint moves.
    pub link_names: Vec<String>,
}

/// Why inverse kinematics found no configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The target or the seed holds a NaN or an infinity.
    #[error("the target pose or the seed configuration is not finite")]
    NotFinite,
    /// The seed has the wrong number of joints.
    #[error("the seed has {got} joints, the arm {expected}")]
    WrongLength {
        /// Joints in the seed.
        got: usize,
        /// Joints of the arm.
        expected: usize,
    },
    /// The iteration stopped short of the target (out of reach, or beyond a joint limit).
    #[error(
        "no configuration within the joint limits reaches the target from this seed: {position_m:.4} m and {angle_rad:.4} rad away after {iterations} iterations"
    )]
    Unreached {
        /// Remaining position error, m.
        position_m: f64,
        /// Remaining orientation error, rad.
        angle_rad: f64,
        /// Iterations run.
        iterations: usize,
    },
}

/// Tolerances of [`ArmModel::inverse`].
pub const IK_POSITION_TOLERANCE_M: f64 = 1e-8;
/// Orientation tolerance of [`ArmModel::inverse`], rad.
pub const IK_ANGLE_TOLERANCE_RAD: f64 = 1e-8;
const IK_ITERATIONS: usize = 300;

impl ArmModel {
    /// The chain of `path`'s URDF from its root to `tool_link`.
    pub fn from_urdf(path: &Path, tool_link: &str) -> Result<Self, KinematicsError> {
        Self::from_robot(&read_urdf(path)?, &path.display().to_string(), tool_link)
    }

    /// [`ArmModel::from_urdf`] of a URDF already read (`shown`: its path, for messages).
    pub(crate) fn from_robot(robot: &urdf_rs::Robot, shown: &str, tool_link: &str) -> Result<Self, KinematicsError> {
        let conv = |message: String| KinematicsError::Convention { path: shown.to_owned(), message };
        let root = urdf_root(robot, conv)?;
        if !robot.links.iter().any(|l| l.name == tool_link) {
            return Err(conv(format!("no link `{tool_link}` (the arm's tool link)")));
        }
        // The path from the tool link back to the root.
        let mut path: Vec<&urdf_rs::Joint> = Vec::new();
        let mut at = tool_link;
        while at != root.name {
            let j = robot.joints.iter().find(|j| j.child.link == at).ok_or_else(|| conv(format!("link `{at}` hangs on no joint")))?;
            path.push(j);
            at = &j.parent.link;
            if path.len() > robot.joints.len() {
                return Err(conv("the joints form a cycle".into()));
            }
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut shapes = Vec::new();
        let mut link_names = vec![root.name.clone()];
        // The fixed offset accumulated since the last moving link's frame.
        let mut pending = Isometry3::identity();
        let link_shapes = |link: &urdf_rs::Link, index: usize, offset: Isometry3<f64>, shapes: &mut Vec<ArmShape>| {
            for c in &link.collision {
                let kind = match &c.geometry {
                    urdf_rs::Geometry::Cylinder { radius, length } => ArmShapeKind::Cylinder { radius_m: *radius, length_m: *length },
                    urdf_rs::Geometry::Box { size } => ArmShapeKind::Box { size_m: size.0 },
                    urdf_rs::Geometry::Sphere { radius } => ArmShapeKind::Sphere { radius_m: *radius },
                    _ => continue,
                };
                shapes.push(ArmShape { link: index, pose: offset * pose_of(&c.origin), kind });
            }
        };
        link_shapes(root, 0, Isometry3::identity(), &mut shapes);
        for j in path {
            let origin = pending * pose_of(&j.origin);
            let child = robot.links.iter().find(|l| l.name == j.child.link).ok_or_else(|| conv(format!("joint `{}` names a missing child link", j.name)))?;
            match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    let [x, y, z] = j.axis.xyz.0;
                    let axis = Unit::try_new(Vector3::new(x, y, z), 1e-9).ok_or_else(|| conv(format!("joint `{}` has a zero axis", j.name)))?;
                    let (lower, upper) =
                        if j.joint_type == urdf_rs::JointType::Continuous { (f64::NEG_INFINITY, f64::INFINITY) } else { (j.limit.lower, j.limit.upper) };
                    if !(lower < upper && j.limit.velocity > 0.0) {
                        return Err(conv(format!("joint `{}` needs lower < upper and a positive velocity limit", j.name)));
                    }
                    joints.push(ArmJoint { name: j.name.clone(), origin, axis, lower, upper, velocity: j.limit.velocity, effort: j.limit.effort });
                    pending = Isometry3::identity();
                    link_names.push(child.name.clone());
                    link_shapes(child, joints.len(), Isometry3::identity(), &mut shapes);
                }
                urdf_rs::JointType::Fixed => {
                    pending = origin;
                    link_shapes(child, joints.len(), pending, &mut shapes);
                }
                _ => return Err(conv(format!("joint `{}`: an arm's chain takes revolute and fixed joints only", j.name))),
            }
        }
        if joints.is_empty() {
            return Err(conv(format!("no revolute joint between the root and `{tool_link}`")));
        }
        Ok(Self { joints, flange: pending, shapes, tool_link: tool_link.to_owned(), link_names })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The frame of every link for joint angles `q` (rad), in the arm's base frame: the base
    /// (identity) first, then each moving link.
    pub fn link_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut out = Vec::with_capacity(self.joints.len() + 1);
        let mut t = Isometry3::identity();
        out.push(t);
        for (j, &angle) in self.joints.iter().zip(q) {
            t = t * j.origin * UnitQuaternion::from_axis_angle(&j.axis, angle);
            out.push(t);
        }
        out
    }

    /// The frames a recording, the replay page and the MCAP export show, in the cell: those
    /// of [`ArmModel::link_poses`] and then the tool link's, on an arm whose base stands at
    /// `base`. Named by [`ArmModel::frame_names`].
    pub fn frames_in(&self, base: &Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut frames: Vec<Isometry3<f64>> = self.link_poses(q).into_iter().map(|p| base * p).collect();
        let tool = frames.last().copied().unwrap_or(*base) * self.flange;
        frames.push(tool);
        frames
    }

    /// The names of [`ArmModel::frames_in`]'s frames: the links, then the tool link.
    pub fn frame_names(&self) -> Vec<String> {
        self.link_names.iter().cloned().chain(std::iter::once(self.tool_link.clone())).collect()
    }

    /// The tool link's pose for joint angles `q`, in the arm's base frame.
    pub fn tool_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.link_poses(q).last().copied().unwrap_or_else(Isometry3::identity) * self.flange
    }

    /// The geometric Jacobian at `q` in the base frame: rows are the tool's linear then
    /// angular velocity, columns the joints.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let poses = self.link_poses(q);
        let tool = poses.last().copied().unwrap_or_else(Isometry3::identity) * self.flange;
        let p = tool.translation.vector;
        let mut jac = DMatrix::zeros(6, self.joints.len());
        for (i, j) in self.joints.iter().enumerate() {
            let frame = poses[i + 1];
            let z = frame.rotation * j.axis.into_inner();
            let lin = z.cross(&(p - frame.translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        jac
    }

    /// Whether every angle of `q` is finite and within its joint's limits.
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.len() == self.joints.len() && self.joints.iter().zip(q).all(|(j, &a)| a.is_finite() && a >= j.lower && a <= j.upper)
    }

    /// Joint angles that put the tool at `target` (base frame), found from `seed` by damped
    /// least squares within the joint limits; the solution is the one nearest the seed that
    /// the iteration reaches (an arm has several for most poses).
    pub fn inverse(&self, target: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, IkError> {
        let n = self.joints.len();
        if seed.len() != n {
            return Err(IkError::WrongLength { got: seed.len(), expected: n });
        }
        let finite = target.translation.vector.iter().chain(target.rotation.coords.iter()).all(|v| v.is_finite());
        if !finite || !seed.iter().all(|v| v.is_finite()) {
            return Err(IkError::NotFinite);
        }
        let mut q: Vec<f64> = seed.iter().zip(&self.joints).map(|(&a, j)| a.clamp(j.lower, j.upper)).collect();
        let error = |q: &[f64]| -> Vector6<f64> {
            let now = self.tool_pose(q);
            let dp = target.translation.vector - now.translation.vector;
            let dr = (target.rotation * now.rotation.inverse()).scaled_axis();
            Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
        };
        let mut e = error(&q);
        for iteration in 0..IK_ITERATIONS {
            let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if ep <= IK_POSITION_TOLERANCE_M && er <= IK_ANGLE_TOLERANCE_RAD {
                return Ok(q);
            }
            let jac = self.jacobian(&q);
            // Damping grows near singularities and far from the target, vanishes at it.
            let lambda = (0.05 * (ep + er)).min(0.05);
            let jjt = &jac * jac.transpose() + DMatrix::<f64>::identity(6, 6) * (lambda * lambda);
            let Some(solved) = jjt.lu().solve(&DVector::from_column_slice(e.as_slice())) else {
                return Err(IkError::Unreached { position_m: ep, angle_rad: er, iterations: iteration });
            };
            let mut dq = jac.transpose() * solved;
            let largest = dq.amax();
            if largest > 0.3 {
                dq *= 0.3 / largest;
            }
            let candidate: Vec<f64> = q.iter().zip(dq.iter()).zip(&self.joints).map(|((&a, &d), j)| (a + d).clamp(j.lower, j.upper)).collect();
            let next = error(&candidate);
            if next.norm() >= e.norm() && iteration > 20 && next.norm() > 1e-6 {
                // No progress: a joint limit or the edge of the workspace.
                return Err(IkError::Unreached { position_m: ep, angle_rad: er, iterations: iteration });
            }
            q = candidate;
            e = next;
        }
        let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if ep <= IK_POSITION_TOLERANCE_M && er <= IK_ANGLE_TOLERANCE_RAD {
            Ok(q)
        } else {
            Err(IkError::Unreached { position_m: ep, angle_rad: er, iterations: IK_ITERATIONS })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn ur5e() -> ArmModel {
        ArmModel::from_urdf(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ur5e/ur5e.urdf"), "tool0").expect("ur5e")
    }

    /// The UR5e's published standard DH table, multiplied out directly: an independent path
    /// to the flange pose.
    fn dh_forward(q: &[f64]) -> nalgebra::Matrix4<f64> {
        use std::f64::consts::FRAC_PI_2;
        let table =
            [(0.0, 0.1625, FRAC_PI_2), (-0.425, 0.0, 0.0), (-0.3922, 0.0, 0.0), (0.0, 0.1333, FRAC_PI_2), (0.0, 0.0997, -FRAC_PI_2), (0.0, 0.0996, 0.0)];
        let mut t = nalgebra::Matrix4::identity();
        for (&(a, d, alpha), &theta) in table.iter().zip(q) {
            let (ct, st, ca, sa) = (f64::cos(theta), f64::sin(theta), f64::cos(alpha), f64::sin(alpha));
            #[rustfmt::skip]
            let m = nalgebra::Matrix4::new(
                ct, -st * ca, st * sa, a * ct,
                st, ct * ca, -ct * sa, a * st,
                0.0, sa, ca, d,
                0.0, 0.0, 0.0, 1.0,
            );
            t *= m;
        }
        t
    }

    fn random_q(rng: &mut impl Rng) -> Vec<f64> {
        (0..6).map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)).collect()
    }

    #[test]
    fn the_shown_frames_are_the_links_and_the_tool_on_the_base() {
        let arm = ur5e();
        assert_eq!(
            arm.frame_names(),
            ["base_link", "shoulder_pan_link", "shoulder_lift_link", "elbow_link", "wrist_1_link", "wrist_2_link", "wrist_3_link", "tool0"]
        );
        let base = Isometry3::translation(0.1, -0.6, 0.02) * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5);
        let q = [0.3, -1.2, 1.1, -0.4, 0.9, 2.0];
        let frames = arm.frames_in(&base, &q);
        assert_eq!(frames.len(), arm.frame_names().len());
        assert!((frames[0].to_homogeneous() - base.to_homogeneous()).norm() < 1e-12);
        assert!((frames[7].to_homogeneous() - (base * arm.tool_pose(&q)).to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn the_urdf_chain_is_the_published_dh_table() {
        let arm = ur5e();
        assert_eq!(arm.dof(), 6);
        assert_eq!(arm.joints[0].name, "shoulder_pan_joint");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let q = random_q(&mut rng);
            let ours = arm.tool_pose(&q).to_homogeneous();
            let dh = dh_forward(&q);
            // The URDF writes its angles to nine digits.
            assert!((ours - dh).amax() < 1e-7, "{q:?}: {ours} vs {dh}");
        }
    }

    #[test]
    fn the_jacobian_is_the_derivative_of_the_tool_pose() {
        let arm = ur5e();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..20 {
            let q = random_q(&mut rng);
            let jac = arm.jacobian(&q);
            let h = 1e-6;
            for i in 0..6 {
                let mut plus = q.clone();
                plus[i] += h;
                let (a, b) = (arm.tool_pose(&q), arm.tool_pose(&plus));
                let v = (b.translation.vector - a.translation.vector) / h;
                let w = (b.rotation * a.rotation.inverse()).scaled_axis() / h;
                assert!((v - jac.fixed_view::<3, 1>(0, i)).norm() < 1e-5 && (w - jac.fixed_view::<3, 1>(3, i)).norm() < 1e-5, "joint {i} at {q:?}");
            }
        }
    }

    #[test]
    fn inverse_kinematics_round_trips_from_a_nearby_seed() {
        let arm = ur5e();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut solved = 0;
        for _ in 0..100 {
            let q = random_q(&mut rng);
            let target = arm.tool_pose(&q);
            let seed: Vec<f64> = q.iter().map(|a| a + rng.random_range(-0.3..0.3)).collect();
            let found = arm.inverse(&target, &seed).unwrap_or_else(|e| panic!("{q:?} from {seed:?}: {e}"));
            let back = arm.tool_pose(&found);
            assert!((back.translation.vector - target.translation.vector).norm() < 1e-7);
            assert!((back.rotation * target.rotation.inverse()).angle() < 1e-7);
            assert!(arm.within_limits(&found));
            solved += 1;
        }
        assert_eq!(solved, 100);
    }

    #[test]
    fn out_of_reach_and_bad_input_are_answers() {
        let arm = ur5e();
        let far = Isometry3::translation(2.0, 0.0, 0.5);
        assert!(matches!(arm.inverse(&far, &[0.0, -1.5, 1.5, -1.5, -1.5, 0.0]), Err(IkError::Unreached { .. })));
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
        assert_eq!(arm.inverse(&nan, &[0.0; 6]), Err(IkError::NotFinite));
        assert_eq!(arm.inverse(&far, &[0.0; 5]), Err(IkError::WrongLength { got: 5, expected: 6 }));
        let wrong = ArmModel::from_urdf(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ur5e/ur5e.urdf"), "gripper");
        assert!(wrong.unwrap_err().to_string().contains("no link `gripper`"));
    }

    #[test]
    fn every_link_has_its_collision_cylinder() {
        let arm = ur5e();
        let links: Vec<usize> = arm.shapes.iter().map(|s| s.link).collect();
        assert_eq!(links, vec![0, 1, 2, 3, 4, 5, 6]);
        assert!(arm.shapes.iter().all(|s| matches!(s.kind, ArmShapeKind::Cylinder { .. })));
    }
}
