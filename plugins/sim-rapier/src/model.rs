//! The hand model read from a URDF: links with their collision boxes and mass, revolute joints
//! with their firmware axis, and the pads. Fixed joints (the pad mounts) are merged into
//! their parent link, the way a rigid-body simulation wants them.

use liftcell_core::kinematics::{self, HandKinematics, KinematicsError};
use rapier3d::math::{Pose, Rotation, Vector};
use std::path::Path;

/// Errors reading the hand model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF could not be read, or breaks the conventions liftcell relies on.
    #[error(transparent)]
    Hand(#[from] KinematicsError),
    /// The arm's URDF (a scene with `arm:`) could not be read.
    #[error("{0}")]
    Arm(String),
}

/// A box collider on a link; `pad` is the DSA matrix index when it is a tactile pad.
#[derive(Debug, Clone)]
pub struct BoxCollider {
    /// Pose relative to the link frame.
    pub pose: Pose,
    /// Half extents, m.
    pub half_extents: Vector,
    /// DSA matrix index of a pad.
    pub pad: Option<usize>,
}

/// A revolute joint connecting a link to its parent.
#[derive(Debug, Clone)]
pub struct JointModel {
    /// Joint name.
    pub name: String,
    /// Joint frame in the parent link frame.
    pub origin: Pose,
    /// Rotation axis in the joint frame (unit).
    pub axis: Vector,
    /// Lower limit, rad.
    pub lower: f32,
    /// Upper limit, rad.
    pub upper: f32,
    /// Motor torque limit, N·m.
    pub effort: f32,
    /// Velocity limit, rad/s.
    pub velocity: f32,
    /// SDH firmware axis this joint is driven by.
    pub firmware_axis: usize,
}

/// One moving or fixed link.
#[derive(Debug, Clone)]
pub struct LinkModel {
    /// Link name.
    pub name: String,
    /// Parent link index (`None` for the palm).
    pub parent: Option<usize>,
    /// The joint to the parent.
    pub joint: Option<JointModel>,
    /// Mass, kg.
    pub mass: f32,
    /// Centre of mass in the link frame.
    pub com: Vector,
    /// Principal inertia (diagonal), kg·m².
    pub inertia: Vector,
    /// Collision boxes (the link's own and those of merged fixed children).
    pub colliders: Vec<BoxCollider>,
}

/// The whole hand, links in parent-before-child order.
#[derive(Debug, Clone)]
pub struct HandModel {
    /// Links; index 0 is the root (palm).
    pub links: Vec<LinkModel>,
    /// The same URDF's kinematics as the cell sees them (the parallel pinch the placement
    /// and the controller's preshape share).
    pub kinematics: std::sync::Arc<HandKinematics>,
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy: fixed-axis roll (x), pitch (y), yaw (z) → R = Rz·Ry·Rx.
    let rot = Rotation::from_rotation_z(ya as f32) * Rotation::from_rotation_y(pi as f32) * Rotation::from_rotation_x(r as f32);
    Pose::from_parts(Vector::new(x as f32, y as f32, z as f32), rot)
}

impl HandModel {
    /// Reads a URDF that follows the conventions written at the top of `assets/sdh/sdh.urdf`.
    pub fn from_urdf(path: &Path) -> Result<Self, ModelError> {
        let shown = path.display().to_string();
        let robot = kinematics::read_urdf(path)?;
        let conv = |message: String| KinematicsError::Convention { path: shown.clone(), message };
        let root = kinematics::urdf_root(&robot, conv)?;
        let mut links = vec![Self::link(root, None, None)];
        kinematics::walk_urdf(&robot, root, (0usize, Pose::IDENTITY), conv, |&(index, offset), j, child| {
            let origin = offset * pose_of(&j.origin);
            match j.joint_type {
                urdf_rs::JointType::Fixed => {
                    // Merge into the parent: colliders only (pads carry no mass here).
                    let pad = kinematics::pad_matrix(child);
                    for c in &child.collision {
                        if let urdf_rs::Geometry::Box { size } = &c.geometry {
                            let [x, y, z] = size.0;
                            links[index].colliders.push(BoxCollider {
                                pose: origin * pose_of(&c.origin),
                                half_extents: Vector::new(x as f32, y as f32, z as f32) * 0.5,
                                pad,
                            });
                        }
                    }
                    Ok((index, origin))
                }
                urdf_rs::JointType::Revolute => {
                    let firmware_axis = kinematics::firmware_axis(j).map_err(conv)?;
                    let [ax, ay, az] = j.axis.xyz.0;
                    let joint = JointModel {
                        name: j.name.clone(),
                        origin,
                        axis: Vector::new(ax as f32, ay as f32, az as f32).normalize(),
                        lower: j.limit.lower as f32,
                        upper: j.limit.upper as f32,
                        effort: j.limit.effort as f32,
                        velocity: j.limit.velocity as f32,
                        firmware_axis,
                    };
                    links.push(Self::link(child, Some(index), Some(joint)));
                    Ok((links.len() - 1, Pose::IDENTITY))
                }
                ref other => Err(conv(format!("joint `{}` has unsupported type {other:?}", j.name))),
            }
        })?;
        let kinematics = HandKinematics::cached(path)?;
        let model = Self { links, kinematics };
        for pad in 0..liftcell_core::hand::NUM_PADS {
            if !model.links.iter().any(|l| l.colliders.iter().any(|c| c.pad == Some(pad))) {
                return Err(conv(format!("no pad link `pad_m{pad}`")).into());
            }
        }
        for axis in 0..7 {
            if !model.links.iter().any(|l| l.joint.as_ref().is_some_and(|j| j.firmware_axis == axis)) {
                return Err(conv(format!("no joint for firmware axis {axis}")).into());
            }
        }
        Ok(model)
    }

    fn link(l: &urdf_rs::Link, parent: Option<usize>, joint: Option<JointModel>) -> LinkModel {
        let i = &l.inertial;
        let colliders = l
            .collision
            .iter()
            .filter_map(|c| match &c.geometry {
                urdf_rs::Geometry::Box { size } => {
                    let [x, y, z] = size.0;
                    Some(BoxCollider { pose: pose_of(&c.origin), half_extents: Vector::new(x as f32, y as f32, z as f32) * 0.5, pad: None })
                }
                _ => None,
            })
            .collect();
        let [cx, cy, cz] = i.origin.xyz.0;
        LinkModel {
            name: l.name.clone(),
            parent,
            joint,
            mass: i.mass.value as f32,
            com: Vector::new(cx as f32, cy as f32, cz as f32),
            inertia: Vector::new(i.inertia.ixx as f32, i.inertia.iyy as f32, i.inertia.izz as f32),
            colliders,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_urdf_follows_the_conventions() {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/sdh/sdh.urdf"));
        let m = HandModel::from_urdf(path).unwrap();
        assert_eq!(m.links.len(), 9, "palm + 2 knuckles + 3 proximal + 3 distal");
        let distal = m.links.iter().find(|l| l.name == "f0_distal").unwrap();
        assert_eq!(distal.joint.as_ref().unwrap().firmware_axis, 2);
        assert!((distal.joint.as_ref().unwrap().origin.translation.z - 0.0865).abs() < 1e-6);
        let pad = distal.colliders.iter().find(|c| c.pad == Some(1)).unwrap();
        assert!((pad.half_extents.z * 2.0 - 13.0 * 3.4e-3).abs() < 1e-6, "distal pad holds 13 texel rows");
    }
}
