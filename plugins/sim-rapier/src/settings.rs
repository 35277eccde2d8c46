//! The simulation's scene settings: `backend: Sim((…))`.

use liftcell_core::control::Preshape;
use liftcell_core::error::Issues;
use liftcell_core::limits::Range;
use liftcell_core::scene::Scene;
use serde::{Deserialize, Serialize};

/// Physics rates the simulation accepts, Hz.
pub const PHYSICS_RATE_HZ: Range = Range::new(1.0, 20_000.0, "Hz");
/// Solver iterations per physics step.
pub const SOLVER_ITERATIONS: Range = Range::new(1.0, 256.0, "");

/// Where the simulation puts each episode's object (docs/design.md §7: "placed between the open
/// fingers").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Placement {
    /// Midway between the distal pad centres of the open (pre-grasp) hand.
    #[default]
    OpenHand,
    /// Midway between the distal pad centres where the closing fingers will meet an object
    /// of this width (the proximal joints swept closed from the pre-grasp posture).
    PinchPoint,
    /// Midway between the distal pad faces in the posture where the pads are parallel and the
    /// object's width apart: where a hand closing with `controller.preshape: ParallelPads`
    /// meets it (the real cell's support puts the object there).
    ParallelPinch,
}

/// Settings of the rapier simulation backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// Physics rate, Hz; a multiple of the control rate.
    pub physics_hz: f64,
    /// Velocity solver iterations per physics step.
    pub solver_iterations: usize,
    /// Solver iterations of a step in which the object touches no part of the hand (the
    /// fingers closing through air, opening after a drop): the joints alone converge in a
    /// few, and a third of an episode's steps are such (capped by `solver_iterations`).
    #[serde(default = "default_free_iterations")]
    pub free_solver_iterations: usize,
    /// Natural frequency of the contact constraint, Hz (rapier's `contact_softness`):
    /// stiffer contacts sink less into the object.
    pub contact_natural_frequency_hz: f64,
    /// Stiffness of the simulated joint servos (the SDH's own position loop), N·m/rad.
    pub servo_stiffness_nm_per_rad: f64,
    /// Damping of the joint servos, N·m·s/rad.
    pub servo_damping_nms_per_rad: f64,
    /// Torque limit of the proximal and distal joint motors, N·m.
    pub max_joint_torque_nm: f64,
    /// Stiffness of a joint commanded to hold still (zero velocity), N·m/rad: the SDH's
    /// gears are self-locking, so a holding joint is far stiffer than a moving one.
    #[serde(default = "default_holding_stiffness")]
    pub holding_stiffness_nm_per_rad: f64,
    /// Torque a holding joint resists before it slips, N·m.
    #[serde(default = "default_holding_torque")]
    pub holding_torque_nm: f64,
    /// Reflected rotor inertia of each joint's drive (the "armature"), kg·m², added to every
    /// moving link: the SDH's geared motors make its joints far heavier than the links alone.
    /// A heavier joint is slower to ring, so the solver needs fewer iterations. Without it
    /// the light URDF links cannot carry the motors' torque through a pinch of a heavy
    /// object: the grip saturates near 8 N whatever is asked (README "The simulated hand").
    #[serde(default = "default_armature")]
    pub armature_kg_m2: f64,
    /// Fuse the joints a pinch never moves (base rotation, thumb) at their pre-grasp angle
    /// instead of simulating their servos: half the joint constraints, about twice as fast; the
    /// hand is then as stiff there as the SDH's self-locking gears (the default cell does this).
    #[serde(default)]
    pub lock_idle_joints: bool,
    /// The solver's length scale, m (rapier's `length_unit`): its slop (0.5 % of it), contact
    /// prediction distance (2 %) and corrective velocities scale with it. rapier is tuned for
    /// metre-sized bodies; a hand pinching 5–15 cm food wants 0.1 m, where the solver lets a
    /// pad sink at most 0.5 mm into the object before it pushes back.
    #[serde(default = "default_length_unit")]
    pub length_unit_m: f64,
    /// Warm-start the joint constraints with last step's impulses (rapier's
    /// `warmstart_joints`): the finger chains converge in fewer iterations.
    #[serde(default)]
    pub warmstart_joints: bool,
    /// Where the object is placed.
    #[serde(default)]
    pub placement: Placement,
    /// Radius of the distal (fingertip) pads' curved sensing face, mm; `None` = flat pads.
    /// The DSA fingertip pad curves toward the tip; a curved face keeps the contact normal
    /// level as the distal link tilts, instead of wedging the object out of the pinch.
    #[serde(default)]
    pub distal_pad_radius_mm: Option<f64>,
    /// The curved fingertip pad is domed (a spherical cap of `distal_pad_radius_mm`, curved
    /// across the finger too) instead of a cylinder across the finger. A cylinder meets a
    /// lying cylinder along a line whose contact points rapier picks at one end or the other
    /// from step to step: the object then tips about the pinch axis and slips at forces up to
    /// 20 % above its friction limit, and whether a force holds stops being monotone. A dome
    /// touches it at one point on the pinch axis through the object's centre (measured:
    /// README "The simulated hand").
    #[serde(default)]
    pub distal_pad_dome: bool,
    /// Width of the pad's elastic skin over which pressure spreads, mm: texels within this
    /// distance of the object surface share the contact force.
    pub pad_skin_mm: f64,
    /// Standard gravity, m/s².
    pub gravity_m_s2: f64,
}

fn default_holding_stiffness() -> f64 {
    600.0
}

fn default_free_iterations() -> usize {
    2
}

fn default_holding_torque() -> f64 {
    20.0
}

/// 0.001 kg·m²: the order of the SDH drives' reflected rotor inertia (a small DC motor's
/// rotor through its high-ratio gear); 0.0005–0.005 give the same grip (measured).
fn default_armature() -> f64 {
    0.001
}

fn default_length_unit() -> f64 {
    0.1
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            physics_hz: 240.0,
            solver_iterations: 16,
            free_solver_iterations: default_free_iterations(),
            contact_natural_frequency_hz: 100.0,
            servo_stiffness_nm_per_rad: 150.0,
            servo_damping_nms_per_rad: 0.4,
            max_joint_torque_nm: 6.0,
            holding_stiffness_nm_per_rad: default_holding_stiffness(),
            holding_torque_nm: default_holding_torque(),
            armature_kg_m2: default_armature(),
            lock_idle_joints: false,
            length_unit_m: default_length_unit(),
            warmstart_joints: false,
            placement: Placement::OpenHand,
            distal_pad_radius_mm: Some(60.0),
            distal_pad_dome: true,
            pad_skin_mm: 3.0,
            gravity_m_s2: 9.81,
        }
    }
}

/// Every value check of the settings against the scene, as `(field path, message)`.
pub fn check(s: &SimSettings, scene: &Scene) -> Issues {
    let mut out = Issues::new();
    let bad = &mut out;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if let Some(m) = PHYSICS_RATE_HZ.check(s.physics_hz) {
        bad.push("backend.physics_hz", m);
    } else if positive(scene.controller.rate_hz) {
        let ratio = s.physics_hz / scene.controller.rate_hz;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() < 1.0 {
            bad.push("backend.physics_hz", format!("must be a whole multiple of controller.rate_hz ({}), got {}", scene.controller.rate_hz, s.physics_hz));
        }
    }
    if let Some(m) = SOLVER_ITERATIONS.check_count(s.solver_iterations as u64) {
        bad.push("backend.solver_iterations", m);
    }
    if let Some(m) = SOLVER_ITERATIONS.check_count(s.free_solver_iterations as u64) {
        bad.push("backend.free_solver_iterations", m);
    }
    for (name, v) in [
        ("backend.contact_natural_frequency_hz", s.contact_natural_frequency_hz),
        ("backend.servo_stiffness_nm_per_rad", s.servo_stiffness_nm_per_rad),
        ("backend.max_joint_torque_nm", s.max_joint_torque_nm),
        ("backend.holding_stiffness_nm_per_rad", s.holding_stiffness_nm_per_rad),
        ("backend.holding_torque_nm", s.holding_torque_nm),
        ("backend.gravity_m_s2", s.gravity_m_s2),
        ("backend.length_unit_m", s.length_unit_m),
    ] {
        if !positive(v) {
            bad.push(name, format!("must be positive, got {v}"));
        }
    }
    if !(s.servo_damping_nms_per_rad.is_finite() && s.servo_damping_nms_per_rad >= 0.0) {
        bad.push("backend.servo_damping_nms_per_rad", format!("must be ≥ 0, got {}", s.servo_damping_nms_per_rad));
    }
    if let Some(r) = s.distal_pad_radius_mm.filter(|r| !(r.is_finite() && *r > 25.0)) {
        bad.push("backend.distal_pad_radius_mm", format!("must be above 25 mm (half the pad length) or None, got {r}"));
    }
    if !(s.pad_skin_mm.is_finite() && s.pad_skin_mm > 0.0) {
        bad.push("backend.pad_skin_mm", format!("must be positive, got {}", s.pad_skin_mm));
    }
    if s.placement == Placement::ParallelPinch && scene.controller.preshape != Preshape::ParallelPads {
        bad.push("backend.placement", "ParallelPinch places the object where parallel pads meet it: it needs `controller: (preshape: ParallelPads)`");
    }
    out
}
