//! The grasp controller's action phases (docs/design.md §5, thesis 4-3): closing → lifting/holding →
//! opening, the episode's end rules, and the safety clamps every command passes through.

use crate::afferents::Afferents;
use crate::hand::{JointCommand, JointMode, JointState, NUM_JOINTS, joint};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// When the load (gravity in simulation, the removed support box in the real cell) comes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum LoadRelease {
    /// At the tick both distal pads touch (the thesis's protocol, docs/design.md §7).
    #[default]
    AtContact,
    /// Once the grasp force has stayed within `tolerance` (a fraction) of the desired force
    /// for `ticks` ticks: the quasi-static protocol that measures the minimal holding force.
    AfterSettle {
        /// Relative tolerance on `|F_g − F_des| / F_des`.
        tolerance: f64,
        /// Consecutive ticks within tolerance.
        ticks: u32,
    },
}

impl LoadRelease {
    /// The quasi-static protocol's preset (3 % for 6 ticks, 0.2 s at 30 Hz): what
    /// `min-force --settled` and `trace --settled` switch to, and what the shipped simulated
    /// cell (`scenes/cells/sdh_sim.ron`) writes.
    pub const SETTLED: Self = Self::AfterSettle { tolerance: 0.03, ticks: 6 };
}

/// How the distal joints are set while the proximal joints close (thesis eq. 4-8 moves only
/// the proximal joints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Preshape {
    /// The thesis's law: the distal joints stay at the pre-grasp angle θ(0) while closing.
    #[default]
    Thesis,
    /// While the proximal joints close, the distal joints go to the angle at which the
    /// fingertip pads meet an object of the *measured* width parallel (the hand's URDF
    /// kinematics, [`crate::kinematics::HandKinematics::parallel_pinch`]); a width out of reach
    /// falls back to the thesis's law. The cell knows the width before closing (vision or
    /// the operator's feed), as a real cell does.
    ParallelPads,
}

/// Controller parameters (thesis table 7-1 and the end rules of docs/design.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Control and sensing rate, Hz (docs/design.md §1: 30 Hz).
    pub rate_hz: f64,
    /// Closing velocity of the proximal joints, rad/s (VCLOSE).
    pub v_close_rad_s: f64,
    /// Velocity gain when the force is above the desired one, rad/(s·N) (KVOPEN).
    pub kv_open: f64,
    /// Velocity gain when the force is below the desired one, rad/(s·N) (KVCLOSE).
    pub kv_close: f64,
    /// Acceleration gain above the desired force, rad/(s²·N) (KAOPEN); `None` = velocity only.
    #[serde(default)]
    pub ka_open: Option<f64>,
    /// Acceleration gain below the desired force, rad/(s²·N) (KACLOSE).
    #[serde(default)]
    pub ka_close: Option<f64>,
    /// Failure when pinch contact is lost for longer than this, s.
    pub contact_lost_s: f64,
    /// Success when held this long without failure, s.
    pub hold_s: f64,
    /// Give up closing after this long without contact, s.
    pub closing_timeout_s: f64,
    /// Opening ends when every joint is within this of the pre-grasp posture, rad …
    pub opening_tolerance_rad: f64,
    /// … or after this long, s.
    pub opening_timeout_s: f64,
    /// Largest joint velocity ever commanded, rad/s.
    pub max_joint_velocity_rad_s: f64,
    /// When the load comes on.
    #[serde(default)]
    pub load_release: LoadRelease,
    /// How the distal joints are set while closing.
    #[serde(default)]
    pub preshape: Preshape,
}

impl ControllerConfig {
    /// The thesis's simulation gains (table 7-1).
    pub fn thesis_simulation() -> Self {
        Self {
            rate_hz: 30.0,
            v_close_rad_s: 0.4,
            kv_open: 0.005,
            kv_close: 0.025,
            ka_open: None,
            ka_close: None,
            contact_lost_s: 0.33,
            hold_s: 5.0,
            closing_timeout_s: 4.0,
            opening_tolerance_rad: 0.03,
            opening_timeout_s: 1.5,
            max_joint_velocity_rad_s: 1.4,
            load_release: LoadRelease::AtContact,
            preshape: Preshape::Thesis,
        }
    }

    /// Seconds per tick.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Held for the whole hold time.
    Held,
    /// Pinch contact lost for longer than allowed: the object slipped out.
    Dropped,
    /// The fingers never reached the object.
    NoContact,
    /// A non-finite sensor value or command: the hand was stopped.
    Fault,
    /// The vision pipeline found no usable object, repeatedly.
    VisionFailed,
    /// The link to the hardware failed (lost connection, no replies): the hand was stopped
    /// and the run ends after this episode.
    LinkLost,
}

impl EndReason {
    /// A fault of the hardware or its link, not an outcome of the grasp: such an episode is
    /// recorded but teaches the learner nothing and is left out of the success rates.
    pub fn is_fault(self) -> bool {
        matches!(self, EndReason::Fault | EndReason::LinkLost)
    }

    /// Lower-case name for result files.
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::Held => "held",
            EndReason::Dropped => "dropped",
            EndReason::NoContact => "no_contact",
            EndReason::Fault => "fault",
            EndReason::VisionFailed => "vision_failed",
            EndReason::LinkLost => "link_lost",
        }
    }
}

/// The controller's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Between episodes.
    Idle,
    /// The arm brings the open hand down onto the new episode's object (a scene with `arm:`);
    /// the fingers hold the pre-grasp posture, and closing starts when it arrives.
    Approaching,
    /// Fingers closing on the object.
    Closing,
    /// Tracking the desired force.
    Holding,
    /// Going back to the pre-grasp posture after the episode was judged.
    Opening,
}

/// The phase machine's state, a component of the hand.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct GraspController {
    /// Current phase.
    pub phase: Phase,
    /// Ticks spent in the current phase.
    pub phase_ticks: u32,
    /// Consecutive holding ticks without pinch contact.
    pub no_contact_ticks: u32,
    /// Ticks held since the load came on.
    pub loaded_ticks: u32,
    /// Whether the load is on.
    pub load_released: bool,
    /// Consecutive ticks within the settle tolerance.
    pub settle_ticks: u32,
    /// Set on the tick the episode is judged.
    pub outcome: Option<EndReason>,
    /// Set when the judgement happened this very tick (cleared next tick).
    pub just_ended: bool,
    /// Set on the tick holding starts (cleared next tick).
    pub just_gripped: bool,
    /// The distal angle (rad) the distal joints go to while closing ([`Preshape::ParallelPads`]);
    /// `None` holds them at the pre-grasp angle (the thesis's law).
    pub closing_distal_rad: Option<f64>,
}

impl Default for GraspController {
    fn default() -> Self {
        Self {
            phase: Phase::Idle,
            phase_ticks: 0,
            no_contact_ticks: 0,
            loaded_ticks: 0,
            load_released: false,
            settle_ticks: 0,
            outcome: None,
            just_ended: false,
            just_gripped: false,
            closing_distal_rad: None,
        }
    }
}

impl GraspController {
    /// Starts closing (a new episode).
    pub fn start(&mut self) {
        *self = Self { phase: Phase::Closing, ..Self::default() };
    }

    /// Waits for the arm's approach before closing (called after [`GraspController::start`]).
    pub fn approach(&mut self) {
        self.enter(Phase::Approaching);
    }

    /// The arm has arrived at the pick: closing starts.
    pub fn arrived(&mut self) {
        if self.phase == Phase::Approaching {
            self.enter(Phase::Closing);
        }
    }

    /// Ends the episode as failed now (the hand opens).
    pub fn fail(&mut self, reason: EndReason) {
        self.end(reason);
    }

    /// Drops the episode without a judgement: straight back to idle.
    pub fn abandon(&mut self) {
        *self = Self::default();
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_ticks = 0;
    }

    fn end(&mut self, reason: EndReason) {
        self.outcome = Some(reason);
        self.just_ended = true;
        self.load_released = false;
        self.enter(Phase::Opening);
    }

    /// One tick of the phase machine from what the hand feels. `desired_force_n` is the force
    /// currently asked for (used by [`LoadRelease::AfterSettle`]).
    pub fn advance(&mut self, config: &ControllerConfig, afferents: &Afferents, joints: &JointState, pregrasp_rad: &[f64; NUM_JOINTS], desired_force_n: f64) {
        self.just_ended = false;
        self.just_gripped = false;
        self.phase_ticks += 1;
        let dt = config.dt_s();
        let finite = afferents.grasp_force_n.is_finite()
            && afferents.disturbance_n.is_finite()
            && joints.position_rad.iter().chain(&joints.velocity_rad_s).all(|v| v.is_finite());
        match self.phase {
            Phase::Idle => {}
            _ if !finite && self.phase != Phase::Opening => self.end(EndReason::Fault),
            Phase::Approaching => {}
            Phase::Closing => {
                if afferents.left_contact && afferents.right_contact {
                    self.enter(Phase::Holding);
                    self.just_gripped = true;
                    self.load_released = matches!(config.load_release, LoadRelease::AtContact);
                } else if f64::from(self.phase_ticks) * dt > config.closing_timeout_s {
                    self.end(EndReason::NoContact);
                }
            }
            Phase::Holding => {
                if afferents.left_contact && afferents.right_contact {
                    self.no_contact_ticks = 0;
                } else {
                    self.no_contact_ticks += 1;
                    if f64::from(self.no_contact_ticks) * dt > config.contact_lost_s {
                        self.end(EndReason::Dropped);
                        return;
                    }
                }
                if self.load_released {
                    self.loaded_ticks += 1;
                    if f64::from(self.loaded_ticks) * dt >= config.hold_s {
                        self.end(EndReason::Held);
                    }
                } else if let LoadRelease::AfterSettle { tolerance, ticks } = config.load_release {
                    let err = (afferents.grasp_force_n - desired_force_n).abs();
                    if err <= tolerance * desired_force_n.max(1e-9) {
                        self.settle_ticks += 1;
                    } else {
                        self.settle_ticks = 0;
                    }
                    // Release after settling, or after 3 s at worst so nothing waits forever.
                    if self.settle_ticks >= ticks || f64::from(self.phase_ticks) * dt > 3.0 {
                        self.load_released = true;
                    }
                }
            }
            Phase::Opening => {
                let reached = joints.position_rad.iter().zip(pregrasp_rad).all(|(q, q0)| (q - q0).abs() <= config.opening_tolerance_rad);
                if reached || f64::from(self.phase_ticks) * dt >= config.opening_timeout_s {
                    self.enter(Phase::Idle);
                }
            }
        }
    }

    /// The joint commands for this tick (docs/design.md §5), already through the safety clamp.
    pub fn commands(&self, config: &ControllerConfig, afferents: &Afferents, desired_force_n: f64, pregrasp_rad: &[f64; NUM_JOINTS]) -> JointCommand {
        let hold_pose = |j: usize| JointMode::Position { position_rad: pregrasp_rad[j] };
        let mut cmd = JointCommand { joints: std::array::from_fn(hold_pose) };
        match self.phase {
            Phase::Idle | Phase::Approaching | Phase::Opening => {}
            Phase::Closing => {
                let v = JointMode::Velocity { velocity_rad_s: config.v_close_rad_s, acceleration_rad_s2: None };
                cmd.joints[joint::F1_PROXIMAL] = v;
                cmd.joints[joint::F3_PROXIMAL] = v;
                let distal = self.closing_distal_rad.map_or(JointMode::HOLD, |position_rad| JointMode::Position { position_rad });
                cmd.joints[joint::F1_DISTAL] = distal;
                cmd.joints[joint::F3_DISTAL] = distal;
            }
            Phase::Holding => {
                let delta = desired_force_n - afferents.grasp_force_n;
                let (kv, ka) = if delta >= 0.0 { (config.kv_close, config.ka_close) } else { (config.kv_open, config.ka_open) };
                let m = JointMode::Velocity { velocity_rad_s: kv * delta, acceleration_rad_s2: ka.map(|k| k * delta) };
                cmd.joints[joint::F1_PROXIMAL] = JointMode::HOLD;
                cmd.joints[joint::F3_PROXIMAL] = JointMode::HOLD;
                cmd.joints[joint::F1_DISTAL] = m;
                cmd.joints[joint::F3_DISTAL] = m;
            }
        }
        clamp_command(cmd, config.max_joint_velocity_rad_s)
    }
}

/// Clamps every velocity to `±max_velocity` and turns the whole command into "stop" (zero
/// velocity everywhere) if any number in it is not finite: a NaN never reaches a motor.
pub fn clamp_command(mut cmd: JointCommand, max_velocity: f64) -> JointCommand {
    if !cmd.joints.iter().all(JointMode::is_finite) {
        return JointCommand { joints: [JointMode::HOLD; NUM_JOINTS] };
    }
    for m in &mut cmd.joints {
        if let JointMode::Velocity { velocity_rad_s, .. } = m {
            *velocity_rad_s = velocity_rad_s.clamp(-max_velocity, max_velocity);
        }
    }
    cmd
}

/// Clamps a desired grasp force into `[0, max_force_n]` (the food's safety limit); a
/// non-finite request becomes 0.
pub fn clamp_force(force_n: f64, max_force_n: f64) -> f64 {
    if force_n.is_finite() { force_n.clamp(0.0, max_force_n) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};
    const PRE: [f64; 7] = [FRAC_PI_2, -FRAC_PI_2, 0.0, -FRAC_PI_4, FRAC_PI_6, -FRAC_PI_4, FRAC_PI_6];

    fn touching(f: f64) -> Afferents {
        Afferents { grasp_force_n: f, left_force_n: f, right_force_n: f, left_contact: true, right_contact: true, ..Default::default() }
    }

    fn state_at(q: [f64; 7]) -> JointState {
        JointState { position_rad: q, velocity_rad_s: [0.0; 7] }
    }

    #[test]
    fn closing_moves_only_the_proximal_joints() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        let cmd = c.commands(&cfg, &Afferents::default(), 10.0, &PRE);
        for j in 0..7 {
            let expected_closing = j == joint::F1_PROXIMAL || j == joint::F3_PROXIMAL;
            match cmd.joints[j] {
                JointMode::Velocity { velocity_rad_s, .. } if expected_closing => assert_eq!(velocity_rad_s, 0.4),
                JointMode::Velocity { velocity_rad_s, .. } => assert_eq!(velocity_rad_s, 0.0, "joint {j}"),
                JointMode::Position { .. } => assert!(!expected_closing),
            }
        }
    }

    #[test]
    fn a_parallel_preshape_sets_the_distal_joints_while_closing() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.closing_distal_rad = Some(0.17);
        let cmd = c.commands(&cfg, &Afferents::default(), 10.0, &PRE);
        assert_eq!(cmd.joints[joint::F1_DISTAL], JointMode::Position { position_rad: 0.17 });
        assert_eq!(cmd.joints[joint::F3_DISTAL], JointMode::Position { position_rad: 0.17 });
        assert_eq!(cmd.joints[joint::F1_PROXIMAL], JointMode::Velocity { velocity_rad_s: 0.4, acceleration_rad_s2: None });
        // Holding: the force loop on the distal joints, as without a preshape.
        c.advance(&cfg, &touching(1.0), &state_at(PRE), &PRE, 10.0);
        assert!(matches!(c.commands(&cfg, &touching(6.0), 10.0, &PRE).joints[joint::F1_DISTAL], JointMode::Velocity { .. }));
    }

    #[test]
    fn holding_uses_the_asymmetric_gains_on_the_distal_joints() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.advance(&cfg, &touching(1.0), &state_at(PRE), &PRE, 10.0);
        assert_eq!(c.phase, Phase::Holding);
        assert!(c.load_released && c.just_gripped);
        let up = c.commands(&cfg, &touching(6.0), 10.0, &PRE);
        assert_eq!(up.joints[joint::F1_DISTAL], JointMode::Velocity { velocity_rad_s: 0.025 * 4.0, acceleration_rad_s2: None });
        let down = c.commands(&cfg, &touching(12.0), 10.0, &PRE);
        let JointMode::Velocity { velocity_rad_s, .. } = down.joints[joint::F3_DISTAL] else { panic!() };
        assert!((velocity_rad_s - 0.005 * -2.0).abs() < 1e-12);
    }

    #[test]
    fn contact_lost_longer_than_the_limit_is_a_failure() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.advance(&cfg, &touching(5.0), &state_at(PRE), &PRE, 5.0);
        let lost = Afferents::default();
        // 0.33 s at 30 Hz: ten ticks (0.333 s) is the first that is *longer* than 0.33 s.
        for _ in 0..9 {
            c.advance(&cfg, &lost, &state_at(PRE), &PRE, 5.0);
            assert_eq!(c.phase, Phase::Holding);
        }
        c.advance(&cfg, &lost, &state_at(PRE), &PRE, 5.0);
        assert_eq!(c.outcome, Some(EndReason::Dropped));
        assert_eq!(c.phase, Phase::Opening);
    }

    #[test]
    fn five_seconds_of_holding_is_a_success() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.advance(&cfg, &touching(5.0), &state_at(PRE), &PRE, 5.0);
        let mut ticks = 0;
        while c.outcome.is_none() {
            c.advance(&cfg, &touching(5.0), &state_at(PRE), &PRE, 5.0);
            ticks += 1;
        }
        assert_eq!(c.outcome, Some(EndReason::Held));
        assert_eq!(ticks, 150);
    }

    #[test]
    fn a_nan_never_reaches_a_motor() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.advance(&cfg, &touching(5.0), &state_at(PRE), &PRE, 5.0);
        let cmd = c.commands(&cfg, &touching(f64::NAN), 5.0, &PRE);
        assert!(cmd.joints.iter().all(|m| *m == JointMode::HOLD));
        c.advance(&cfg, &touching(f64::NAN), &state_at(PRE), &PRE, 5.0);
        assert_eq!(c.outcome, Some(EndReason::Fault));
        assert_eq!(clamp_force(f64::INFINITY, 20.0), 0.0);
        assert_eq!(clamp_force(50.0, 20.0), 20.0);
    }

    #[test]
    fn velocities_are_clamped() {
        let cfg = ControllerConfig::thesis_simulation();
        let mut c = GraspController::default();
        c.start();
        c.advance(&cfg, &touching(0.0), &state_at(PRE), &PRE, 5.0);
        let cmd = c.commands(&cfg, &touching(0.0), 1e6, &PRE);
        assert_eq!(cmd.joints[joint::F1_DISTAL], JointMode::Velocity { velocity_rad_s: 1.4, acceleration_rad_s2: None });
    }
}
