//! The arm's trip with a head: lift straight up off the support, travel above the obstacles,
//! lower straight down into the crate (docs/arm.md, "The trip"); and, before it, the approach
//! that brings the open hand straight down onto the head.
//!
//! Each of the segments is a jerk-limited, time-optimal joint-space motion between
//! two rest states (Ruckig's state-to-state solution, `rsruckig`), all joints arriving
//! together, under the scene's joint speed, acceleration and jerk limits (and each joint's
//! URDF speed limit). Where the palm would move faster than `tool_speed_m_s`, the segment is
//! slowed down uniformly in time (speed ×k, acceleration ×k², jerk ×k³) until it does not.
//! The path is then checked at 100 Hz: the arm's links and the hand's envelope keep
//! `clearance_m` from the support and the crate, except the contacts the trip is for (the
//! hand with the support while it comes down to the head and lifts it off, the hand with the
//! crate's floor while it sets the head down).

use super::ArmModel;
use super::config::{ArmConfig, BoxSpec};
use nalgebra::{Isometry3, Translation3, Vector3};
use rsruckig::prelude::*;

/// Which part of the trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TripPhase {
    /// The open hand straight down onto the head, before the grasp (its own time line: the
    /// episode starts with it).
    Approach,
    /// Straight up off the support.
    Lift,
    /// Across, above the obstacles.
    Transport,
    /// Straight down into the crate.
    Place,
}

/// One segment of the trip: a trajectory from rest to rest.
#[derive(Debug)]
pub struct Segment {
    /// Which part of the trip.
    pub phase: TripPhase,
    /// When it starts, s from the start of the trip.
    pub start_s: f64,
    /// Its duration, s.
    pub duration_s: f64,
    /// How much it was slowed down for the tool's speed limit (1 = not at all).
    pub time_scale: f64,
    trajectory: Trajectory<0>,
}

impl Segment {
    /// The arm's state `local` seconds into this segment (`n` joints).
    fn at(&self, local: f64, n: usize) -> ArmSample {
        let (mut q, mut qd, mut qdd, mut qddd) = (
            DataArrayOrVec::<f64, 0>::new(Some(n), 0.0),
            DataArrayOrVec::new(Some(n), 0.0),
            DataArrayOrVec::new(Some(n), 0.0),
            DataArrayOrVec::new(Some(n), 0.0),
        );
        self.trajectory.at_time(local, &mut Some(&mut q), &mut Some(&mut qd), &mut Some(&mut qdd), &mut Some(&mut qddd), &mut None);
        ArmSample { phase: self.phase, q: q.to_vec(), qd: qd.to_vec(), qdd: qdd.to_vec(), qddd: qddd.to_vec() }
    }
}

/// The arm's state at an instant of the trip.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSample {
    /// Which segment.
    pub phase: TripPhase,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint speeds, rad/s.
    pub qd: Vec<f64>,
    /// Joint accelerations, rad/s².
    pub qdd: Vec<f64>,
    /// Joint jerks, rad/s³.
    pub qddd: Vec<f64>,
}

/// The planned trip.
#[derive(Debug)]
pub struct TripPath {
    /// The approach, from above the pick down to it (`start_s` 0: it runs before the grasp,
    /// on the episode's own clock, not the trip's).
    pub approach: Segment,
    /// The three segments of the trip with the head, in order.
    pub segments: Vec<Segment>,
    /// The rest postures: pick, above the pick, above the place, place.
    pub waypoints: Vec<Vec<f64>>,
    /// The arm's base in the cell.
    pub base: Isometry3<f64>,
    /// The palm in the tool link's frame.
    pub tool_offset: Isometry3<f64>,
}

/// Why no trip could be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// A rest posture out of reach.
    #[error("the arm cannot reach the {which} pose: {source}")]
    Unreachable {
        /// Which waypoint.
        which: &'static str,
        /// Why.
        source: super::IkError,
    },
    /// The trajectory generator refused the segment.
    #[error("{phase:?}: no trajectory within the limits: {message}")]
    Trajectory {
        /// Which segment.
        phase: TripPhase,
        /// Ruckig's message.
        message: String,
    },
    /// The path comes too near an obstacle.
    #[error("{phase:?} at {time_s:.2} s: {what} is {distance_m:.3} m from the {obstacle}, closer than the clearance")]
    Collision {
        /// Which segment.
        phase: TripPhase,
        /// When, s into the trip.
        time_s: f64,
        /// Which part of the arm or hand.
        what: String,
        /// Which obstacle.
        obstacle: String,
        /// How far apart, m (0 when they overlap).
        distance_m: f64,
    },
}

/// Samples per second of the collision check.
pub const CHECK_RATE_HZ: f64 = 100.0;

impl TripPath {
    /// The trip's duration, s.
    pub fn duration_s(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.start_s + s.duration_s)
    }

    /// The arm's state `t` seconds into the approach (clamped to its ends).
    pub fn approach_sample(&self, t: f64) -> ArmSample {
        self.approach.at(t.clamp(0.0, self.approach.duration_s), self.waypoints[0].len())
    }

    /// The arm's state `t` seconds into the trip (clamped to its ends).
    pub fn sample(&self, t: f64) -> ArmSample {
        let segment = self.segments.iter().rev().find(|s| t >= s.start_s).unwrap_or(&self.segments[0]);
        segment.at((t - segment.start_s).clamp(0.0, segment.duration_s), self.waypoints[0].len())
    }

    /// The palm's pose in the cell at joint angles `q`.
    pub fn palm_pose(&self, model: &ArmModel, q: &[f64]) -> Isometry3<f64> {
        self.base * model.tool_pose(q) * self.tool_offset
    }

    /// The palm origin's velocity in the cell (m/s) at angles `q` and speeds `qd`.
    pub fn palm_velocity(&self, model: &ArmModel, q: &[f64], qd: &[f64]) -> Vector3<f64> {
        palm_velocity(model, &self.base, &self.tool_offset, q, qd)
    }
}

/// The palm origin's velocity in the cell (m/s) at angles `q` and speeds `qd`, the arm's base
/// at `base` and the palm at `tool_offset` in the tool link's frame.
fn palm_velocity(model: &ArmModel, base: &Isometry3<f64>, tool_offset: &Isometry3<f64>, q: &[f64], qd: &[f64]) -> Vector3<f64> {
    let jac = model.jacobian(q);
    let twist = jac * nalgebra::DVector::from_column_slice(qd);
    let (v, w) = (Vector3::new(twist[0], twist[1], twist[2]), Vector3::new(twist[3], twist[4], twist[5]));
    let tool = model.tool_pose(q);
    let arm = (tool * tool_offset).translation.vector - tool.translation.vector;
    base.rotation * (v + w.cross(&arm))
}

/// One instant of a sampled trip: the arm and the palm it carries.
#[derive(Debug, Clone)]
pub struct TripRow {
    /// Time into the trip, s.
    pub t_s: f64,
    /// Which segment.
    pub phase: TripPhase,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// The palm's position in the cell, m.
    pub palm_m: Vector3<f64>,
    /// Its velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Its acceleration, m/s² (central differences of the velocity inside, one-sided at the
    /// ends, where the arm is at rest).
    pub acceleration: Vector3<f64>,
}

impl TripRow {
    /// `|g − a| / g`: the factor on the friction the held head needs against hanging still
    /// (`gravity_m_s2` down).
    pub fn load_factor(&self, gravity_m_s2: f64) -> f64 {
        (Vector3::new(0.0, 0.0, -gravity_m_s2) - self.acceleration).norm() / gravity_m_s2
    }
}

impl TripPath {
    /// The trip every `1/rate_hz` s, from its start to its end.
    pub fn sampled(&self, model: &ArmModel, rate_hz: f64) -> Vec<TripRow> {
        let (dt, end) = (1.0 / rate_hz, self.duration_s());
        let n = (end * rate_hz).ceil() as usize;
        let mut rows: Vec<TripRow> = (0..=n)
            .map(|k| {
                let t = (k as f64 * dt).min(end);
                let s = self.sample(t);
                let palm_m = self.palm_pose(model, &s.q).translation.vector;
                let velocity = self.palm_velocity(model, &s.q, &s.qd);
                TripRow { t_s: t, phase: s.phase, q: s.q, palm_m, velocity, acceleration: Vector3::zeros() }
            })
            .collect();
        for k in 0..=n {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n));
            let span = rows[b].t_s - rows[a].t_s;
            if span > 0.0 {
                rows[k].acceleration = (rows[b].velocity - rows[a].velocity) / span;
            }
        }
        rows
    }
}

/// The largest palm acceleration of a sampled trip (m/s²) and its largest load factor
/// (at least 1, the head hanging still).
pub fn peaks(rows: &[TripRow], gravity_m_s2: f64) -> (f64, f64) {
    rows.iter().fold((0.0, 1.0), |(a, l), r| (a.max(r.acceleration.norm()), l.max(r.load_factor(gravity_m_s2))))
}

/// The arm's posture that puts the palm at `palm` (its pose in the cell), by inverse
/// kinematics from `seed`.
pub fn posture(model: &ArmModel, config: &ArmConfig, palm: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, super::IkError> {
    let tool = config.mount.isometry().inverse() * palm * config.tool_offset.isometry().inverse();
    model.inverse(&tool, seed)
}

/// The trip of one head from `pick` to `place` (the palm's poses in the cell).
pub fn plan_trip(model: &ArmModel, config: &ArmConfig, pick: &Isometry3<f64>, place: &Isometry3<f64>) -> Result<TripPath, PathError> {
    let base = config.mount.isometry();
    let tool_offset = config.tool_offset.isometry();
    let height = (pick.translation.z + config.lift_m).max(place.translation.z + config.lift_m);
    let above = |p: &Isometry3<f64>| Isometry3::from_parts(Translation3::new(p.translation.x, p.translation.y, height), p.rotation);
    let poses = [("pick", *pick), ("above-pick", above(pick)), ("above-place", above(place)), ("place", *place)];
    let mut waypoints: Vec<Vec<f64>> = Vec::with_capacity(4);
    let mut seed = config.home_rad.clone();
    for (which, palm) in poses {
        let q = posture(model, config, &palm, &seed).map_err(|source| PathError::Unreachable { which, source })?;
        seed = q.clone();
        waypoints.push(q);
    }
    let partial = Partial { waypoints: &waypoints, base, tool_offset };
    let approach = partial.segment(model, config, TripPhase::Approach, (1, 0), 0.0)?;
    let mut segments = Vec::with_capacity(3);
    let mut start_s = 0.0;
    for (i, phase) in [TripPhase::Lift, TripPhase::Transport, TripPhase::Place].into_iter().enumerate() {
        let segment = partial.segment(model, config, phase, (i, i + 1), start_s)?;
        start_s += segment.duration_s;
        segments.push(segment);
    }
    let path = TripPath { approach, segments, waypoints, base, tool_offset };
    path.check_clearance(model, config)?;
    Ok(path)
}

/// What planning a segment needs of the trip before its segments exist.
struct Partial<'a> {
    waypoints: &'a [Vec<f64>],
    base: Isometry3<f64>,
    tool_offset: Isometry3<f64>,
}

impl Partial<'_> {
    fn palm_velocity(&self, model: &ArmModel, q: &[f64], qd: &[f64]) -> Vector3<f64> {
        palm_velocity(model, &self.base, &self.tool_offset, q, qd)
    }

    /// The time-optimal segment from waypoint `i` to `j`, slowed for the tool's speed.
    fn segment(&self, model: &ArmModel, config: &ArmConfig, phase: TripPhase, (i, j): (usize, usize), start_s: f64) -> Result<Segment, PathError> {
        let (from, to) = (&self.waypoints[i], &self.waypoints[j]);
        let n = from.len();
        let l = &config.limits;
        let mut scale = 1.0f64;
        for _ in 0..12 {
            let mut input = InputParameter::<0>::new(Some(n));
            for (j, joint) in model.joints.iter().enumerate() {
                input.current_position[j] = from[j];
                input.target_position[j] = to[j];
                input.max_velocity[j] = l.joint_velocity_rad_s.min(joint.velocity) * scale;
                input.max_acceleration[j] = l.joint_acceleration_rad_s2 * scale * scale;
                input.max_jerk[j] = l.joint_jerk_rad_s3 * scale * scale * scale;
            }
            let mut otg = Ruckig::<0, ThrowErrorHandler>::new(Some(n), 1.0 / CHECK_RATE_HZ);
            let mut trajectory = Trajectory::<0>::new(Some(n));
            otg.calculate(&input, &mut trajectory).map_err(|e| PathError::Trajectory { phase, message: e.to_string() })?;
            let duration_s = trajectory.get_duration();
            let segment = Segment { phase, start_s, duration_s, time_scale: scale, trajectory };
            // The palm's fastest moment, sampled finely (the speed peaks smoothly).
            let steps = ((duration_s * 1000.0).ceil() as usize).max(1);
            let fastest = (0..=steps)
                .map(|k| {
                    let s = segment.at(duration_s * k as f64 / steps as f64, n);
                    self.palm_velocity(model, &s.q, &s.qd).norm()
                })
                .fold(0.0f64, f64::max);
            if fastest <= l.tool_speed_m_s {
                return Ok(segment);
            }
            scale *= 0.995 * l.tool_speed_m_s / fastest;
        }
        Err(PathError::Trajectory { phase, message: format!("could not slow it under the tool speed limit of {} m/s", l.tool_speed_m_s) })
    }
}

impl TripPath {
    /// Every 1/[`CHECK_RATE_HZ`] s: the arm's links and the hand's envelope against the
    /// support and the crate.
    fn check_clearance(&self, model: &ArmModel, config: &ArmConfig) -> Result<(), PathError> {
        use parry3d::shape::{Ball, Cuboid, Cylinder, Shape};
        let cuboid = |b: &BoxSpec| (pose_at(&Isometry3::translation(b.centre_m[0], b.centre_m[1], b.centre_m[2])), Cuboid::new(v3(b.size_m.map(|s| 0.5 * s))));
        let crate_boxes = config.crate_spec.boxes();
        let (support_pose, support) = cuboid(&config.support);
        let mut obstacles: Vec<(&str, parry3d::math::Pose, Cuboid)> = vec![("support", support_pose, support)];
        for (i, b) in crate_boxes.iter().enumerate() {
            let (pose, shape) = cuboid(b);
            obstacles.push((if i == 0 { "crate's floor" } else { "crate's wall" }, pose, shape));
        }
        // The links' shapes; a URDF cylinder lies along z, parry's along y.
        let to_y = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        let shapes: Vec<(usize, Isometry3<f64>, Box<dyn Shape>)> = model
            .shapes
            .iter()
            .map(|s| -> (usize, Isometry3<f64>, Box<dyn Shape>) {
                match s.kind {
                    super::ArmShapeKind::Cylinder { radius_m, length_m } => {
                        (s.link, s.pose * to_y, Box::new(Cylinder::new(0.5 * length_m as f32, radius_m as f32)))
                    }
                    super::ArmShapeKind::Box { size_m } => (s.link, s.pose, Box::new(Cuboid::new(v3(size_m.map(|x| 0.5 * x))))),
                    super::ArmShapeKind::Sphere { radius_m } => (s.link, s.pose, Box::new(Ball::new(radius_m as f32))),
                }
            })
            .collect();
        // A pair whose bounding spheres are farther apart than the clearance needs no GJK.
        let radius = |shape: &dyn Shape| shape.compute_local_bounding_sphere().radius;
        let far = |a: &Isometry3<f64>, ra: f32, b: &parry3d::math::Pose, shape: &Cuboid| {
            let (ca, cb) = (a.translation.vector, b.translation);
            let d = ((ca.x as f32 - cb.x).powi(2) + (ca.y as f32 - cb.y).powi(2) + (ca.z as f32 - cb.z).powi(2)).sqrt();
            f64::from(d - ra - shape.half_extents.length()) > config.clearance_m
        };
        let shape_radii: Vec<f32> = shapes.iter().map(|(_, _, s)| radius(s.as_ref())).collect();
        let envelope = &config.hand_envelope;
        let envelope_shape = Cuboid::new(v3(envelope.size_m.map(|s| 0.5 * s)));
        let envelope_pose = Isometry3::translation(envelope.centre_m[0], envelope.centre_m[1], envelope.centre_m[2]);
        // The approach's instants (on its own clock), then the trip's.
        let instants = |duration: f64| (0..=(duration * CHECK_RATE_HZ).ceil() as usize).map(move |k| (k as f64 / CHECK_RATE_HZ).min(duration));
        let approach = instants(self.approach.duration_s).map(|t| (t, self.approach_sample(t)));
        let trip = instants(self.duration_s()).map(|t| (t, self.sample(t)));
        for (t, s) in approach.chain(trip) {
            let links: Vec<Isometry3<f64>> = model.link_poses(&s.q).into_iter().map(|p| self.base * p).collect();
            let palm = self.palm_pose(model, &s.q);
            for (name, pose, obstacle) in &obstacles {
                for ((link, offset, shape), &r) in shapes.iter().zip(&shape_radii) {
                    let at = links[*link] * offset;
                    if far(&at, r, pose, obstacle) {
                        continue;
                    }
                    let d = parry3d::query::distance(&pose_at(&at), shape.as_ref(), pose, obstacle).map_or(0.0, |d| d.distance);
                    if f64::from(d) < config.clearance_m {
                        return Err(PathError::Collision {
                            phase: s.phase,
                            time_s: t,
                            what: format!("arm link {link}"),
                            obstacle: (*name).into(),
                            distance_m: f64::from(d),
                        });
                    }
                }
                let exempt = (matches!(s.phase, TripPhase::Approach | TripPhase::Lift) && *name == "support")
                    || (s.phase == TripPhase::Place && *name == "crate's floor");
                let at = palm * envelope_pose;
                if !exempt && !far(&at, envelope_shape.half_extents.length(), pose, obstacle) {
                    let d = parry3d::query::distance(&pose_at(&at), &envelope_shape, pose, obstacle).map_or(0.0, |d| d.distance);
                    if f64::from(d) < config.clearance_m {
                        return Err(PathError::Collision {
                            phase: s.phase,
                            time_s: t,
                            what: "the hand".into(),
                            obstacle: (*name).into(),
                            distance_m: f64::from(d),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

fn v3(v: [f64; 3]) -> parry3d::math::Vector {
    parry3d::math::Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn pose_at(p: &Isometry3<f64>) -> parry3d::math::Pose {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    parry3d::math::Pose::from_parts(v3([t.x, t.y, t.z]), parry3d::math::Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use std::path::Path;

    fn scene() -> Scene {
        Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/lettuce_pick_place.ron")).expect("scene")
    }

    fn planned(config: &ArmConfig) -> (ArmModel, Result<TripPath, PathError>) {
        let model = ArmModel::from_urdf(&config.urdf, &config.tool_link).expect("urdf");
        let pick = crate::kinematics::palm_mount();
        // A `Pose` place draws nothing from the generator.
        let (place, _) = super::super::config::place_pose(config, &pick, &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0));
        let path = plan_trip(&model, config, &pick, &place);
        (model, path)
    }

    /// The shipped scene's arm, its chain and its trip.
    fn shipped() -> (ArmConfig, ArmModel, TripPath) {
        let config = scene().arm.expect("arm");
        let (model, path) = planned(&config);
        (config, model, path.unwrap_or_else(|e| panic!("{e}")))
    }

    /// Every joint of `s` within its position limits and the scene's speed, acceleration and
    /// jerk limits (each speed capped by the URDF's).
    fn assert_within_limits(model: &ArmModel, l: &super::super::config::PathLimits, s: &ArmSample) {
        let eps = 1e-6;
        for (j, joint) in model.joints.iter().enumerate() {
            assert!(s.q[j] >= joint.lower && s.q[j] <= joint.upper, "joint {j} beyond its limits");
            assert!(s.qd[j].abs() <= l.joint_velocity_rad_s.min(joint.velocity) + eps, "joint {j} at {} rad/s", s.qd[j]);
            assert!(s.qdd[j].abs() <= l.joint_acceleration_rad_s2 + eps, "joint {j} at {} rad/s²", s.qdd[j]);
            assert!(s.qddd[j].abs() <= l.joint_jerk_rad_s3 + eps, "joint {j} at {} rad/s³", s.qddd[j]);
        }
    }

    #[test]
    fn the_trip_keeps_every_limit_at_every_millisecond_and_ends_at_the_place() {
        let (config, model, path) = shipped();
        let l = &config.limits;
        let duration = path.duration_s();
        assert!(duration > 0.5 && duration < 20.0, "a trip of {duration} s");
        let steps = (duration * 1000.0).ceil() as usize;
        let (mut fastest, mut phases) = (0.0f64, Vec::new());
        for k in 0..=steps {
            let s = path.sample(k as f64 / 1000.0);
            assert_within_limits(&model, l, &s);
            fastest = fastest.max(path.palm_velocity(&model, &s.q, &s.qd).norm());
            if phases.last() != Some(&s.phase) {
                phases.push(s.phase);
            }
        }
        assert!(fastest <= l.tool_speed_m_s + 1e-6, "the palm moved at {fastest} m/s");
        assert_eq!(phases, [TripPhase::Lift, TripPhase::Transport, TripPhase::Place]);
        // Starts at the pick, ends at the place, at rest.
        let (start, end) = (path.sample(0.0), path.sample(duration));
        let pick = crate::kinematics::palm_mount();
        assert!((path.palm_pose(&model, &start.q).translation.vector - pick.translation.vector).norm() < 1e-6);
        let place = path.palm_pose(&model, &end.q).translation.vector;
        let super::super::config::PlaceTarget::Pose { position_m: [x, y, z], .. } = config.place else { panic!("a pose") };
        assert!((place - Vector3::new(x, y, z)).norm() < 1e-6, "ended at {place}");
        assert!(end.qd.iter().chain(&end.qdd).all(|v| v.abs() < 1e-9));
        // The lift and the place are straight up and down, to within the joint-space
        // motion's bow.
        let lift = &path.segments[0];
        for k in 0..=20 {
            let s = path.sample(lift.duration_s * k as f64 / 20.0);
            let p = path.palm_pose(&model, &s.q).translation.vector;
            assert!((p.x - pick.translation.x).hypot(p.y - pick.translation.y) < 0.01, "the lift strays to {p}");
        }
    }

    #[test]
    fn the_approach_comes_straight_down_onto_the_pick_within_every_limit_and_ends_at_rest() {
        let (config, model, path) = shipped();
        let (l, a) = (&config.limits, &path.approach);
        assert!(a.duration_s > 0.1 && a.duration_s < 5.0, "an approach of {} s", a.duration_s);
        let pick = crate::kinematics::palm_mount().translation.vector;
        for k in 0..=(a.duration_s * 1000.0).ceil() as usize {
            let s = path.approach_sample(k as f64 / 1000.0);
            assert_eq!(s.phase, TripPhase::Approach);
            assert_within_limits(&model, l, &s);
            assert!(path.palm_velocity(&model, &s.q, &s.qd).norm() <= l.tool_speed_m_s + 1e-6);
            let p = path.palm_pose(&model, &s.q).translation.vector;
            assert!((p.x - pick.x).hypot(p.y - pick.y) < 0.01, "the approach strays to {p}");
        }
        // From above the pick (where the lift goes) down to the pick, where the trip starts, at rest.
        let (start, end) = (path.approach_sample(0.0), path.approach_sample(a.duration_s));
        let top = path.palm_pose(&model, &start.q).translation.vector;
        assert!((top.z - pick.z - config.lift_m).abs() < 1e-6, "starts at {top}");
        assert!(start.q.iter().zip(&path.waypoints[1]).all(|(a, b)| (a - b).abs() < 1e-9), "the lift's top posture");
        assert!(end.q.iter().zip(&path.sample(0.0).q).all(|(a, b)| (a - b).abs() < 1e-9), "ends where the lift starts");
        assert!(end.qd.iter().chain(&end.qdd).chain(&start.qd).all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn faster_limits_give_a_shorter_trip_and_a_tighter_tool_limit_a_longer_one() {
        let s = scene();
        let base = s.arm.clone().expect("arm");
        let duration = |f: &dyn Fn(&mut ArmConfig)| {
            let mut c = base.clone();
            f(&mut c);
            planned(&c).1.expect("a trip").duration_s()
        };
        let normal = duration(&|_| {});
        assert!(duration(&|c| c.limits.joint_acceleration_rad_s2 *= 2.0) < normal);
        let slow = duration(&|c| c.limits.tool_speed_m_s = 0.1);
        assert!(slow > normal * 1.5, "{slow} s against {normal} s");
    }

    #[test]
    fn a_crate_in_the_way_is_a_collision_named_with_its_time() {
        let s = scene();
        let mut config = s.arm.clone().expect("arm");
        // Walls as high as the path: the hand cannot pass over them.
        config.crate_spec.inner_m[2] = 0.6;
        let (_, path) = planned(&config);
        let e = path.expect_err("walls higher than the trip");
        assert!(matches!(e, PathError::Collision { .. }), "{e}");
        assert!(e.to_string().contains("crate"), "{e}");
        // A place out of reach is refused with the pose that is.
        let mut far = s.arm.clone().expect("arm");
        far.place = super::super::config::PlaceTarget::Pose { position_m: [2.0, 2.0, 0.3], yaw_rad: 0.0 };
        let e = planned(&far).1.expect_err("out of reach");
        assert!(e.to_string().contains("above-place") || e.to_string().contains("place"), "{e}");
    }
}
