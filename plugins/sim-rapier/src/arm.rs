//! The arm in the simulation (a scene with `arm:`): a position-controlled industrial arm
//! follows its trajectory points exactly, so it is simulated as where it puts the palm. The
//! palm becomes a kinematic body moved along the trip every physics sub-step; the fingers'
//! joints and the food feel its accelerations. The arm's own links are not rapier bodies:
//! the trip planner has kept them clear of everything (docs/arm.md), and nothing else in the
//! cell moves them, so stepping them would cost time and change nothing.

use liftcell_core::arm::ArmModel;
use liftcell_core::arm::config::ArmConfig;
use liftcell_core::backend::{ArmState, JointTrajectoryPoint};
use nalgebra::Isometry3;

/// The arm's chain, where it stands, and the crate.
#[derive(Debug, Clone)]
pub struct SimArm {
    model: ArmModel,
    base: Isometry3<f64>,
    tool_offset: Isometry3<f64>,
    /// The crate's floor and walls: `(centre, full size)`, m.
    pub boxes: Vec<([f64; 3], [f64; 3])>,
    /// Where each episode starts: at rest with the palm at the pick (the first posture of
    /// every trip), or `None` if the pick is out of reach (the cell then has no trip either).
    pub at_pick: Option<JointTrajectoryPoint>,
}

impl SimArm {
    /// The scene's arm.
    pub fn new(config: &ArmConfig) -> Result<Self, liftcell_core::kinematics::KinematicsError> {
        let model = ArmModel::from_urdf(&config.urdf, &config.tool_link)?;
        let at_pick = liftcell_core::arm::path::posture(&model, config, &liftcell_core::kinematics::palm_mount(), &config.home_rad).ok().map(|q| {
            let rest = vec![0.0; q.len()];
            JointTrajectoryPoint { time_from_start_s: 0.0, positions_rad: q, velocities_rad_s: rest.clone(), accelerations_rad_s2: rest }
        });
        Ok(Self {
            model,
            base: config.mount.isometry(),
            tool_offset: config.tool_offset.isometry(),
            boxes: config.crate_spec.boxes().iter().map(|b| (b.centre_m, b.size_m)).collect(),
            at_pick,
        })
    }

    /// The palm's pose in the cell at joint angles `q`.
    pub fn palm(&self, q: &[f64]) -> [f64; 7] {
        let p = self.base * self.model.tool_pose(q) * self.tool_offset;
        let (t, r) = (p.translation.vector, p.rotation.coords);
        [t.x, t.y, t.z, r.x, r.y, r.z, r.w]
    }

    /// The palm at the end of each of `substeps` equal parts of a tick of `dt` seconds, on
    /// the way from `from` to `to`: each joint on the quintic through both points' angles,
    /// speeds and accelerations (continuous acceleration, as the trip has).
    pub fn palm_poses(&self, from: &JointTrajectoryPoint, to: &JointTrajectoryPoint, dt: f64, substeps: usize) -> Vec<[f64; 7]> {
        (1..=substeps)
            .map(|k| {
                let s = k as f64 / substeps as f64;
                let q: Vec<f64> = (0..to.positions_rad.len()).map(|j| quintic(from, to, j, s, dt)).collect();
                self.palm(&q)
            })
            .collect()
    }

    /// What the arm reports at `now`: its joints under their URDF names and the palm's pose.
    pub fn state(&self, now: &JointTrajectoryPoint) -> ArmState {
        ArmState {
            names: self.model.joints.iter().map(|j| j.name.clone()).collect(),
            position_rad: now.positions_rad.clone(),
            velocity_rad_s: now.velocities_rad_s.clone(),
            tool_pose: self.palm(&now.positions_rad),
        }
    }
}

/// Joint `j` at fraction `s` of a tick of `dt` seconds between two points.
fn quintic(a: &JointTrajectoryPoint, b: &JointTrajectoryPoint, j: usize, s: f64, dt: f64) -> f64 {
    let at = |v: &[f64]| v.get(j).copied().unwrap_or(0.0);
    let (p0, v0, a0) = (at(&a.positions_rad), at(&a.velocities_rad_s) * dt, at(&a.accelerations_rad_s2) * dt * dt);
    let (p1, v1, a1) = (at(&b.positions_rad), at(&b.velocities_rad_s) * dt, at(&b.accelerations_rad_s2) * dt * dt);
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5;
    let h3 = 0.5 * s3 - s4 + 0.5 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    h0 * p0 + h1 * v0 + h2 * a0 + h3 * a1 + h4 * v1 + h5 * p1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(p: f64, v: f64, a: f64) -> JointTrajectoryPoint {
        JointTrajectoryPoint { time_from_start_s: 0.0, positions_rad: vec![p], velocities_rad_s: vec![v], accelerations_rad_s2: vec![a] }
    }

    #[test]
    fn the_quintic_meets_both_points_and_follows_a_polynomial_exactly() {
        // p(t) = 1 + 2t + 3t² − t³ over a tick of 0.1 s: a cubic is on every quintic through
        // its ends' values and derivatives.
        let f = |t: f64| (1.0 + 2.0 * t + 3.0 * t * t - t * t * t, 2.0 + 6.0 * t - 3.0 * t * t, 6.0 - 6.0 * t);
        let (dt, t0) = (0.1, 0.4);
        let (a, b) = (f(t0), f(t0 + dt));
        let (pa, pb) = (point(a.0, a.1, a.2), point(b.0, b.1, b.2));
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            assert!((quintic(&pa, &pb, 0, s, dt) - f(t0 + s * dt).0).abs() < 1e-12, "at {s}");
        }
    }
}
