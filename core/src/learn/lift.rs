//! The learner itself: algorithm 1 (outer update with assumptions), algorithm 2 (LIFT) and
//! the baselines, with sparse eligibility traces.

use super::policy::{TieBreak, epsilon_greedy};
use super::table::{QTable, SparseTraces, Traces};
use super::{Algorithm, LearnerConfig, TraceCut};
use rand::Rng;

/// Reward of a failed episode for the outer loop (eq. 5-4).
pub const OUTER_FAILURE_REWARD: f64 = -10.0;
/// Reward of the failing tick for the inner loop (eq. 5-8).
pub const INNER_FAILURE_REWARD: f64 = -1000.0;

/// The inner loop's reward for one tick of the hold (eq. 5-8) in its two halves, force and
/// disturbance: `0.5·(1 − a/(a_n − 1))` and `0.5·(1 − f̃/(f̃_n − 1))`, with `action_fraction`
/// = `a/(a_n − 1)` (fractional for a continuous force) and `fd` the disturbance's bin of
/// `bins`. Their sum is the reward while the object is held; a loss earns
/// [`INNER_FAILURE_REWARD`] instead.
pub fn inner_reward_parts(action_fraction: f64, fd: usize, bins: usize) -> (f64, f64) {
    (0.5 * (1.0 - action_fraction), 0.5 * (1.0 - fd as f64 / (bins - 1).max(1) as f64))
}

/// What the learner accumulated over one episode: the metrics of docs/design.md §8.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeLearning {
    /// Discretised outer state (flat index).
    pub outer_state: usize,
    /// Initial action `a0` (for flat Q(λ): the first tick's action).
    pub initial_action: usize,
    /// Outer reward `r0` (eq. 5-4).
    pub r0: f64,
    /// Return `J = Σ r_k`.
    pub j: f64,
    /// `J_force = Σ 0.5·(1 − a_k/(a_n − 1))`, 0 on the failing tick.
    pub j_force: f64,
    /// `J_disturbance = Σ 0.5·(1 − f̃_k/(f̃_n − 1))`, 0 on the failing tick.
    pub j_disturbance: f64,
    /// Inner transitions learned.
    pub ticks: usize,
}

/// The pending transition: state and action of the previous tick.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct Pending {
    state: usize,
    action: usize,
    greedy: bool,
}

/// A LIFT learner (or one of its baselines) for one roll-out. It serialises whole (tables
/// sparsely, rates, greedy probabilities, the episode in progress), so it can be saved and
/// picked up again.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct GraspLearner {
    config: LearnerConfig,
    q0: QTable,
    q: QTable,
    traces: SparseTraces,
    alpha0: f64,
    alpha: f64,
    epsilon0: f64,
    epsilon: f64,
    feature_bins: Vec<usize>,
    range: (usize, usize),
    pending: Option<Pending>,
    episode: EpisodeLearning,
    /// The CMA-ES outer loop of `LiftCmaEs`.
    #[serde(default)]
    cmaes: Option<super::CmaEs>,
    /// Distance of the current CMA-ES candidate outside the action range.
    #[serde(default)]
    cmaes_overshoot: f64,
}

impl GraspLearner {
    /// A fresh learner with tables at their initial values.
    pub fn new(config: LearnerConfig) -> Self {
        let n0 = config.n_outer_states();
        let q0 = QTable::new(n0, config.ranges.actions.n, config.settings.q0_init);
        let q = QTable::new(n0 * config.ranges.grasp_force.bins * config.ranges.disturbance.bins, config.ranges.actions.n, config.settings.q_init);
        Self {
            alpha0: config.settings.alpha0,
            alpha: config.settings.alpha,
            epsilon0: config.settings.epsilon0,
            epsilon: config.settings.epsilon,
            q0,
            q,
            traces: SparseTraces::default(),
            feature_bins: Vec::new(),
            range: (0, config.ranges.actions.n - 1),
            pending: None,
            episode: EpisodeLearning::default(),
            // Weights of `a0 = w0 + Σ wᵢ·xᵢ` (action index units, features scaled to
            // [−1, 1]): start at the middle action, a quarter of the range per step.
            cmaes: (config.settings.algorithm == Algorithm::LiftCmaEs).then(|| {
                let mut mean = vec![0.0; config.ranges.features.len() + 1];
                mean[0] = (config.ranges.actions.n - 1) as f64 / 2.0;
                super::CmaEs::new(mean, (config.ranges.actions.n - 1) as f64 / 4.0)
            }),
            cmaes_overshoot: 0.0,
            config,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// The outer table.
    pub fn outer_table(&self) -> &QTable {
        &self.q0
    }

    /// The inner table.
    pub fn inner_table(&self) -> &QTable {
        &self.q
    }

    /// Current (ε0, ε, α0, α).
    pub fn schedule(&self) -> (f64, f64, f64, f64) {
        (self.epsilon0, self.epsilon, self.alpha0, self.alpha)
    }

    /// The actions the inner loop may take this episode, inclusive.
    pub fn allowed_range(&self) -> (usize, usize) {
        self.range
    }

    fn outer_index(&self, bins: &[usize]) -> usize {
        bins.iter().zip(&self.config.ranges.features).fold(0, |acc, (&b, f)| acc * f.bins.bins + b)
    }

    fn inner_state(&self, grasp_force_n: f64, disturbance_n: f64) -> (usize, usize) {
        let f = self.config.ranges.grasp_force.bin(grasp_force_n);
        let fd = self.config.ranges.disturbance.bin(disturbance_n);
        let s = (self.episode.outer_state * self.config.ranges.grasp_force.bins + f) * self.config.ranges.disturbance.bins + fd;
        (s, fd)
    }

    /// Starts an episode from the visual features (same order as the configured features).
    /// Returns the initial action `a0` for LIFT and its variant, `None` for flat Q(λ), whose
    /// first force comes from the first tick.
    pub fn begin_episode(&mut self, features: &[f64], rng: &mut impl Rng) -> Option<usize> {
        self.traces.clear();
        self.pending = None;
        self.feature_bins = features.iter().zip(&self.config.ranges.features).map(|(&x, f)| f.bins.bin(x)).collect();
        self.episode = EpisodeLearning { outer_state: self.outer_index(&self.feature_bins), ..Default::default() };
        let n = self.config.ranges.actions.n;
        match self.config.settings.algorithm {
            // (A learner is never built for the Romano controller; if one is, it acts flat.)
            Algorithm::FlatQLambda | Algorithm::Romano => {
                self.range = (0, n - 1);
                None
            }
            Algorithm::Lift | Algorithm::LiftNoAssumptions => {
                let row = self.q0.row(self.episode.outer_state);
                let (a0, _) = epsilon_greedy(row, 0, n - 1, self.epsilon0, TieBreak::Middle, rng);
                self.episode.initial_action = a0;
                self.range = (a0, (a0 + self.config.settings.n_adapt).min(n - 1));
                Some(a0)
            }
            Algorithm::LiftCmaEs => {
                let x: Vec<f64> = features
                    .iter()
                    .zip(&self.config.ranges.features)
                    .map(|(&f, fb)| (2.0 * (f - fb.bins.min) / (fb.bins.max - fb.bins.min) - 1.0).clamp(-1.0, 1.0))
                    .map(|v| if v.is_finite() { v } else { 0.0 })
                    .collect();
                let es = self.cmaes.get_or_insert_with(|| super::CmaEs::new(vec![(n - 1) as f64 / 2.0; x.len() + 1], (n - 1) as f64 / 4.0));
                let w = es.ask(rng);
                let a = w[0] + w[1..].iter().zip(&x).map(|(wi, xi)| wi * xi).sum::<f64>();
                let a0 = if a.is_finite() { a.round().clamp(0.0, (n - 1) as f64) as usize } else { (n - 1) / 2 };
                // How far the candidate asked outside the action range: penalised in its
                // fitness, so the search stays where actions differ.
                self.cmaes_overshoot = if a.is_finite() { (a - a.clamp(0.0, (n - 1) as f64)).abs() } else { 0.0 };
                self.episode.initial_action = a0;
                self.range = (a0, (a0 + self.config.settings.n_adapt).min(n - 1));
                Some(a0)
            }
        }
    }

    /// Replaces the outer loop's pick of this episode with `a0` (an outside agent chooses the
    /// initial force; the inner loop then adapts within `a0..=a0 + n_adapt` and learns as
    /// usual). Call it after [`GraspLearner::begin_episode`] and before the first inner step;
    /// `a0` beyond the action range is clamped.
    pub fn choose_initial(&mut self, a0: usize) {
        let n = self.config.ranges.actions.n;
        let a0 = a0.min(n - 1);
        self.episode.initial_action = a0;
        self.range = match self.config.settings.algorithm {
            Algorithm::FlatQLambda | Algorithm::Romano => (0, n - 1),
            _ => (a0, (a0 + self.config.settings.n_adapt).min(n - 1)),
        };
    }

    /// Per-tick reward for having taken `action` and then observed disturbance bin `fd`.
    fn tick_reward(&self, action: usize, fd: usize) -> (f64, f64) {
        inner_reward_parts(self.config.ranges.actions.fraction(action), fd, self.config.ranges.disturbance.bins)
    }

    /// One Q(λ) backup of the pending transition into `next` (`None` = terminal) with `reward`.
    fn backup(&mut self, reward: f64, next: Option<usize>) {
        let Some(p) = self.pending.take() else { return };
        let (lo, hi) = self.range;
        let target = next.map_or(0.0, |s| self.q.max_in(s, lo..=hi));
        let delta = reward + self.config.settings.gamma * target - self.q.get(p.state, p.action);
        self.traces.accumulate(self.q.index(p.state, p.action));
        self.traces.update_and_decay(&mut self.q, self.alpha * delta, self.config.settings.gamma * self.config.settings.lambda);
        self.episode.ticks += 1;
    }

    /// One holding tick: learns from the previous tick's action given what the hand feels now,
    /// then picks this tick's action. Returns the action index.
    pub fn step(&mut self, grasp_force_n: f64, disturbance_n: f64, rng: &mut impl Rng) -> usize {
        let (s, fd) = self.inner_state(grasp_force_n, disturbance_n);
        if let Some(p) = self.pending {
            let (rf, rd) = self.tick_reward(p.action, fd);
            self.episode.j += rf + rd;
            self.episode.j_force += rf;
            self.episode.j_disturbance += rd;
            self.backup(rf + rd, Some(s));
        }
        let (lo, hi) = self.range;
        let (a, greedy) = epsilon_greedy(self.q.row(s), lo, hi, self.epsilon, self.config.settings.inner_ties.tie_break(), rng);
        // Watkins's Q(λ): an exploratory action starts a fresh trace. The backup just made
        // (of the previous pair, into this state) used the traces as they were; the next
        // backup, of this exploratory pair, must not reach the pairs before it.
        if self.config.settings.trace_cut == TraceCut::Watkins && !greedy {
            self.traces.clear();
        }
        if self.episode.ticks == 0 && self.pending.is_none() && self.config.settings.algorithm == Algorithm::FlatQLambda {
            self.episode.initial_action = a;
        }
        self.pending = Some(Pending { state: s, action: a, greedy });
        a
    }

    /// Ends the episode: the terminal inner backup, the outer update (algorithm 1 or the
    /// plain bandit update), then the per-episode decays of ε and α. Returns the metrics.
    /// `damaged` (the food was bruised) costs a held episode the configured
    /// `damage_penalty` in both rewards.
    pub fn finish_episode(&mut self, success: bool, damaged: bool, disturbance_n: f64) -> EpisodeLearning {
        let fd = self.config.ranges.disturbance.bin(disturbance_n);
        let penalty = if success && damaged { self.config.settings.damage_penalty } else { 0.0 };
        let reward = match (success, self.pending) {
            (true, Some(p)) => {
                let (rf, rd) = self.tick_reward(p.action, fd);
                self.episode.j_force += rf;
                self.episode.j_disturbance += rd;
                rf + rd - penalty
            }
            _ => INNER_FAILURE_REWARD,
        };
        if self.pending.is_some() {
            self.episode.j += reward;
            self.backup(reward, None);
        }
        let a0 = self.episode.initial_action;
        let n = self.config.ranges.actions.n;
        // A bruise at force a0 is a bruise at any higher force too, so the dominance update
        // carries the penalty to every a ≥ a0 it touches.
        let r0 = |a: usize| if success { 1.0 - 0.5 * a as f64 / (n - 1) as f64 - penalty } else { OUTER_FAILURE_REWARD };
        self.episode.r0 = r0(a0);
        match self.config.settings.algorithm {
            Algorithm::Lift => self.update_outer_with_assumptions(success, a0, r0),
            Algorithm::LiftNoAssumptions => {
                let s0 = self.episode.outer_state;
                let q = self.q0.get(s0, a0);
                self.q0.set(s0, a0, q + self.alpha0 * (r0(a0) - q));
            }
            Algorithm::LiftCmaEs => {
                let overshoot = self.cmaes_overshoot;
                if let Some(es) = self.cmaes.as_mut() {
                    es.tell(r0(a0) - overshoot);
                }
            }
            Algorithm::FlatQLambda | Algorithm::Romano => {}
        }
        self.decay();
        self.traces.clear();
        std::mem::take(&mut self.episode)
    }

    /// Ends an episode that could not be judged (the object was never reached, or vision
    /// failed): nothing is learned and no schedule advances.
    pub fn abort_episode(&mut self) -> EpisodeLearning {
        self.traces.clear();
        self.pending = None;
        if let Some(es) = self.cmaes.as_mut() {
            es.retract();
        }
        std::mem::take(&mut self.episode)
    }

    /// Algorithm 1: on failure every feature vector ≥ the observed one (componentwise) and
    /// every `a ≤ a0`; on success every vector ≤ and every `a ≥ a0`.
    fn update_outer_with_assumptions(&mut self, success: bool, a0: usize, r0: impl Fn(usize) -> f64) {
        let dims: Vec<(usize, usize)> =
            self.feature_bins.iter().zip(&self.config.ranges.features).map(|(&b, f)| if success { (0, b) } else { (b, f.bins.bins - 1) }).collect();
        let actions = if success { a0..=self.config.ranges.actions.n - 1 } else { 0..=a0 };
        let mut cursor: Vec<usize> = dims.iter().map(|d| d.0).collect();
        loop {
            let s0 = self.outer_index(&cursor);
            for a in actions.clone() {
                let q = self.q0.get(s0, a);
                self.q0.set(s0, a, q + self.alpha0 * (r0(a) - q));
            }
            // Odometer over the box of feature vectors.
            let mut d = dims.len();
            loop {
                if d == 0 {
                    return;
                }
                d -= 1;
                if cursor[d] < dims[d].1 {
                    cursor[d] += 1;
                    break;
                }
                cursor[d] = dims[d].0;
            }
        }
    }

    fn decay(&mut self) {
        let c = &self.config;
        self.epsilon0 = 1.0 - c.settings.c_epsilon * (1.0 - self.epsilon0);
        self.epsilon = 1.0 - c.settings.c_epsilon * (1.0 - self.epsilon);
        self.alpha0 *= c.settings.c_alpha;
        self.alpha *= c.settings.c_alpha;
    }
}

#[cfg(test)]
mod tests {
    /// Watkins's cut comes on the tick the exploratory action is taken, not one tick later:
    /// the backup of an exploratory pair reaches that pair alone, not the greedy pairs before it.
    #[test]
    fn watkins_cuts_the_traces_when_the_exploratory_action_is_taken() {
        use rand::SeedableRng;
        let mut config = LearnerConfig::thesis_simulation(Algorithm::Lift);
        config.settings.trace_cut = TraceCut::Watkins;
        let mut l = GraspLearner::new(config);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        l.begin_episode(&[120.0, 60.0], &mut rng).unwrap();
        // One best action in each state these ticks visit, so an exploring pick is below it.
        let (lo, hi) = l.range;
        let ticks = [(5.0, 0.2), (6.0, 0.3), (7.0, 0.4)];
        for (f, d) in ticks {
            let (s, _) = l.inner_state(f, d);
            for a in lo..=hi {
                l.q.set(s, a, if a == hi { 5.0 } else { 0.0 });
            }
        }
        // Greedy, then exploratory, then greedy: ε is the probability of the greedy pick.
        for ((f, d), epsilon) in ticks.into_iter().zip([1.0, 0.0, 1.0]) {
            l.epsilon = epsilon;
            l.step(f, d, &mut rng);
        }
        // The third tick backed up the exploratory pair with the trace cut when it was picked:
        // only that pair's trace is left (a late cut backs it up with the greedy pair's trace
        // still on, then clears everything).
        assert_eq!(l.traces.len(), 1, "the exploratory pair's backup did not start from a fresh trace");
    }

    #[test]
    fn the_cmaes_outer_loop_picks_from_its_candidates_and_survives_a_save() {
        use rand::SeedableRng;
        let mut config = LearnerConfig::thesis_simulation(Algorithm::LiftCmaEs);
        config.settings.n_adapt = 2;
        let mut a = GraspLearner::new(config);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let mut seen = std::collections::BTreeSet::new();
        for e in 0..30 {
            let a0 = a.begin_episode(&[110.0 + e as f64, 50.0], &mut rng).expect("an initial action");
            assert!(a0 < 20);
            seen.insert(a0);
            a.step(5.0, 0.2, &mut rng);
            if e % 5 == 4 {
                a.abort_episode();
            } else {
                a.finish_episode(a0 >= 4, false, 0.1);
            }
        }
        assert!(seen.len() > 3, "the candidates explore: {seen:?}");
        let text = serde_json::to_string(&a).unwrap();
        let mut b: GraspLearner = serde_json::from_str(&text).unwrap();
        let (mut ra, mut rb) = (rng.clone(), rng);
        assert_eq!(a.begin_episode(&[130.0, 60.0], &mut ra), b.begin_episode(&[130.0, 60.0], &mut rb));
    }

    #[test]
    fn a_saved_learner_picks_up_where_it_left_off() {
        use rand::SeedableRng;
        let mut a = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for e in 0..5 {
            a.begin_episode(&[120.0 + e as f64, 50.0], &mut rng);
            for k in 0..20 {
                a.step(4.0 + f64::from(k % 5), f64::from(k % 3), &mut rng);
            }
            a.finish_episode(e % 2 == 0, false, 0.5);
        }
        let text = serde_json::to_string(&a).unwrap();
        assert!(text.len() < 200_000, "sparse tables: {} bytes", text.len());
        let mut b: GraspLearner = serde_json::from_str(&text).unwrap();
        let (mut ra, mut rb) = (rng.clone(), rng);
        assert_eq!(a.begin_episode(&[130.0, 60.0], &mut ra), b.begin_episode(&[130.0, 60.0], &mut rb));
        for k in 0..30 {
            assert_eq!(a.step(5.0 + f64::from(k % 4), 0.3, &mut ra), b.step(5.0 + f64::from(k % 4), 0.3, &mut rb));
        }
        assert_eq!(a.finish_episode(true, false, 0.1), b.finish_episode(true, false, 0.1));
    }

    use super::*;
    use crate::learn::{Discretiser, FeatureBins};
    use rand::SeedableRng;

    fn small(algorithm: Algorithm) -> LearnerConfig {
        let mut c = LearnerConfig::thesis_simulation(algorithm);
        c.ranges.features = vec![
            FeatureBins { name: "l_a".into(), bins: Discretiser { min: 0.0, max: 3.0, bins: 3 } },
            FeatureBins { name: "w_a".into(), bins: Discretiser { min: 0.0, max: 3.0, bins: 3 } },
        ];
        c.ranges.actions.n = 5;
        c
    }

    fn changed(before: &QTable, after: &QTable) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for s in 0..before.n_states() {
            for a in 0..before.n_actions() {
                if before.get(s, a) != after.get(s, a) {
                    out.push((s, a));
                }
            }
        }
        out
    }

    /// The one tie rule (docs/design.md §6): with untouched tables every greedy pick is the
    /// middle of the tied set. Flat Q(λ)'s first tick, its initial force, is the middle of the
    /// whole range (15 N of 1.5–30 N), as LIFT's outer pick; LIFT's first inner tick is the
    /// middle of its adaptation range `a0..=a0 + n_adapt`.
    #[test]
    fn the_first_inner_action_of_an_untried_state_is_the_middle_of_the_tied_set() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut flat = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::FlatQLambda));
        flat.epsilon = 1.0;
        assert_eq!(flat.begin_episode(&[120.0, 60.0], &mut rng), None);
        let a = flat.step(0.0, 0.0, &mut rng);
        assert_eq!(a, 9, "tied over 0..=19: the middle is tied[(20 − 1)/2]");
        assert_eq!(flat.config.ranges.actions.force_n(a), 15.0);
        assert_eq!(flat.finish_episode(false, false, 0.0).initial_action, 9);
        let mut lift = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        lift.epsilon0 = 1.0;
        lift.epsilon = 1.0;
        let a0 = lift.begin_episode(&[120.0, 60.0], &mut rng).unwrap();
        assert_eq!(a0, 9);
        assert_eq!(lift.step(0.0, 0.0, &mut rng), a0 + 1, "tied over a0..=a0 + 2");
        // The ablation: a first-maximum argmax keeps the lowest tied force.
        let mut c = LearnerConfig::thesis_simulation(Algorithm::FlatQLambda);
        c.settings.inner_ties = super::super::InnerTies::Lowest;
        let mut lowest = GraspLearner::new(c);
        lowest.epsilon = 1.0;
        lowest.begin_episode(&[120.0, 60.0], &mut rng);
        assert_eq!(lowest.step(0.0, 0.0, &mut rng), 0);
        // The scenes' default is the thesis's rule.
        assert_eq!(super::super::InnerTies::default(), super::super::InnerTies::Middle);
    }

    #[test]
    fn algorithm_one_updates_the_dominated_set_on_failure() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut l = GraspLearner::new(small(Algorithm::Lift));
        l.epsilon0 = 1.0;
        let a0 = l.begin_episode(&[1.5, 0.5], &mut rng).unwrap(); // bins (1, 0)
        assert_eq!(a0, 2, "middle of five tied actions");
        let before = l.q0.clone();
        l.finish_episode(false, false, 0.0);
        let mut expected = Vec::new();
        for x1 in 1..3 {
            for x2 in 0..3 {
                for a in 0..=2 {
                    expected.push((x1 * 3 + x2, a));
                }
            }
        }
        assert_eq!(changed(&before, &l.q0), expected);
        // Moved toward −10 with α0 = 0.4.
        assert!((l.q0.get(3, 0) - (1.0 + 0.4 * (-10.0 - 1.0))).abs() < 1e-12);
    }

    #[test]
    fn algorithm_one_updates_the_dominating_set_on_success() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut l = GraspLearner::new(small(Algorithm::Lift));
        l.epsilon0 = 1.0;
        l.begin_episode(&[1.5, 2.5], &mut rng).unwrap(); // bins (1, 2), a0 = 2
        let before = l.q0.clone();
        l.finish_episode(true, false, 0.0);
        let mut expected = Vec::new();
        for x1 in 0..=1 {
            for x2 in 0..=2 {
                for a in 2..5 {
                    expected.push((x1 * 3 + x2, a));
                }
            }
        }
        assert_eq!(changed(&before, &l.q0), expected);
        // Each entry moves toward its own action's reward 1 − 0.5·a/(a_n − 1).
        let target = 1.0 - 0.5 * 4.0 / 4.0;
        assert!((l.q0.get(0, 4) - (1.0 + 0.4 * (target - 1.0))).abs() < 1e-12);
    }

    #[test]
    fn a_damaged_success_costs_the_configured_penalty_and_an_undamaged_one_nothing() {
        let run = |penalty: f64, damaged: bool| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
            let mut c = small(Algorithm::Lift);
            c.settings.damage_penalty = penalty;
            let mut l = GraspLearner::new(c);
            l.epsilon0 = 1.0;
            l.begin_episode(&[1.5, 2.5], &mut rng).unwrap(); // a0 = 2
            let m = l.finish_episode(true, damaged, 0.0);
            (m.r0, l.q0.get(0, 4))
        };
        let (r0, q) = run(0.0, true);
        assert!((r0 - (1.0 - 0.5 * 2.0 / 4.0)).abs() < 1e-12, "penalty off: the thesis's reward");
        let (r0_p, q_p) = run(3.0, true);
        assert!((r0_p - (r0 - 3.0)).abs() < 1e-12);
        // The dominance update carries it to the higher forces: a = 4 moves toward 0.5 − 3.
        assert!((q_p - (1.0 + 0.4 * (0.5 - 3.0 - 1.0))).abs() < 1e-12 && q_p < q);
        assert_eq!(run(3.0, false), run(0.0, false));
    }

    #[test]
    fn without_assumptions_only_the_visited_entry_moves() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut l = GraspLearner::new(small(Algorithm::LiftNoAssumptions));
        l.epsilon0 = 1.0;
        l.begin_episode(&[1.5, 2.5], &mut rng).unwrap();
        let before = l.q0.clone();
        l.finish_episode(false, false, 0.0);
        assert_eq!(changed(&before, &l.q0), vec![(5, 2)]);
    }

    #[test]
    fn inner_actions_stay_in_the_adaptation_range() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut l = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        l.epsilon = 0.0; // always explore
        let a0 = l.begin_episode(&[120.0, 50.0], &mut rng).unwrap();
        for _ in 0..200 {
            let a = l.step(10.0, 1.0, &mut rng);
            assert!(a >= a0 && a <= a0 + 2);
        }
    }

    #[test]
    fn flat_q_lambda_uses_the_whole_range_and_no_outer_table() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut l = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::FlatQLambda));
        assert_eq!(l.begin_episode(&[120.0, 50.0], &mut rng), None);
        let mut seen = [false; 20];
        for _ in 0..2000 {
            seen[l.step(5.0, 0.0, &mut rng)] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let before = l.q0.clone();
        l.finish_episode(false, false, 0.0);
        assert_eq!(before, l.q0);
    }

    #[test]
    fn failure_reward_reaches_the_last_state_action() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut l = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        l.begin_episode(&[120.0, 50.0], &mut rng);
        let a = l.step(3.0, 0.0, &mut rng);
        let (s, _) = l.inner_state(3.0, 0.0);
        let m = l.finish_episode(false, false, 0.0);
        // δ = −1000 + γ·0 − 1; Q ← 1 + α·δ with α = 0.1.
        assert!((l.q.get(s, a) - (1.0 + 0.1 * (-1001.0))).abs() < 1e-9);
        assert_eq!(m.j, -1000.0);
        assert_eq!(m.j_force, 0.0);
        assert_eq!(m.r0, OUTER_FAILURE_REWARD);
    }

    #[test]
    fn schedules_decay_once_per_episode() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut l = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        l.begin_episode(&[120.0, 50.0], &mut rng);
        l.step(3.0, 0.0, &mut rng);
        l.finish_episode(true, false, 0.0);
        let (e0, e, a0, a) = l.schedule();
        assert!((e0 - (1.0 - 0.99 * 0.1)).abs() < 1e-12);
        assert!((e - (1.0 - 0.99 * 0.1)).abs() < 1e-12);
        assert!((a0 - 0.4 * 0.99).abs() < 1e-12 && (a - 0.1 * 0.99).abs() < 1e-12);
    }

    #[test]
    fn success_rewards_follow_eq_5_8() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let mut l = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
        l.epsilon = 1.0;
        l.begin_episode(&[120.0, 50.0], &mut rng);
        let a1 = l.step(9.0, 0.0, &mut rng);
        let a2 = l.step(9.0, 6.5, &mut rng); // f̃ bin 2
        let m = l.finish_episode(true, false, 0.0);
        let r1 = 1.0 - 0.5 * (a1 as f64 / 19.0 + 2.0 / 9.0);
        let r2 = 1.0 - 0.5 * (a2 as f64 / 19.0);
        assert!((m.j - (r1 + r2)).abs() < 1e-12);
        assert!((m.j - (m.j_force + m.j_disturbance)).abs() < 1e-12);
        assert_eq!(m.ticks, 2);
    }
}
