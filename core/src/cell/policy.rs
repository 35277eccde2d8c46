//! What chooses the desired grasp force: a learner, a constant, or Romano's slip controller.

use crate::learn::GraspLearner;
use bevy_ecs::prelude::*;

/// What chooses the desired grasp force (one per food type of the feed).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum ForcePolicy {
    /// A learner (LIFT or a baseline).
    Learn(Box<GraspLearner>),
    /// A constant force (min-force bisection, hand-tuned baselines).
    Fixed {
        /// The force, N.
        force_n: f64,
    },
    /// A Romano-style slip controller.
    Romano(RomanoController),
}

/// A Romano-style grasp force controller (Romano et al. 2011): no learning;
/// it starts each episode at `start_n` and multiplies the desired force by `k_slip` on every
/// tick the FA-I signal exceeds `slip_fraction` of the grip force (slip), up to `max_n`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RomanoController {
    /// Force at the start of each episode, N.
    pub start_n: f64,
    /// Factor the force is raised by on slip (KSLIP).
    pub k_slip: f64,
    /// Slip when F̃ exceeds this fraction of the grip force.
    pub slip_fraction: f64,
    /// Largest force, N.
    pub max_n: f64,
    /// The current desired force, N.
    pub force_n: f64,
}

impl RomanoController {
    /// KSLIP of the PR2 reimplementations (Romano et al. 2011).
    pub const K_SLIP: f64 = 1.08;
    /// The slip fraction of the PR2 reimplementations.
    pub const SLIP_FRACTION: f64 = 0.01;

    /// Starting at the middle action of `actions` (where the learners' outer loop starts).
    /// The PR2 controllers start low and raise the grip on slip while the object is still on
    /// its support; here the object is lifted once the grip has settled, and a grip raised by
    /// 8 % per 30 Hz tick cannot catch a head that is already falling (from the lowest force
    /// the controller held none, measured), so it starts where the learners do.
    pub fn for_actions(actions: &crate::learn::ActionSpace) -> Self {
        let start = actions.force_n(actions.middle());
        Self { start_n: start, k_slip: Self::K_SLIP, slip_fraction: Self::SLIP_FRACTION, max_n: actions.max_n, force_n: start }
    }

    /// One holding tick.
    pub fn step(&mut self, grasp_force_n: f64, disturbance_n: f64) -> f64 {
        if grasp_force_n > 0.0 && disturbance_n > self.slip_fraction * grasp_force_n {
            self.force_n = (self.force_n * self.k_slip).min(self.max_n);
        }
        self.force_n
    }
}

/// The learner entity's component: one policy per food type of the feed, so a mixed cell
/// keeps one pair of value functions per type.
#[derive(Component, Debug, Clone)]
pub struct Learner(pub Vec<ForcePolicy>);

impl Learner {
    /// The policy of food type `index`.
    pub fn policy_mut(&mut self, index: usize) -> Option<&mut ForcePolicy> {
        let n = self.0.len();
        self.0.get_mut(index.min(n.saturating_sub(1)))
    }
}
