//! LIFT, the learner (docs/design.md §6, thesis chapter 5), and the thesis's two baselines.
//!
//! Two tabular value functions: the outer `Q0(s0, a0)` picks an initial desired grasp force
//! from discretised visual features once per episode (a bandit, updated with algorithm 1's
//! "assumptions"); the inner `Q(s, a)` re-picks the force every control tick from a small
//! range above it, with Q(λ) over `s = [s0, f, f̃]` (algorithm 2). Baselines: flat Q(λ) (no
//! outer loop, any force every tick) and LIFT without the assumptions (the outer table updates
//! only the visited entry).

mod cmaes;
mod lift;
mod policy;
mod space;
mod table;

pub use cmaes::CmaEs;
pub use lift::{EpisodeLearning, GraspLearner, INNER_FAILURE_REWARD, OUTER_FAILURE_REWARD, inner_reward_parts};
pub use policy::{TieBreak, epsilon_greedy, greedy};
pub use space::{ActionSpace, Discretiser};
pub use table::{DenseTraces, QTable, SparseTraces, Traces};

use crate::error::Issues;
use serde::{Deserialize, Serialize};

/// Which learning algorithm drives the desired grasp force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Algorithm {
    /// LIFT: outer Q-learning with algorithm 1's assumptions + inner Q(λ).
    Lift,
    /// Flat Q(λ): one table over visual + tactile state, any force every tick.
    FlatQLambda,
    /// LIFT whose outer loop updates only the visited `(s0, a0)`.
    LiftNoAssumptions,
    /// LIFT with a CMA-ES outer loop (thesis future work): the initial force is a linear
    /// function of the visual features whose weights CMA-ES tunes, one candidate per episode
    /// (fitness r0); the inner Q(λ) is LIFT's.
    LiftCmaEs,
    /// Not a learner: a Romano-style hand-tuned controller (Romano et al. 2011) — start at the
    /// middle action, raise the force by `KSLIP` whenever the FA-I signal says the object slips.
    Romano,
}

impl Algorithm {
    /// Every algorithm, the thesis's three first.
    pub const ALL: [Algorithm; 5] = [Algorithm::Lift, Algorithm::FlatQLambda, Algorithm::LiftNoAssumptions, Algorithm::LiftCmaEs, Algorithm::Romano];

    /// True for the learners (the rest are fixed controllers).
    pub fn learns(self) -> bool {
        self != Algorithm::Romano
    }

    /// The name used on the command line and in result files.
    pub fn cli_name(self) -> &'static str {
        match self {
            Algorithm::Lift => "lift",
            Algorithm::FlatQLambda => "flat-qlambda",
            Algorithm::LiftNoAssumptions => "lift-no-assumptions",
            Algorithm::LiftCmaEs => "lift-cmaes",
            Algorithm::Romano => "romano",
        }
    }

    /// Parses a command-line name.
    pub fn from_cli_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.cli_name() == name)
    }
}

/// Whether traces are cut after an exploratory action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TraceCut {
    /// Never cut (what the thesis does, docs/design.md §6).
    #[default]
    Never,
    /// Watkins's Q(λ): zero every trace after a non-greedy action.
    Watkins,
}

/// Which of the tied greedy actions the inner loop takes. The default is the thesis's one
/// rule, the middle of the tied set, as in the outer loop (docs/design.md §6 "One tie rule"):
/// flat Q(λ)'s first tick is its initial force, which the thesis starts halfway up the range.
/// The others are ablations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum InnerTies {
    /// The middle of the tied set, `tied[(len − 1)/2]`, as the outer loop (thesis 5-3).
    #[default]
    Middle,
    /// The lowest tied force: what a first-maximum argmax returns (an ablation: flat Q(λ)
    /// then starts every untried state at the bottom of the force range).
    Lowest,
    /// Uniformly at random among the tied actions (an ablation).
    Random,
}

impl InnerTies {
    /// The policy's tie-break.
    pub fn tie_break(self) -> TieBreak {
        match self {
            InnerTies::Lowest => TieBreak::Lowest,
            InnerTies::Random => TieBreak::Random,
            InnerTies::Middle => TieBreak::Middle,
        }
    }
}

/// One visual feature used as outer state, with its discretisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureBins {
    /// Feature name (`l_a`, `w_a`, … in mm, docs/design.md §3).
    pub name: String,
    /// Range and bins, in the feature's unit (mm).
    pub bins: Discretiser,
}

/// The learner's algorithm and parameters (thesis table 7-4), the scene's `learner:`. The
/// discretisation ranges come from each food type ([`LearnerRanges`]), so a mixed cell learns one pair of value functions
/// per type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSettings {
    /// Which algorithm.
    pub algorithm: Algorithm,
    /// Extra actions above the initial one the inner loop may take (`n_adapt`).
    pub n_adapt: usize,
    /// Outer learning rate α0.
    pub alpha0: f64,
    /// Inner learning rate α.
    pub alpha: f64,
    /// Per-episode learning-rate decay `c_α`.
    pub c_alpha: f64,
    /// Outer greedy probability ε0.
    pub epsilon0: f64,
    /// Inner greedy probability ε.
    pub epsilon: f64,
    /// Per-episode decay `c_ε` of `1 − ε`.
    pub c_epsilon: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Trace decay λ.
    pub lambda: f64,
    /// Initial value of every outer entry.
    pub q0_init: f64,
    /// Initial value of every inner entry.
    pub q_init: f64,
    /// Trace cutting after exploration.
    #[serde(default)]
    pub trace_cut: TraceCut,
    /// Which tied action the inner loop takes: `Middle` (default, the thesis's rule),
    /// `Lowest` or `Random`.
    #[serde(default)]
    pub inner_ties: InnerTies,
    /// Reward penalty for a held but damaged object (outer reward and terminal inner reward;
    /// 0 = off, the thesis's rewards).
    #[serde(default)]
    pub damage_penalty: f64,
}

impl LearnerSettings {
    /// The full learner configuration for one food type's ranges.
    pub fn for_food(&self, ranges: &LearnerRanges) -> LearnerConfig {
        LearnerConfig { settings: self.clone(), ranges: ranges.clone() }
    }

    /// Value checks of the scene's `learner:` (field paths start with `learner.`).
    pub fn check(&self, bad: &mut Issues) {
        let l = self;
        for (name, v, lo, hi) in [
            ("learner.alpha0", l.alpha0, 0.0, 1.0),
            ("learner.alpha", l.alpha, 0.0, 1.0),
            ("learner.c_alpha", l.c_alpha, 0.0, 1.0),
            ("learner.epsilon0", l.epsilon0, 0.0, 1.0),
            ("learner.epsilon", l.epsilon, 0.0, 1.0),
            ("learner.c_epsilon", l.c_epsilon, 0.0, 1.0),
            ("learner.gamma", l.gamma, 0.0, 1.0),
            ("learner.lambda", l.lambda, 0.0, 1.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                bad.push(name, format!("must be in [{lo}, {hi}], got {v}"));
            }
        }
        if !(l.damage_penalty.is_finite() && l.damage_penalty >= 0.0) {
            bad.push("learner.damage_penalty", format!("must be ≥ 0 (0 = off), got {}", l.damage_penalty));
        }
        for (name, v) in [("learner.q0_init", l.q0_init), ("learner.q_init", l.q_init)] {
            if let Some(m) = crate::limits::Q_INIT.check(v) {
                bad.push(name, m);
            }
        }
        if let Some(m) = crate::limits::N_ADAPT.check_count(l.n_adapt as u64) {
            bad.push("learner.n_adapt", format!("{m} (it is capped by the food's action count anyway)"));
        }
    }

    /// The thesis's simulation parameters (tables 7-2 to 7-4) for `algorithm`.
    pub fn thesis_simulation(algorithm: Algorithm) -> Self {
        Self {
            algorithm,
            n_adapt: 2,
            alpha0: 0.4,
            alpha: 0.1,
            c_alpha: 0.99,
            epsilon0: 0.9,
            epsilon: 0.9,
            c_epsilon: 0.99,
            gamma: 0.99,
            lambda: 0.5,
            q0_init: 1.0,
            q_init: 1.0,
            trace_cut: TraceCut::Never,
            inner_ties: InnerTies::Middle,
            damage_penalty: 0.0,
        }
    }
}

/// The ranges one food type's learner discretises (thesis tables 7-2 and 7-3): a food type's
/// `learning:`, and the second half of each [`LearnerConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerRanges {
    /// The force actions.
    pub actions: ActionSpace,
    /// The visual features of the outer state, in order.
    pub features: Vec<FeatureBins>,
    /// Discretisation of the grasp force `F_g`, N.
    pub grasp_force: Discretiser,
    /// Discretisation of the force disturbance `F̃_g`, N.
    pub disturbance: Discretiser,
}

impl LearnerRanges {
    /// The thesis's simulated lettuce (tables 7-2 and 7-3): 20 actions over 1.5–30 N, the
    /// length and width of the head in 10 bins each, grasp force and disturbance in 10 bins
    /// over 0–30 N.
    pub fn thesis_lettuce() -> Self {
        Self {
            actions: ActionSpace { n: 20, min_n: 1.5, max_n: 30.0 },
            features: vec![
                FeatureBins { name: "l_a".into(), bins: Discretiser { min: 100.0, max: 150.0, bins: 10 } },
                FeatureBins { name: "w_a".into(), bins: Discretiser { min: 30.0, max: 80.0, bins: 10 } },
            ],
            grasp_force: Discretiser { min: 0.0, max: 30.0, bins: 10 },
            disturbance: Discretiser { min: 0.0, max: 30.0, bins: 10 },
        }
    }
}

/// Every parameter of one food type's learner (thesis tables 7-2 to 7-4): the scene's
/// settings and the type's ranges. Its JSON is one flat object (both halves' fields side by
/// side), as checkpoints and `learner.json` have always written it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "FlatLearnerConfig")]
pub struct LearnerConfig {
    /// The algorithm and its parameters (the scene's `learner:`).
    #[serde(flatten)]
    pub settings: LearnerSettings,
    /// The food type's ranges.
    #[serde(flatten)]
    pub ranges: LearnerRanges,
}

/// [`LearnerConfig`]'s JSON as read: two flattened structs that both deny unknown fields
/// cannot be read by serde directly (each would see the other's fields).
#[derive(Deserialize)]
struct FlatLearnerConfig {
    #[serde(flatten)]
    settings: LearnerSettings,
    actions: ActionSpace,
    features: Vec<FeatureBins>,
    grasp_force: Discretiser,
    disturbance: Discretiser,
}

impl From<FlatLearnerConfig> for LearnerConfig {
    fn from(f: FlatLearnerConfig) -> Self {
        Self {
            settings: f.settings,
            ranges: LearnerRanges { actions: f.actions, features: f.features, grasp_force: f.grasp_force, disturbance: f.disturbance },
        }
    }
}

impl LearnerConfig {
    /// Number of discrete outer states (product of the feature bins).
    pub fn n_outer_states(&self) -> usize {
        self.ranges.features.iter().map(|f| f.bins.bins).product()
    }

    /// Number of entries of the inner table.
    pub fn n_inner_entries(&self) -> usize {
        self.n_outer_states() * self.ranges.grasp_force.bins * self.ranges.disturbance.bins * self.ranges.actions.n
    }

    /// The thesis's simulation parameters (tables 7-2 to 7-4) for `algorithm`, with its
    /// lettuce ranges.
    pub fn thesis_simulation(algorithm: Algorithm) -> Self {
        Self { settings: LearnerSettings::thesis_simulation(algorithm), ranges: LearnerRanges::thesis_lettuce() }
    }
}
