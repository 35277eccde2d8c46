//! Experiments: roll-outs in parallel, the minimal holding force and the metrics of a run
//! (the files they are written to are the `liftcell` package's `results`).
//!
//! Each roll-out is its own cell (its own world, learner and random stream), so roll-outs run
//! on as many threads as rayon has and the results do not depend on how many that is.

use crate::cell::{BackendInstaller, Clock, EpisodeRecord, FoodFeed, ForcePolicy, build_cell, run_cell};
use crate::control::LoadRelease;
use crate::error::CellError;
use crate::learn::{Algorithm, GraspLearner};
use crate::scene::{FeedType, Scene};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

/// What a run produced (serialisable: a shard of a study is merged from it, losslessly).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RunResult {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Every episode of every roll-out, ordered by roll-out then episode.
    pub records: Vec<EpisodeRecord>,
    /// The first roll-out's index: 0, or where a shard of a study starts
    /// ([`run_rollout_range`]); the roll-outs are `first_rollout..first_rollout + rollouts`.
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
    pub skipped: Vec<crate::cell::SkippedEpisode>,
    /// Food type names of the feed, in feed order.
    pub food_types: Vec<String>,
    /// Roll-outs a backend fault stopped early, with the reason.
    pub stopped: Vec<(usize, String)>,
    /// Each roll-out's learners at the end (one per food type of the feed).
    pub learners: Vec<Vec<GraspLearner>>,
}

/// Runs `rollouts` independent roll-outs of `episodes` episodes with `algorithm`.
/// `progress(rollout)` is called after every finished episode.
#[allow(clippy::too_many_arguments)]
pub fn run_rollouts(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithm: Algorithm,
    rollouts: usize,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
    progress: &(dyn Fn(usize) + Sync),
) -> RunResult {
    run_rollouts_with(scene, feed, algorithm, 0..rollouts, episodes, seed, backend, progress, None)
}

/// Roll-outs `range` of a study (roll-out `r` always uses stream `r` of the seed, so a study
/// split into ranges and merged, [`merge_runs`], is the study run whole). With checkpoints,
/// after every episode each roll-out's snapshot is written atomically (temp file + rename) to
/// `checkpoints.dir`; with `resume` a roll-out continues from its snapshot, so a killed run
/// finishes with the same results as an uninterrupted one. `progress(rollout)` is called
/// after every finished episode.
#[allow(clippy::too_many_arguments)]
pub fn run_rollout_range(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithm: Algorithm,
    range: std::ops::Range<usize>,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
    progress: &(dyn Fn(usize) + Sync),
    checkpoints: Option<&Checkpoints>,
) -> Result<RunResult, CellError> {
    let Some(checkpoints) = checkpoints else {
        return Ok(run_rollouts_with(scene, feed, algorithm, range, episodes, seed, backend, progress, None));
    };
    let rollouts = range.end;
    std::fs::create_dir_all(&checkpoints.dir).map_err(|e| CellError::Io { path: checkpoints.dir.clone(), source: e })?;
    let fingerprint = run_fingerprint(scene, algorithm, seed, episodes);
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
            return Err(CellError::Checkpoint(format!(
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
    Ok(run_rollouts_with(scene, feed, algorithm, range, episodes, seed, backend, progress, Some((checkpoints, &fingerprint, snaps))))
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
        out.skipped.extend(run.skipped.iter().map(|x| crate::cell::SkippedEpisode { rollout: at(x.rollout), ..x.clone() }));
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
            Algorithm::Romano => ForcePolicy::Romano(crate::cell::RomanoController::for_actions(&t.learner.actions)),
            _ => {
                let mut config = t.learner.clone();
                config.settings.algorithm = algorithm;
                ForcePolicy::Learn(Box::new(GraspLearner::new(config)))
            }
        })
        .collect()
}

/// Where a run keeps its checkpoints, and whether it picks them up.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    /// Folder of `rollout-R.json` files.
    pub dir: std::path::PathBuf,
    /// Continue from the checkpoints found there (else start afresh and overwrite them).
    pub resume: bool,
}

/// A checkpoint file: the run it belongs to and the roll-out's snapshot.
#[derive(Serialize, serde::Deserialize)]
struct CheckpointFile {
    fingerprint: String,
    rollout: usize,
    snapshot: crate::cell::CellSnapshot,
}

/// What identifies a run: the composed scene text, algorithm, seed and episode count. A
/// checkpoint of another run is never picked up.
pub fn run_fingerprint(scene: &Scene, algorithm: Algorithm, seed: u64, episodes: usize) -> String {
    // FNV-1a: stable across builds and platforms.
    let mut h: u64 = 0xcbf29ce484222325;
    let text = format!("{}\n{}\n{}\n{seed}\n{episodes}", scene.composed.text, scene.backend.as_ron(), algorithm.cli_name());
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

fn write_checkpoint(path: &Path, file: &CheckpointFile) -> std::io::Result<()> {
    let text = serde_json::to_string(file).map_err(std::io::Error::other)?;
    let tmp = path.with_extension("json.tmp");
    if let Err(e) = std::fs::write(&tmp, text) {
        // A full disk leaves no half-written temp file behind; the last good checkpoint stays.
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path)
}

fn read_checkpoint(path: &Path, fingerprint: &str, rollout: usize) -> Result<Option<crate::cell::CellSnapshot>, CellError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CellError::Io { path: path.to_owned(), source: e }),
    };
    let file: CheckpointFile = serde_json::from_str(&text).map_err(|e| CellError::Checkpoint(format!("{}: unreadable checkpoint ({e})", path.display())))?;
    if file.fingerprint != fingerprint || file.rollout != rollout {
        return Err(CellError::Checkpoint(format!(
            "{}: written by a different run (scene, algorithm, seed or episode count changed); remove it or choose another --out",
            path.display()
        )));
    }
    check_snapshot(&file.snapshot, path, rollout)?;
    Ok(Some(file.snapshot))
}

/// A checkpoint that parses may still not be a roll-out's state: records out of order,
/// duplicated or of another roll-out, a count that disagrees with them, no learners. Such a
/// snapshot would resume into wrong success rates, so it is refused with what is wrong.
fn check_snapshot(snap: &crate::cell::CellSnapshot, path: &Path, rollout: usize) -> Result<(), CellError> {
    let bad = |why: String| Err(CellError::Checkpoint(format!("{}: inconsistent checkpoint: {why}; remove it or run without --resume", path.display())));
    if snap.policies.is_empty() {
        return bad("it holds no learner (`policies` is empty)".into());
    }
    if snap.index != snap.records.len() {
        return bad(format!("`index` is {} but it holds {} episode records", snap.index, snap.records.len()));
    }
    for (i, r) in snap.records.iter().enumerate() {
        if r.episode != i || r.rollout != rollout {
            return bad(format!("record {i} is episode {} of roll-out {} (expected episode {i} of roll-out {rollout})", r.episode, r.rollout));
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn run_rollouts_with(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithm: Algorithm,
    range: std::ops::Range<usize>,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
    progress: &(dyn Fn(usize) + Sync),
    checkpoints: Option<(&Checkpoints, &str, Vec<Option<crate::cell::CellSnapshot>>)>,
) -> RunResult {
    let first = range.start;
    let mut types = feed.to_vec();
    for t in &mut types {
        t.learner.settings.algorithm = algorithm;
    }
    let warned = std::sync::atomic::AtomicBool::new(false);
    let one = |r: usize| {
        let policies = fresh_policies(algorithm, &types);
        let feed = FoodFeed::new(types.clone(), scene.food.order);
        let mut app = build_cell(scene.clone(), feed, policies, r, episodes, seed, backend);
        let records = match &checkpoints {
            None => run_cell(&mut app, |_| progress(r)),
            Some((cp, fingerprint, snaps)) => {
                if let Some(snap) = snaps.get(r - first).and_then(Option::as_ref) {
                    crate::cell::restore(&mut app, snap);
                    (0..snap.records.len()).for_each(|_| progress(r));
                }
                let path = cp.dir.join(format!("rollout-{r}.json"));
                crate::cell::run_cell_checkpointed(
                    &mut app,
                    |_| progress(r),
                    |snap| {
                        let file = CheckpointFile { fingerprint: (*fingerprint).to_owned(), rollout: r, snapshot: snap.clone() };
                        if let Err(e) = write_checkpoint(&path, &file)
                            && !warned.swap(true, std::sync::atomic::Ordering::Relaxed)
                        {
                            eprintln!("warning: cannot write checkpoint {}: {e} (the run goes on)", path.display());
                        }
                    },
                )
            }
        };
        let simulated = app.world().resource::<Clock>().time_s();
        let learners: Vec<GraspLearner> = app
            .world_mut()
            .query::<&crate::cell::Learner>()
            .iter(app.world())
            .next()
            .map(|l| l.0.iter().filter_map(|p| if let ForcePolicy::Learn(g) = p { Some(g.as_ref().clone()) } else { None }).collect())
            .unwrap_or_default();
        let mut log = app.world_mut().resource_mut::<crate::cell::EpisodeLog>();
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
    RunResult { algorithm, records, first_rollout: first, rollouts, episodes, seed, simulated_s, rollout_simulated_s, skipped, food_types, stopped, learners }
}

/// The answer of a minimal-force measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MinForce {
    /// Smallest constant desired force that held the object for the whole hold time, N.
    pub min_force_n: f64,
    /// Object mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Scale of the object.
    pub scale: f64,
    /// Mean distal-pad tilt while holding at the minimal force, rad (see
    /// [`EpisodeRecord::pad_tilt_rad`]).
    pub pad_tilt_rad: f64,
    /// Bisection trials run.
    pub trials: usize,
}

impl MinForce {
    /// The static friction limit for these pads: `m·g / (2·(μ·cos φ + sin φ))`, φ the pad
    /// tilt; with parallel pads (φ = 0) it is the textbook `m·g/(2μ)`.
    pub fn static_estimate_n(&self, gravity_m_s2: f64) -> f64 {
        crate::cell::friction_limit_n(self.mass_kg, self.friction, self.pad_tilt_rad, gravity_m_s2)
    }

    /// The textbook limit between parallel pads, `m·g/(2μ)` (the pad tilt ignored).
    pub fn parallel_estimate_n(&self, gravity_m_s2: f64) -> f64 {
        crate::cell::friction_limit_n(self.mass_kg, self.friction, 0.0, gravity_m_s2)
    }
}

/// Holds or drops: one episode with a constant desired force at a fixed scale.
fn holds(scene: &Arc<Scene>, feed: &FoodFeed, force_n: f64, backend: &BackendInstaller) -> Option<EpisodeRecord> {
    let policies = vec![ForcePolicy::Fixed { force_n }; feed.types.len()];
    let mut app = build_cell(scene.clone(), feed.clone(), policies, 0, 1, 0, backend);
    run_cell(&mut app, |_| {}).into_iter().next().filter(|r| r.success)
}

/// Bisection for the smallest constant desired grasp force that holds the object of `scale`
/// for the full hold time, to within `resolution_n`. With `quasi_static` the load comes on
/// only once the force has settled (the friction limit of the grasp); otherwise the scene's
/// own protocol is used (what the learner faces: the thesis releases the load at contact).
pub fn measure_min_force(
    scene: &Scene,
    food: &FeedType,
    scale: f64,
    resolution_n: f64,
    quasi_static: bool,
    backend: &BackendInstaller,
) -> Result<MinForce, CellError> {
    let mut scene = scene.clone();
    // A constant force needs no features: skip rendering and measuring them.
    scene.features = crate::scene::FeatureSource::GroundTruth;
    if quasi_static {
        scene.controller.load_release = LoadRelease::SETTLED;
    }
    let scene = Arc::new(scene);
    let spec = food.spec.clone();
    let sample = crate::food::FoodSample::at_scale(&spec, scale);
    let feed = FoodFeed::fixed(vec![food.clone()], 0, scale);
    // Holding is an interval of forces, not a half-line: squeezed too hard, a round object is
    // pushed out of a pinch whose fingertips converge. Find a holding force by stepping down
    // from the food's maximum, then bisect the interval's lower edge.
    let (mut lo, mut hi) = (0.05, spec.max_grasp_force_n);
    let mut trials = 1;
    let mut held = holds(&scene, &feed, hi, backend);
    while held.is_none() {
        trials += 1;
        hi *= 0.8;
        if hi < lo + resolution_n {
            return Err(CellError::MinForce(format!(
                "the object (scale {scale:.3}, {:.3} kg) is not held at any constant force up to the food's maximum {} N",
                sample.mass_kg, spec.max_grasp_force_n
            )));
        }
        held = holds(&scene, &feed, hi, backend);
    }
    while hi - lo > resolution_n {
        let mid = 0.5 * (lo + hi);
        trials += 1;
        match holds(&scene, &feed, mid, backend) {
            Some(r) => {
                hi = mid;
                held = Some(r);
            }
            None => lo = mid,
        }
    }
    let pad_tilt_rad = held.map_or(0.0, |r| r.pad_tilt_rad);
    Ok(MinForce { min_force_n: hi, mass_kg: sample.mass_kg, friction: sample.friction, scale, pad_tilt_rad, trials })
}

/// The forces a force sweep tries by default: the bottom, middle and top *action* of the
/// food's range (the middle one is where the outer loop's tie rule starts, `(n − 1)/2`).
pub fn sweep_forces(actions: &crate::learn::ActionSpace) -> Vec<f64> {
    vec![actions.force_n(0), actions.force_n(actions.middle()), actions.force_n(actions.n.max(1) - 1)]
}

/// `objects` scales drawn from the food's size distribution with `seed` (the same draw for
/// every force of a sweep).
pub fn sweep_scales(food: &FeedType, objects: usize, seed: u64) -> Vec<f64> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..objects).map(|_| food.spec.scale.draw(&mut rng)).collect()
}

/// One episode per (force, scale) with that constant desired force, in parallel; rows in
/// `forces`-major order (`records[i·scales.len() + j]` is force `i`, scale `j`). An episode
/// that gives no record (its cell skipped or stopped it) is an error naming its force and
/// scale: the table is never silently short, nor silently empty.
pub fn force_sweep(
    scene: &Arc<Scene>,
    food: &FeedType,
    forces: &[f64],
    scales: &[f64],
    backend: &BackendInstaller,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeRecord>, String> {
    let jobs: Vec<(f64, f64)> = forces.iter().flat_map(|&f| scales.iter().map(move |&sc| (f, sc))).collect();
    jobs.par_iter()
        .map(|&(force_n, scale)| {
            let feed = FoodFeed::fixed(vec![food.clone()], 0, scale);
            let mut app = build_cell(scene.clone(), feed, vec![ForcePolicy::Fixed { force_n }], 0, 1, 0, backend);
            let r = run_cell(&mut app, |_| {}).into_iter().next();
            progress();
            r.ok_or_else(|| format!("the episode at {force_n} N, scale {scale} gave no record (skipped or stopped by its backend)"))
        })
        .collect()
}

/// Mean and standard deviation (population) of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation over roll-outs.
    pub std: f64,
}

impl MeanStd {
    /// Of `values` (NaN mean for an empty set).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self { mean, std: var.sqrt() }
    }
}

/// The best moving-average window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BestWindow {
    /// Mean over roll-outs at the best episode.
    pub mean: f64,
    /// Standard deviation over roll-outs there.
    pub std: f64,
    /// The episode (0-based) the best window ends at.
    pub episode: usize,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Algorithm name.
    pub algorithm: String,
    /// Roll-outs.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// The window figures over every episode.
    #[serde(flatten)]
    pub figures: Figures,
    /// Draws skipped because vision could not measure the object (see `skipped.csv`).
    pub skipped_episodes: usize,
    /// Episodes a hardware fault ended (`fault`, `link_lost`): in `episodes.csv`, but left out
    /// of learning and of every window and rate here.
    pub faulted_episodes: usize,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
    /// Simulated seconds over all roll-outs.
    pub simulated_s: f64,
    /// Roll-outs stopped early by a backend fault (link lost), with the reason.
    pub stopped: Vec<(usize, String)>,
    /// The published result the scene reproduces (`experiment.reference`), if it names one.
    pub reference: Option<String>,
    /// The same figures per food type, over each type's own sequence of objects (the `k`-th
    /// lettuce of a roll-out, …). One entry for a single-type feed.
    pub per_type: Vec<TypeSummary>,
}

/// Applied force over the minimal holding force, pooled over the successful episodes of all
/// roll-outs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ForceEfficiency {
    /// Mean ratio over every successful episode.
    pub mean: f64,
    /// Share of the successful episodes within 1.25× of their minimum.
    pub within_1_25: f64,
    /// The mean over the successful episodes of the last window.
    pub last_window_mean: f64,
    /// The share within 1.25× in the last window.
    pub last_window_within_1_25: f64,
}

impl ForceEfficiency {
    fn of(seqs: &[Vec<&EpisodeRecord>], window: usize) -> Self {
        let figures = |xs: &mut dyn Iterator<Item = &&EpisodeRecord>| {
            let ratios: Vec<f64> = xs.filter(|x| x.success).filter_map(|x| x.min_force_n.map(|m| x.mean_force_n / m)).collect();
            if ratios.is_empty() {
                return (f64::NAN, f64::NAN);
            }
            let n = ratios.len() as f64;
            (ratios.iter().sum::<f64>() / n, ratios.iter().filter(|&&r| r <= 1.25).count() as f64 / n)
        };
        let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
        let window = window.min(len);
        let (mean, within_1_25) = figures(&mut seqs.iter().flatten());
        let (last_window_mean, last_window_within_1_25) = figures(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()));
        Self { mean, within_1_25, last_window_mean, last_window_within_1_25 }
    }
}

/// Success and force figures of one food type of the feed.
#[derive(Debug, Clone, Serialize)]
pub struct TypeSummary {
    /// Food type.
    pub food: String,
    /// Objects of this type per roll-out (mean).
    pub objects_per_rollout: f64,
    /// The window figures over this type's own sequence of objects (`success_window` is
    /// the run's, or fewer if a roll-out saw fewer objects of the type; the best window's
    /// `episode` counts this type's objects).
    #[serde(flatten)]
    pub figures: Figures,
}

/// The moving average of one roll-out's sequence: entry `e` is the mean of the finite values
/// among the `window` ending at `e`; NaN where the window is not yet full (`e < window − 1`)
/// or holds no finite value. A curve therefore starts at its first full window instead of
/// showing a one-episode "average".
pub fn moving_average(s: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..s.len())
        .map(|e| {
            if e + 1 < window {
                return f64::NAN;
            }
            let (sum, n) = s[e + 1 - window..=e].iter().filter(|x| x.is_finite()).fold((0.0, 0usize), |(a, n), x| (a + x, n + 1));
            if n == 0 { f64::NAN } else { sum / n as f64 }
        })
        .collect()
}

/// Mean and standard deviation over roll-outs of per-roll-out curves at each index (finite
/// values only; NaN where none is): `(index, mean, std)`.
pub fn across_rollouts(curves: &[Vec<f64>]) -> Vec<(f64, f64, f64)> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|e| {
            let ok: Vec<f64> = curves.iter().map(|c| c[e]).filter(|x| x.is_finite()).collect();
            let m = if ok.is_empty() { MeanStd { mean: f64::NAN, std: f64::NAN } } else { MeanStd::of(&ok) };
            (e as f64, m.mean, m.std)
        })
        .collect()
}

/// 1 for a held episode, 0 otherwise.
pub fn success_of(x: &EpisodeRecord) -> f64 {
    f64::from(u8::from(x.success))
}

/// Per-episode curve of a metric: each roll-out's `window`-episode moving average (NaN values,
/// e.g. the force ratio of a failed episode, left out of the average), then mean and
/// standard deviation over roll-outs at each episode: `(episode, mean, std)`, NaN before the
/// first full window.
pub fn metric_curve(result: &RunResult, window: usize, metric: impl Fn(&EpisodeRecord) -> f64) -> Vec<(f64, f64, f64)> {
    let curves: Vec<Vec<f64>> = sequences(result, None).iter().map(|s| moving_average(&s.iter().map(|x| metric(x)).collect::<Vec<_>>(), window)).collect();
    across_rollouts(&curves)
}

/// Per-roll-out success moving averages: `curves[r][e]` = mean success over the `window`
/// episodes ending at `e` (NaN before the first full window).
pub fn success_curves(result: &RunResult, window: usize) -> Vec<Vec<f64>> {
    sequences(result, None).iter().map(|seq| moving_average(&seq.iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect()
}

/// Each roll-out's records in order, optionally only one food type's. Episodes a fault
/// ended (a lost link, a non-finite reading) are left out: they are not outcomes of a grasp
/// (`episodes.csv` keeps them with their reason; the summary counts them).
pub fn sequences<'a>(result: &'a RunResult, food: Option<&str>) -> Vec<Vec<&'a EpisodeRecord>> {
    (result.first_rollout..result.first_rollout + result.rollouts)
        .map(|r| result.records.iter().filter(|x| x.rollout == r && !x.reason.is_fault() && food.is_none_or(|f| x.food == f)).collect())
        .collect()
}

/// The figures of a run, or of one food type's objects in it, over per-roll-out sequences of
/// episodes: mean ± std over roll-outs of the moving-average success and force ratio, and the
/// damage shares. One struct for `summary.json`'s top level and each of its `per_type`
/// entries, so the two cannot drift apart.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Figures {
    /// Moving-average window.
    pub success_window: usize,
    /// Success over the first window.
    pub success_first_window: MeanStd,
    /// Best moving-average success.
    pub success_best_window: BestWindow,
    /// Success over the last window.
    pub success_last_window: MeanStd,
    /// Mean grasp force / minimal holding force, successful episodes of the last window.
    pub force_over_minimum: MeanStd,
    /// The same over the first window (learning should bring it down).
    pub force_over_minimum_first_window: MeanStd,
    /// Share of the episodes whose peak pad pressure passed the food's damage threshold.
    pub damage_rate: f64,
    /// The same over the last window.
    pub damage_rate_last_window: f64,
    /// Share of the episodes that bruised the food (a deformable food: yielded tissue past
    /// its `bruise_volume_mm3`; a rigid one: as `damage_rate`).
    pub bruise_rate: f64,
    /// The same over the last window.
    pub bruise_rate_last_window: f64,
    /// Applied / minimal force of every successful episode: how close to the least force
    /// that holds the cell squeezes.
    pub force_efficiency: ForceEfficiency,
}

/// First, best and last window, force ratio over the first and last window, and damage rates
/// (all, last window) of per-roll-out sequences, all of length ≥ `window` ≥ 1.
fn window_figures(seqs: &[Vec<&EpisodeRecord>], window: usize) -> Figures {
    let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
    let nan = MeanStd { mean: f64::NAN, std: f64::NAN };
    let force_efficiency = ForceEfficiency::of(seqs, window);
    if len == 0 || window == 0 {
        return Figures {
            success_window: window,
            success_first_window: nan,
            success_best_window: BestWindow { mean: f64::NAN, std: f64::NAN, episode: 0 },
            success_last_window: nan,
            force_over_minimum: nan,
            force_over_minimum_first_window: nan,
            damage_rate: f64::NAN,
            damage_rate_last_window: f64::NAN,
            bruise_rate: f64::NAN,
            bruise_rate_last_window: f64::NAN,
            force_efficiency,
        };
    }
    // A roll-out stopped early by a fault may hold fewer episodes than the window.
    let window = window.min(len);
    let curves: Vec<Vec<f64>> = seqs.iter().map(|s| moving_average(&s.iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect();
    let at = |e: usize| MeanStd::of(&curves.iter().map(|c| c[e]).collect::<Vec<_>>());
    let first = at(window - 1);
    let last = at(len - 1);
    let best = (window - 1..len)
        .map(|e| (e, at(e)))
        .fold(None::<(usize, MeanStd)>, |acc, (e, m)| match acc {
            Some((_, b)) if b.mean >= m.mean => acc,
            _ => Some((e, m)),
        })
        .map(|(e, m)| BestWindow { mean: m.mean, std: m.std, episode: e })
        .unwrap_or(BestWindow { mean: 0.0, std: 0.0, episode: 0 });
    let force = |range: std::ops::Range<usize>| {
        let ratios: Vec<f64> = seqs
            .iter()
            .filter_map(|s| {
                let v: Vec<f64> = s[range.clone()].iter().filter(|x| x.success).filter_map(|x| x.min_force_n.map(|m| x.mean_force_n / m)).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect();
        if ratios.is_empty() { nan } else { MeanStd::of(&ratios) }
    };
    let rate = |xs: &mut dyn Iterator<Item = &&EpisodeRecord>, of: fn(&EpisodeRecord) -> bool| {
        let (n, d) = xs.fold((0usize, 0usize), |(n, d), x| (n + 1, d + usize::from(of(x))));
        if n == 0 { f64::NAN } else { d as f64 / n as f64 }
    };
    let last_window = |of: fn(&EpisodeRecord) -> bool| rate(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()), of);
    Figures {
        success_window: window,
        success_first_window: first,
        success_best_window: best,
        success_last_window: last,
        force_over_minimum: force(len - window..len),
        force_over_minimum_first_window: force(0..window),
        damage_rate: rate(&mut seqs.iter().flatten(), |x| x.damaged),
        damage_rate_last_window: last_window(|x| x.damaged),
        bruise_rate: rate(&mut seqs.iter().flatten(), |x| x.bruised),
        bruise_rate_last_window: last_window(|x| x.bruised),
        force_efficiency,
    }
}

/// Computes the summary of a run.
pub fn summarise(result: &RunResult, window: usize, wall_s: f64) -> Summary {
    let window = window.min(result.episodes).max(1);
    let per_type = result
        .food_types
        .iter()
        .map(|food| {
            let seqs = sequences(result, Some(food));
            let shortest = seqs.iter().map(Vec::len).min().unwrap_or(0);
            TypeSummary {
                food: food.clone(),
                objects_per_rollout: seqs.iter().map(Vec::len).sum::<usize>() as f64 / seqs.len().max(1) as f64,
                figures: window_figures(&seqs, window.min(shortest)),
            }
        })
        .collect();
    Summary {
        algorithm: result.algorithm.cli_name().to_owned(),
        rollouts: result.rollouts,
        episodes: result.episodes,
        seed: result.seed,
        figures: window_figures(&sequences(result, None), window),
        skipped_episodes: result.skipped.len(),
        faulted_episodes: result.records.iter().filter(|r| r.reason.is_fault()).count(),
        wall_s,
        simulated_s: result.simulated_s,
        stopped: result.stopped.clone(),
        reference: None,
        per_type,
    }
}

/// What one roll-out's cell left at its end.
struct Rollout {
    records: Vec<EpisodeRecord>,
    simulated_s: f64,
    skipped: Vec<crate::cell::SkippedEpisode>,
    stopped: Option<String>,
    learners: Vec<GraspLearner>,
}

/// Records for tests of what reads a run (here and in the `liftcell` package's results).
#[doc(hidden)]
pub mod testing {
    use crate::cell::EpisodeRecord;
    use crate::control::EndReason;
    use crate::learn::EpisodeLearning;

    /// An episode of food `x`: held with 4 N mean against a 2 N minimum, or dropped; bruised
    /// on the last episode of each ten and every fourth before it.
    pub fn record(rollout: usize, episode: usize, success: bool) -> EpisodeRecord {
        EpisodeRecord {
            rollout,
            episode,
            food: "x".into(),
            food_index: 0,
            scale: 1.0,
            features: vec![],
            initial_action: 0,
            initial_force_n: 0.0,
            success,
            reason: if success { EndReason::Held } else { EndReason::Dropped },
            learning: EpisodeLearning::default(),
            mean_force_n: 4.0,
            peak_force_n: 5.0,
            min_force_n: Some(2.0),
            pad_tilt_rad: 0.0,
            peak_pressure_kpa: if success { 10.0 } else { 80.0 },
            damaged: !success,
            // Bruised: the last episode of each roll-out and every fourth before it.
            plastic_volume_mm3: Some(if episode % 4 == 1 || episode == 9 { 900.0 } else { 0.0 }),
            bruised: episode % 4 == 1 || episode == 9,
        }
    }

    /// A run of `rollouts` × `episodes` of LIFT at seed 0, feeding food `x`, holding `records`.
    pub fn run(records: Vec<EpisodeRecord>, rollouts: usize, episodes: usize) -> super::RunResult {
        super::RunResult {
            algorithm: crate::learn::Algorithm::Lift,
            records,
            rollouts,
            episodes,
            seed: 0,
            simulated_s: 1.0,
            first_rollout: 0,
            rollout_simulated_s: vec![],
            skipped: vec![],
            food_types: vec!["x".into()],
            stopped: vec![],
            learners: vec![],
        }
    }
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
