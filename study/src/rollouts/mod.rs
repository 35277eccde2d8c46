//! A study's roll-outs: run in parallel, their checkpoints, the minimal holding force and the
//! metrics of a run.
//!
//! Each roll-out is its own cell (its own world, learner and random stream), so roll-outs run
//! on as many threads as rayon has and the results do not depend on how many that is.
//!
//! * here: [`RunResult`] and the runners ([`RolloutPlan::rollouts`], [`RolloutPlan::range`]), merging
//!   shards ([`merge_runs`]) and seeds ([`pool_seeds`]);
//! * [`checkpoint`]: per-roll-out checkpoints and the run's fingerprint;
//! * [`min_force`]: the minimal holding force and force sweeps;
//! * [`metrics`]: moving averages, windows, force efficiency and `summary.json`.

pub mod checkpoint;
pub mod metrics;
pub mod min_force;
#[doc(hidden)]
pub mod testing;

pub use checkpoint::{Checkpoints, run_fingerprint};
pub use metrics::*;
pub use min_force::*;

use crate::error::StudyError;
use checkpoint::{RecordLog, read_checkpoint, write_checkpoint};
use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, run_cell};
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::{Algorithm, GraspLearner};
use liftcell_core::scene::{FeedType, Scene};
use liftcell_core::schedule::Clock;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;
/// What a run produced (serialisable: a shard of a study is merged from it, losslessly).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RunResult {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Every episode of every roll-out, ordered by roll-out then episode.
    pub records: Vec<EpisodeRecord>,
    /// The first roll-out's index: 0, or where a shard of a study starts
    /// ([`RolloutPlan::range`]); the roll-outs are `first_rollout..first_rollout + rollouts`.
    #[serde(default)]
    pub first_rollout: usize,
    /// Roll-outs.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// Simulated (cell) seconds over all roll-outs.
    pub simulated_s: f64,
    /// Simulated seconds of each roll-out, in order (their sum is `simulated_s`).
    #[serde(default)]
    pub rollout_simulated_s: Vec<f64>,
    /// Draws skipped because vision could not measure the object.
    pub skipped: Vec<liftcell_core::episode::SkippedEpisode>,
    /// Food type names of the feed, in feed order.
    pub food_types: Vec<String>,
    /// Roll-outs a backend fault stopped early, with the reason.
    pub stopped: Vec<(usize, String)>,
    /// Each roll-out's learners at the end (one per food type of the feed).
    pub learners: Vec<Vec<GraspLearner>>,
}

/// What every roll-out of a study runs: `episodes` episodes of one algorithm at one seed, on
/// one backend. Roll-out `r` always uses stream `r` of the seed, so a study split into ranges and
/// merged ([`merge_runs`]) is the study run whole.
#[derive(Clone, Copy)]
pub struct RolloutPlan<'a> {
    /// The scene.
    pub scene: &'a Arc<Scene>,
    /// Its resolved feed.
    pub feed: &'a [FeedType],
    /// The algorithm every food type's learner runs.
    pub algorithm: Algorithm,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// The seed.
    pub seed: u64,
    /// The backend each roll-out's cell is built with.
    pub backend: &'a BackendInstaller,
}

impl RolloutPlan<'_> {
    /// Runs roll-outs `0..rollouts`. `progress(rollout)` is called after every finished
    /// episode.
    pub fn rollouts(&self, rollouts: usize, progress: &(dyn Fn(usize) + Sync)) -> RunResult {
        self.run(0..rollouts, progress, None)
    }

    /// Roll-outs `range` of a study. With checkpoints, after every episode each roll-out's
    /// snapshot is written atomically (temp file + rename) to `checkpoints.dir`; with `resume`
    /// a roll-out continues from its snapshot, so a killed run finishes with the same results
    /// as an uninterrupted one. `progress(rollout)` is called after every finished episode.
    pub fn range(&self, range: std::ops::Range<usize>, progress: &(dyn Fn(usize) + Sync), checkpoints: Option<&Checkpoints>) -> Result<RunResult, StudyError> {
        let Some(checkpoints) = checkpoints else {
            return Ok(self.run(range, progress, None));
        };
        let rollouts = range.end;
        std::fs::create_dir_all(&checkpoints.dir).map_err(|e| StudyError::Io { path: checkpoints.dir.clone(), source: e })?;
        let fingerprint = run_fingerprint(self.scene, self.algorithm, self.seed, self.episodes);
        if checkpoints.resume {
            // Checkpoints of roll-outs this run would not continue: resuming with fewer roll-outs
            // than the stopped run had would leave their results behind as if they belonged.
            let beyond: Vec<usize> = std::fs::read_dir(&checkpoints.dir)
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|e| e.file_name().to_str()?.strip_prefix("rollout-")?.strip_suffix(".json")?.parse::<usize>().ok())
                .filter(|&r| !range.contains(&r))
                .collect();
            if let Some(&max) = beyond.iter().max() {
                return Err(StudyError::Checkpoint(format!(
                    "{} holds checkpoints of {} roll-outs, this run has {rollouts}: resume with --rollouts {}",
                    checkpoints.dir.display(),
                    max + 1,
                    max + 1
                )));
            }
        }
        let mut snaps = Vec::with_capacity(range.len());
        for r in range.clone() {
            let path = checkpoints.dir.join(format!("rollout-{r}.json"));
            snaps.push(if checkpoints.resume { read_checkpoint(&path, &fingerprint, r)? } else { None });
        }
        Ok(self.run(range, progress, Some((checkpoints, &fingerprint, snaps))))
    }
}

impl RunResult {
    /// The first way this run is not one a study writes: roll-outs outside `0..study_rollouts`,
    /// a learner per roll-out missing, records that are not each roll-out's episodes
    /// `0, 1, …` in order (all of them unless the roll-out stopped early), a food index that
    /// is not its food, a number that is not finite, a force below zero. What `merge` checks
    /// of every shard before it trusts one.
    pub fn check(&self, study_rollouts: usize) -> Result<(), String> {
        let range = self.first_rollout..self.first_rollout + self.rollouts;
        if self.rollouts == 0 || range.end > study_rollouts {
            return Err(format!("roll-outs {}..{} are not a part of the study's 0..{study_rollouts}", range.start, range.end));
        }
        if self.learners.len() != self.rollouts {
            return Err(format!("{} learners for {} roll-outs", self.learners.len(), self.rollouts));
        }
        if !(self.simulated_s.is_finite() && self.simulated_s >= 0.0) || self.rollout_simulated_s.iter().any(|t| !(t.is_finite() && *t >= 0.0)) {
            return Err(format!("simulated time {} is not a duration", self.simulated_s));
        }
        // Each roll-out's episodes, counted once: all of them, or as many as it ran before it
        // stopped.
        let mut held = vec![0usize; self.rollouts];
        for rec in self.records.iter().filter(|rec| range.contains(&rec.rollout)) {
            held[rec.rollout - range.start] += 1;
        }
        let expected: Vec<usize> =
            range.clone().zip(&held).map(|(r, &n)| if self.stopped.iter().any(|(s, _)| *s == r) { n.min(self.episodes) } else { self.episodes }).collect();
        // Episodes seen so far per roll-out, and the first roll-out not yet complete.
        let mut next = vec![0usize; self.rollouts];
        let mut open = 0;
        for (i, rec) in self.records.iter().enumerate() {
            let at = |m: String| format!("record {i} (roll-out {}, episode {}): {m}", rec.rollout, rec.episode);
            let Some(k) = range.contains(&rec.rollout).then(|| rec.rollout - range.start) else {
                return Err(at(format!("the roll-out is not in this part's {}..{}", range.start, range.end)));
            };
            while open < self.rollouts && next[open] >= expected[open] {
                open += 1;
            }
            if open < k {
                return Err(at(format!("roll-out {} ends after {} of its {} episodes", range.start + open, next[open], expected[open])));
            }
            if next[k] != rec.episode || rec.episode >= self.episodes {
                return Err(at(format!("out of order: roll-out {} expects episode {} here", rec.rollout, next[k])));
            }
            next[k] += 1;
            if self.food_types.get(rec.food_index) != Some(&rec.food) {
                return Err(at(format!("food index {} is not `{}` in this study's feed {:?}", rec.food_index, rec.food, self.food_types)));
            }
            let numbers = [rec.scale, rec.initial_force_n, rec.mean_force_n, rec.peak_force_n, rec.peak_pressure_kpa, rec.pad_tilt_rad];
            if numbers.iter().chain(&rec.features).chain(rec.min_force_n.iter()).chain(rec.plastic_volume_mm3.iter()).any(|v| !v.is_finite()) {
                return Err(at("a number is not finite".into()));
            }
            if [rec.initial_force_n, rec.mean_force_n, rec.peak_force_n, rec.peak_pressure_kpa].iter().chain(rec.min_force_n.iter()).any(|&v| v < 0.0)
                || rec.scale <= 0.0
            {
                return Err(at("a force, pressure or scale below zero".into()));
            }
        }
        if let Some(k) = (0..self.rollouts).find(|&k| next[k] != expected[k]) {
            return Err(format!("roll-out {} holds {} of its {} episodes", range.start + k, next[k], expected[k]));
        }
        if let Some(s) = self.skipped.iter().find(|s| !range.contains(&s.rollout) || s.episode >= self.episodes) {
            return Err(format!("a skipped episode ({}, {}) is not in this part", s.rollout, s.episode));
        }
        Ok(())
    }

    /// The same study with no roll-outs yet: what merging and pooling fill.
    fn emptied(&self) -> RunResult {
        RunResult {
            records: Vec::new(),
            first_rollout: 0,
            rollouts: 0,
            simulated_s: 0.0,
            rollout_simulated_s: Vec::new(),
            skipped: Vec::new(),
            stopped: Vec::new(),
            learners: Vec::new(),
            ..self.clone()
        }
    }
}

/// Merges the runs of roll-out ranges that together make a whole study, `0..N` with no gap
/// or overlap (same algorithm, seed, episodes and feed), into the study's run: the same
/// records, skips, stops, learners and simulated time, in roll-out order, as if it had run
/// whole.
pub fn merge_runs(mut parts: Vec<RunResult>) -> Result<RunResult, String> {
    parts.sort_by_key(|p| p.first_rollout);
    let first = parts.first().ok_or("nothing to merge")?;
    let mut out = first.emptied();
    for p in &parts {
        let same = (p.algorithm, p.seed, p.episodes, &p.food_types) == (out.algorithm, out.seed, out.episodes, &out.food_types);
        if !same {
            return Err(format!(
                "roll-outs {}..{} are of another study ({} seed {} × {} episodes, feed {:?}; the first is {} seed {} × {} episodes, feed {:?})",
                p.first_rollout,
                p.first_rollout + p.rollouts,
                p.algorithm.cli_name(),
                p.seed,
                p.episodes,
                p.food_types,
                out.algorithm.cli_name(),
                out.seed,
                out.episodes,
                out.food_types
            ));
        }
        let next = out.first_rollout + out.rollouts;
        if p.first_rollout != next {
            return Err(if p.first_rollout < next {
                format!("roll-outs {}..{} overlap roll-outs before {next}", p.first_rollout, p.first_rollout + p.rollouts)
            } else {
                format!("roll-outs {next}..{} are missing (the next part starts at {})", p.first_rollout, p.first_rollout)
            });
        }
        if p.rollout_simulated_s.len() != p.rollouts {
            return Err(format!(
                "roll-outs {}..{}: no per-roll-out simulated time (written by an older liftcell)",
                p.first_rollout,
                p.first_rollout + p.rollouts
            ));
        }
        out.rollouts += p.rollouts;
        out.records.extend(p.records.iter().cloned());
        out.skipped.extend(p.skipped.iter().cloned());
        out.stopped.extend(p.stopped.iter().cloned());
        out.learners.extend(p.learners.iter().cloned());
        out.rollout_simulated_s.extend(p.rollout_simulated_s.iter().copied());
    }
    out.simulated_s = out.rollout_simulated_s.iter().sum();
    Ok(out)
}

/// The runs of one algorithm at several seeds as one run of all their roll-outs: seed `k`'s
/// roll-out `r` becomes roll-out `k·rollouts + r` (records, skips, stops and learners
/// renumbered; the seed is the first one's). One seed's run comes back as it is. What the
/// figures and the claims of a multi-seed experiment read.
pub fn pool_seeds(runs: &[RunResult]) -> RunResult {
    let Some(first) = runs.first() else {
        return RunResult {
            algorithm: Algorithm::Lift,
            records: Vec::new(),
            first_rollout: 0,
            rollouts: 0,
            episodes: 0,
            seed: 0,
            simulated_s: 0.0,
            rollout_simulated_s: Vec::new(),
            skipped: Vec::new(),
            food_types: Vec::new(),
            stopped: Vec::new(),
            learners: Vec::new(),
        };
    };
    if runs.len() == 1 {
        return first.clone();
    }
    let mut out = first.emptied();
    for run in runs {
        let base = out.rollouts;
        let at = |r: usize| base + r - run.first_rollout;
        out.records.extend(run.records.iter().map(|x| EpisodeRecord { rollout: at(x.rollout), ..x.clone() }));
        out.skipped.extend(run.skipped.iter().map(|x| liftcell_core::episode::SkippedEpisode { rollout: at(x.rollout), ..x.clone() }));
        out.stopped.extend(run.stopped.iter().map(|(r, why)| (at(*r), why.clone())));
        out.learners.extend(run.learners.iter().cloned());
        out.rollout_simulated_s.extend(run.rollout_simulated_s.iter().copied());
        out.simulated_s += run.simulated_s;
        out.rollouts += run.rollouts;
    }
    out
}

/// One fresh policy per food type of a feed for `algorithm`: a new learner over the type's
/// ranges, or the Romano controller over its force range.
pub fn fresh_policies(algorithm: Algorithm, types: &[FeedType]) -> Vec<ForcePolicy> {
    types
        .iter()
        .map(|t| match algorithm {
            Algorithm::Romano => ForcePolicy::Romano(liftcell_core::cell::RomanoController::for_actions(&t.learner.ranges.actions)),
            _ => {
                let mut config = t.learner.clone();
                config.settings.algorithm = algorithm;
                ForcePolicy::Learn(Box::new(GraspLearner::new(config)))
            }
        })
        .collect()
}

impl RolloutPlan<'_> {
    fn run(
        &self,
        range: std::ops::Range<usize>,
        progress: &(dyn Fn(usize) + Sync),
        checkpoints: Option<(&Checkpoints, &str, Vec<Option<liftcell_core::cell::CellSnapshot>>)>,
    ) -> RunResult {
        let RolloutPlan { scene, feed, algorithm, episodes, seed, backend } = *self;
        let first = range.start;
        let mut types = feed.to_vec();
        for t in &mut types {
            t.learner.settings.algorithm = algorithm;
        }
        let warned = std::sync::atomic::AtomicBool::new(false);
        let one = |r: usize| {
            let policies = fresh_policies(algorithm, &types);
            let feed = FoodFeed::new(types.clone(), scene.food.order);
            let mut app = CellBuilder::new(scene.clone(), feed, policies).rollout(r).episodes(episodes).seed(seed).build(backend);
            let records = match &checkpoints {
                None => run_cell(&mut app, |_| progress(r)),
                Some((cp, fingerprint, snaps)) => {
                    let resumed = snaps.get(r - first).and_then(Option::as_ref);
                    if let Some(snap) = resumed {
                        liftcell_core::cell::restore(&mut app, snap);
                        (0..snap.records.len()).for_each(|_| progress(r));
                    }
                    let path = cp.dir.join(format!("rollout-{r}.json"));
                    let warn = |e: std::io::Error| {
                        if !warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                            eprintln!("warning: cannot write checkpoint {}: {e} (the run goes on)", path.display());
                        }
                    };
                    if resumed.is_none() {
                        // Starting afresh: an earlier run's state must not outlive the log it
                        // counted (a kill before this run's first checkpoint then resumes from
                        // nothing, not from a state whose records are gone).
                        let _ = std::fs::remove_file(&path);
                    }
                    let mut log = RecordLog::start(&path, resumed.map_or(&[][..], |s| &s.records)).map_err(warn).ok();
                    liftcell_core::cell::run_cell_checkpointed(
                        &mut app,
                        |_| progress(r),
                        |snap| {
                            if let Some(log) = log.as_mut()
                                && let Err(e) = write_checkpoint(&path, log, fingerprint, r, snap)
                            {
                                warn(e);
                            }
                        },
                    )
                }
            };
            let simulated = app.world().resource::<Clock>().time_s();
            let learners: Vec<GraspLearner> = app
                .world_mut()
                .query::<&liftcell_core::cell::Learner>()
                .iter(app.world())
                .next()
                .map(|l| l.0.iter().filter_map(|p| if let ForcePolicy::Learn(g) = p { Some(g.as_ref().clone()) } else { None }).collect())
                .unwrap_or_default();
            let mut log = app.world_mut().resource_mut::<liftcell_core::episode::EpisodeLog>();
            let skipped = std::mem::take(&mut log.skipped);
            let stopped = log.stopped.take();
            Rollout { records, simulated_s: simulated, skipped, stopped, learners }
        };
        // One real hand serves one roll-out at a time, and a fault ends the study (reconnecting
        // is the user's explicit decision); simulated roll-outs run in parallel.
        let per_rollout: Vec<Rollout> = if backend.exclusive {
            let mut out = Vec::new();
            for r in range.clone() {
                let result = one(r);
                let stop = result.stopped.is_some();
                out.push(result);
                if stop {
                    break;
                }
            }
            out
        } else {
            range.clone().into_par_iter().map(one).collect()
        };
        let rollout_simulated_s: Vec<f64> = per_rollout.iter().map(|x| x.simulated_s).collect();
        let simulated_s = rollout_simulated_s.iter().sum();
        let rollouts = per_rollout.len();
        let mut records = Vec::new();
        let mut skipped = Vec::new();
        let mut stopped = Vec::new();
        let mut learners = Vec::new();
        for (i, Rollout { records: r, skipped: k, stopped: why, learners: l, .. }) in per_rollout.into_iter().enumerate() {
            records.extend(r);
            skipped.extend(k);
            learners.push(l);
            if let Some(why) = why {
                stopped.push((first + i, why));
            }
        }
        let food_types = feed.iter().map(|t| t.spec.name.clone()).collect();
        RunResult {
            algorithm,
            records,
            first_rollout: first,
            rollouts,
            episodes,
            seed,
            simulated_s,
            rollout_simulated_s,
            skipped,
            food_types,
            stopped,
            learners,
        }
    }
}

/// What one roll-out's cell left at its end.
struct Rollout {
    records: Vec<EpisodeRecord>,
    simulated_s: f64,
    skipped: Vec<liftcell_core::episode::SkippedEpisode>,
    stopped: Option<String>,
    learners: Vec<GraspLearner>,
}

#[cfg(test)]
mod tests {
    use super::testing::{record, run};
    use super::*;

    #[test]
    fn windows_end_at_the_named_episode() {
        // Roll-out 0 succeeds from episode 5 on, roll-out 1 from episode 7 on.
        let mut records = Vec::new();
        for e in 0..10 {
            records.push(record(0, e, e >= 5));
        }
        for e in 0..10 {
            records.push(record(1, e, e >= 7));
        }
        let result = run(records, 2, 10);
        let s = summarise(&result, 3, 0.0);
        assert_eq!(s.figures.success_first_window.mean, 0.0);
        assert_eq!(s.figures.success_last_window.mean, 1.0);
        assert_eq!(s.figures.success_best_window.episode, 9, "the first episode where both windows are full");
        assert_eq!(s.figures.success_best_window.mean, 1.0);
        assert!((s.figures.force_over_minimum.mean - 2.0).abs() < 1e-12);
        let c = success_curves(&result, 3);
        assert!((c[0][6] - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.figures.damage_rate - 12.0 / 20.0).abs() < 1e-12);
        assert_eq!(s.figures.damage_rate_last_window, 0.0);
        // Episodes 1, 5, 9 of each roll-out bruised: 6 of 20, and 1 of the 3 in each last window.
        assert!((s.figures.bruise_rate - 6.0 / 20.0).abs() < 1e-12);
        assert!((s.figures.bruise_rate_last_window - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.per_type.len(), 1);
        assert!((s.per_type[0].figures.bruise_rate - 6.0 / 20.0).abs() < 1e-12);
        assert_eq!(s.per_type[0].figures.success_best_window.episode, 9);
    }

    #[test]
    fn force_efficiency_pools_the_successful_episodes() {
        // Successful episodes at 1.0×, 1.2×, 1.5× and 3.0× their minimum; a failure at 0.5×.
        let records: Vec<EpisodeRecord> = [(1.0, true), (1.2, true), (0.5, false), (1.5, true), (3.0, true)]
            .into_iter()
            .enumerate()
            .map(|(e, (ratio, ok))| EpisodeRecord { mean_force_n: 2.0 * ratio, ..record(0, e, ok) })
            .collect();
        let result = run(records, 1, 5);
        let f = summarise(&result, 2, 0.0).figures.force_efficiency;
        assert!((f.mean - (1.0 + 1.2 + 1.5 + 3.0) / 4.0).abs() < 1e-12);
        assert!((f.within_1_25 - 0.5).abs() < 1e-12);
        // The last window (episodes 3, 4): 1.5× and 3.0×.
        assert!((f.last_window_mean - 2.25).abs() < 1e-12);
        assert_eq!(f.last_window_within_1_25, 0.0);
    }

    #[test]
    fn each_food_type_is_summarised_over_its_own_objects() {
        // Alternating types; type "b" always succeeds, "a" only from its 3rd object.
        let mut records = Vec::new();
        for e in 0..12 {
            let mut r = record(0, e, e % 2 == 1 || e >= 4);
            r.food = if e % 2 == 0 { "a".into() } else { "b".into() };
            r.food_index = e % 2;
            records.push(r);
        }
        let result = RunResult { food_types: vec!["a".into(), "b".into()], ..run(records, 1, 12) };
        let s = summarise(&result, 2, 0.0);
        let (a, b) = (&s.per_type[0], &s.per_type[1]);
        assert_eq!((a.food.as_str(), a.objects_per_rollout), ("a", 6.0));
        assert_eq!(a.figures.success_first_window.mean, 0.0);
        assert_eq!(a.figures.success_best_window.episode, 3, "a's 3rd and 4th objects");
        assert_eq!(b.figures.success_first_window.mean, 1.0);
    }
}
