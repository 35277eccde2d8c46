//! Experiments: roll-outs in parallel, the minimal holding force, metrics and result files.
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

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Every episode of every roll-out, ordered by roll-out then episode.
    pub records: Vec<EpisodeRecord>,
    /// Roll-outs.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// Simulated (cell) seconds over all roll-outs.
    pub simulated_s: f64,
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
    run_rollouts_with(scene, feed, algorithm, rollouts, episodes, seed, backend, progress, None)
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
                config.algorithm = algorithm;
                ForcePolicy::Learn(GraspLearner::new(config))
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
    let text = format!("{}\n{}\n{seed}\n{episodes}", scene.composed.text, algorithm.cli_name());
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

/// [`run_rollouts`] with checkpoints: after every episode each roll-out's snapshot is written
/// atomically (temp file + rename) to `checkpoints.dir`; with `resume` a roll-out continues
/// from its snapshot, so a killed run finishes with the same results as an uninterrupted one.
#[allow(clippy::too_many_arguments)]
pub fn run_rollouts_checkpointed(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithm: Algorithm,
    rollouts: usize,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
    progress: &(dyn Fn(usize) + Sync),
    checkpoints: &Checkpoints,
) -> Result<RunResult, CellError> {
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
            .filter(|&r| r >= rollouts)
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
    let mut snaps = Vec::with_capacity(rollouts);
    for r in 0..rollouts {
        let path = checkpoints.dir.join(format!("rollout-{r}.json"));
        snaps.push(if checkpoints.resume { read_checkpoint(&path, &fingerprint, r)? } else { None });
    }
    Ok(run_rollouts_with(scene, feed, algorithm, rollouts, episodes, seed, backend, progress, Some((checkpoints, &fingerprint, snaps))))
}

#[allow(clippy::too_many_arguments)]
fn run_rollouts_with(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithm: Algorithm,
    rollouts: usize,
    episodes: usize,
    seed: u64,
    backend: &BackendInstaller,
    progress: &(dyn Fn(usize) + Sync),
    checkpoints: Option<(&Checkpoints, &str, Vec<Option<crate::cell::CellSnapshot>>)>,
) -> RunResult {
    let mut types = feed.to_vec();
    for t in &mut types {
        t.learner.algorithm = algorithm;
    }
    let warned = std::sync::atomic::AtomicBool::new(false);
    let one = |r: usize| {
        let policies = fresh_policies(algorithm, &types);
        let feed = FoodFeed::new(types.clone(), scene.food.order);
        let mut app = build_cell(scene.clone(), feed, policies, r, episodes, seed, backend);
        let records = match &checkpoints {
            None => run_cell(&mut app, |_| progress(r)),
            Some((cp, fingerprint, snaps)) => {
                if let Some(snap) = snaps.get(r).and_then(Option::as_ref) {
                    crate::cell::restore(&mut app, snap);
                    (0..snap.records.len()).for_each(|_| progress(r));
                }
                let path = cp.dir.join(format!("rollout-{r}.json"));
                crate::cell::run_cell_checkpointed(&mut app, |_| progress(r), |snap| {
                    let file = CheckpointFile { fingerprint: (*fingerprint).to_owned(), rollout: r, snapshot: snap.clone() };
                    if let Err(e) = write_checkpoint(&path, &file)
                        && !warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                            eprintln!("warning: cannot write checkpoint {}: {e} (the run goes on)", path.display());
                        }
                })
            }
        };
        let simulated = app.world().resource::<Clock>().time_s();
        let learners: Vec<GraspLearner> = app
            .world_mut()
            .query::<&crate::cell::Learner>()
            .iter(app.world())
            .next()
            .map(|l| l.0.iter().filter_map(|p| if let ForcePolicy::Learn(g) = p { Some(g.clone()) } else { None }).collect())
            .unwrap_or_default();
        let mut log = app.world_mut().resource_mut::<crate::cell::EpisodeLog>();
        let skipped = std::mem::take(&mut log.skipped);
        let stopped = log.stopped.take();
        Rollout { records, simulated_s: simulated, skipped, stopped, learners }
    };
    // One real hand serves one roll-out at a time, and a fault ends the study (reconnecting
    // is the user's explicit decision); simulated roll-outs run in parallel.
    let hardware = matches!(scene.backend, crate::scene::BackendConfig::Sdh(_));
    let per_rollout: Vec<Rollout> = if hardware {
        let mut out = Vec::new();
        for r in 0..rollouts {
            let result = one(r);
            let stop = result.stopped.is_some();
            out.push(result);
            if stop {
                break;
            }
        }
        out
    } else {
        (0..rollouts).into_par_iter().map(one).collect()
    };
    let simulated_s = per_rollout.iter().map(|x| x.simulated_s).sum();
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
            stopped.push((i, why));
        }
    }
    let food_types = feed.iter().map(|t| t.spec.name.clone()).collect();
    RunResult { algorithm, records, rollouts, episodes, seed, simulated_s, skipped, food_types, stopped, learners }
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
        scene.controller.load_release = LoadRelease::AfterSettle { tolerance: 0.03, ticks: 6 };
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
    let n = actions.n.max(1);
    vec![actions.force_n(0), actions.force_n((n - 1) / 2), actions.force_n(n - 1)]
}

/// `objects` scales drawn from the food's size distribution with `seed` (the same draw for
/// every force of a sweep).
pub fn sweep_scales(food: &FeedType, objects: usize, seed: u64) -> Vec<f64> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..objects).map(|_| food.spec.scale.draw(&mut rng)).collect()
}

/// One episode per (force, scale) with that constant desired force, in parallel; rows in
/// `forces`-major order (`records[i·scales.len() + j]` is force `i`, scale `j`).
pub fn force_sweep(scene: &Arc<Scene>, food: &FeedType, forces: &[f64], scales: &[f64], backend: &BackendInstaller, progress: &(dyn Fn() + Sync)) -> Vec<EpisodeRecord> {
    let jobs: Vec<(f64, f64)> = forces.iter().flat_map(|&f| scales.iter().map(move |&sc| (f, sc))).collect();
    jobs.par_iter()
        .map(|&(force_n, scale)| {
            let feed = FoodFeed::fixed(vec![food.clone()], 0, scale);
            let mut app = build_cell(scene.clone(), feed, vec![ForcePolicy::Fixed { force_n }], 0, 1, 0, backend);
            let r = run_cell(&mut app, |_| {}).into_iter().next();
            progress();
            r
        })
        .collect::<Option<Vec<_>>>()
        .unwrap_or_default()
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
    /// Share of all episodes whose peak pad pressure passed the food's damage threshold.
    pub damage_rate: f64,
    /// The same over the last window.
    pub damage_rate_last_window: f64,
    /// Share of all episodes that bruised the food (a deformable food: yielded tissue past
    /// its `bruise_volume_mm3`; a rigid one: as `damage_rate`).
    pub bruise_rate: f64,
    /// The same over the last window.
    pub bruise_rate_last_window: f64,
    /// Applied / minimal force of every successful episode: how close to the least force
    /// that holds the cell squeezes.
    pub force_efficiency: ForceEfficiency,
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
    /// Moving-average window used (the run's, or fewer if a roll-out saw fewer objects).
    pub success_window: usize,
    /// Success over the first window of this type's objects.
    pub success_first_window: MeanStd,
    /// Best moving-average success; `episode` counts this type's objects.
    pub success_best_window: BestWindow,
    /// Success over the last window.
    pub success_last_window: MeanStd,
    /// Mean grasp force / minimal holding force, successful objects of the last window.
    pub force_over_minimum: MeanStd,
    /// The same over the first window.
    pub force_over_minimum_first_window: MeanStd,
    /// Share of this type's objects that were damaged.
    pub damage_rate: f64,
    /// The same over the last window.
    pub damage_rate_last_window: f64,
    /// Share of this type's objects that were bruised.
    pub bruise_rate: f64,
    /// The same over the last window.
    pub bruise_rate_last_window: f64,
    /// Applied / minimal force of this type's successful objects.
    pub force_efficiency: ForceEfficiency,
}

/// The moving average of one roll-out's sequence: entry `e` is the mean of the finite values
/// among the `window` ending at `e`; NaN where the window is not yet full (`e < window − 1`)
/// or holds no finite value. A curve therefore starts at its first full window instead of
/// showing a one-episode "average".
fn moving_average(s: &[f64], window: usize) -> Vec<f64> {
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
fn across_rollouts(curves: &[Vec<f64>]) -> Vec<(f64, f64, f64)> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|e| {
            let ok: Vec<f64> = curves.iter().map(|c| c[e]).filter(|x| x.is_finite()).collect();
            let m = if ok.is_empty() { MeanStd { mean: f64::NAN, std: f64::NAN } } else { MeanStd::of(&ok) };
            (e as f64, m.mean, m.std)
        })
        .collect()
}

fn success_of(x: &EpisodeRecord) -> f64 {
    f64::from(u8::from(x.success))
}

/// Per-roll-out success moving averages: `curves[r][e]` = mean success over the `window`
/// episodes ending at `e` (NaN before the first full window).
pub fn success_curves(result: &RunResult, window: usize) -> Vec<Vec<f64>> {
    sequences(result, None).iter().map(|seq| moving_average(&seq.iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect()
}

/// Each roll-out's records in order, optionally only one food type's. Episodes a fault
/// ended (a lost link, a non-finite reading) are left out: they are not outcomes of a grasp
/// (`episodes.csv` keeps them with their reason; the summary counts them).
fn sequences<'a>(result: &'a RunResult, food: Option<&str>) -> Vec<Vec<&'a EpisodeRecord>> {
    (0..result.rollouts)
        .map(|r| result.records.iter().filter(|x| x.rollout == r && !x.reason.is_fault() && food.is_none_or(|f| x.food == f)).collect())
        .collect()
}

/// The window figures of per-roll-out sequences (see [`window_figures`]).
struct WindowFigures {
    first: MeanStd,
    best: BestWindow,
    last: MeanStd,
    /// Applied/minimal force of the successful episodes of the first and the last window.
    force_first: MeanStd,
    force_last: MeanStd,
    rates: Rates,
}

/// First, best and last window, force ratio over the first and last window, and damage rates
/// (all, last window) of per-roll-out sequences, all of length ≥ `window` ≥ 1.
fn window_figures(seqs: &[Vec<&EpisodeRecord>], window: usize) -> WindowFigures {
    let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
    let nan = MeanStd { mean: f64::NAN, std: f64::NAN };
    if len == 0 || window == 0 {
        let rates = Rates { damage: f64::NAN, damage_last: f64::NAN, bruise: f64::NAN, bruise_last: f64::NAN };
        return WindowFigures { first: nan, best: BestWindow { mean: f64::NAN, std: f64::NAN, episode: 0 }, last: nan, force_first: nan, force_last: nan, rates };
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
    let damage = Rates {
        damage: rate(&mut seqs.iter().flatten(), |x| x.damaged),
        damage_last: rate(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()), |x| x.damaged),
        bruise: rate(&mut seqs.iter().flatten(), |x| x.bruised),
        bruise_last: rate(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()), |x| x.bruised),
    };
    WindowFigures { first, best, last, force_first: force(0..window), force_last: force(len - window..len), rates: damage }
}

/// Damage and bruise shares: all episodes and the last window.
struct Rates {
    damage: f64,
    damage_last: f64,
    bruise: f64,
    bruise_last: f64,
}

/// Computes the summary of a run.
pub fn summarise(result: &RunResult, window: usize, wall_s: f64) -> Summary {
    let window = window.min(result.episodes).max(1);
    let all = window_figures(&sequences(result, None), window);
    let per_type = result
        .food_types
        .iter()
        .map(|food| {
            let seqs = sequences(result, Some(food));
            let shortest = seqs.iter().map(Vec::len).min().unwrap_or(0);
            let w = window.min(shortest);
            let f = window_figures(&seqs, w);
            TypeSummary {
                food: food.clone(),
                objects_per_rollout: seqs.iter().map(Vec::len).sum::<usize>() as f64 / seqs.len().max(1) as f64,
                success_window: w,
                success_first_window: f.first,
                success_best_window: f.best,
                success_last_window: f.last,
                force_over_minimum: f.force_last,
                force_over_minimum_first_window: f.force_first,
                damage_rate: f.rates.damage,
                damage_rate_last_window: f.rates.damage_last,
                bruise_rate: f.rates.bruise,
                bruise_rate_last_window: f.rates.bruise_last,
                force_efficiency: ForceEfficiency::of(&seqs, w),
            }
        })
        .collect();
    Summary {
        algorithm: result.algorithm.cli_name().to_owned(),
        rollouts: result.rollouts,
        episodes: result.episodes,
        seed: result.seed,
        success_window: window,
        success_first_window: all.first,
        success_best_window: all.best,
        success_last_window: all.last,
        skipped_episodes: result.skipped.len(),
        faulted_episodes: result.records.iter().filter(|r| r.reason.is_fault()).count(),
        force_over_minimum: all.force_last,
        force_over_minimum_first_window: all.force_first,
        damage_rate: all.rates.damage,
        damage_rate_last_window: all.rates.damage_last,
        bruise_rate: all.rates.bruise,
        bruise_rate_last_window: all.rates.bruise_last,
        force_efficiency: ForceEfficiency::of(&sequences(result, None), window),
        wall_s,
        simulated_s: result.simulated_s,
        stopped: result.stopped.clone(),
        reference: None,
        per_type,
    }
}

/// Writes `episodes.csv` (one row per roll-out × episode; fixed number formatting, so the
/// same scene and seed give the same bytes).
/// `feature_names` are the columns (the union over the feed's types); each row fills the
/// features its type's learner uses (`features_of[food_index]`) and leaves the rest empty.
pub fn write_episodes_csv(path: &Path, result: &RunResult, feature_names: &[String], features_of: &[Vec<String>]) -> Result<(), CellError> {
    let io = |e: std::io::Error| CellError::Io { path: path.to_owned(), source: e };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(e.into()))?;
    let mut header: Vec<String> = ["algorithm", "rollout", "episode", "food", "scale"].map(String::from).to_vec();
    header.extend(feature_names.iter().map(|n| format!("{n}_mm")));
    header.extend(
        [
            "initial_action", "initial_force_n", "success", "reason", "r0", "J", "J_force", "J_disturbance",
            "mean_force_n", "peak_force_n", "min_force_n", "force_over_minimum", "peak_pressure_kpa", "damaged",
            "plastic_volume_mm3", "bruised",
        ]
        .map(String::from),
    );
    w.write_record(&header).map_err(|e| io(e.into()))?;
    for r in &result.records {
        let mut row = vec![
            result.algorithm.cli_name().to_owned(),
            r.rollout.to_string(),
            r.episode.to_string(),
            r.food.clone(),
            format!("{:.6}", r.scale),
        ];
        let own = features_of.get(r.food_index).map(Vec::as_slice).unwrap_or_default();
        row.extend(feature_names.iter().map(|name| {
            own.iter().position(|n| n == name).and_then(|i| r.features.get(i)).map(|f| format!("{f:.3}")).unwrap_or_default()
        }));
        let l = &r.learning;
        row.extend([
            r.initial_action.to_string(),
            format!("{:.4}", r.initial_force_n),
            u8::from(r.success).to_string(),
            r.reason.as_str().to_owned(),
            format!("{:.6}", l.r0),
            format!("{:.6}", l.j),
            format!("{:.6}", l.j_force),
            format!("{:.6}", l.j_disturbance),
            format!("{:.4}", r.mean_force_n),
            format!("{:.4}", r.peak_force_n),
            r.min_force_n.map(|m| format!("{m:.4}")).unwrap_or_default(),
            r.min_force_n.filter(|_| r.success).map(|m| format!("{:.4}", r.mean_force_n / m)).unwrap_or_default(),
            format!("{:.2}", r.peak_pressure_kpa),
            u8::from(r.damaged).to_string(),
            r.plastic_volume_mm3.map(|v| format!("{v:.1}")).unwrap_or_default(),
            u8::from(r.bruised).to_string(),
        ]);
        w.write_record(&row).map_err(|e| io(e.into()))?;
    }
    w.flush().map_err(io)
}

/// Writes `skipped.csv`: the draws the vision pipeline could not measure, and why.
pub fn write_skipped_csv(path: &Path, result: &RunResult) -> Result<(), CellError> {
    let io = |e: std::io::Error| CellError::Io { path: path.to_owned(), source: e };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(e.into()))?;
    w.write_record(["rollout", "episode", "reason"]).map_err(|e| io(e.into()))?;
    for k in &result.skipped {
        w.write_record([k.rollout.to_string(), k.episode.to_string(), k.reason.clone()]).map_err(|e| io(e.into()))?;
    }
    w.flush().map_err(io)
}

/// Writes `STEM.svg` and `STEM.png`: the moving-average success over episodes, mean ± std
/// over roll-outs.
pub fn write_success_plot(stem: &Path, result: &RunResult, window: usize) -> Result<(), CellError> {
    let points = across_rollouts(&success_curves(result, window));
    let title = format!("{}: {window}-episode success, {} roll-outs", result.algorithm.cli_name(), result.rollouts);
    let series = [crate::plots::Series { label: "mean ± std over roll-outs".into(), points }];
    crate::plots::write_chart(stem, &crate::plots::Chart { title: &title, x_label: "episode", y_label: "success rate", y_range: Some((0.0, 1.02)) }, &series)
}

/// Writes `STEM.svg` and `STEM.png` for a mixed feed: each food type's moving-average success
/// over its own sequence of objects (the `k`-th lettuce of each roll-out, …), mean ± std over
/// roll-outs, one colour per type.
pub fn write_success_by_type_plot(stem: &Path, result: &RunResult, window: usize) -> Result<(), CellError> {
    let series: Vec<crate::plots::Series> = result
        .food_types
        .iter()
        .map(|food| {
            let seqs = sequences(result, Some(food));
            let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
            let w = window.min(len).max(1);
            let per: Vec<Vec<f64>> = seqs.iter().map(|s| moving_average(&s.iter().map(|x| success_of(x)).collect::<Vec<_>>(), w)).collect();
            crate::plots::Series { label: food.clone(), points: across_rollouts(&per) }
        })
        .collect();
    let title = format!("{}: success per food type ({window}-object window), {} roll-outs", result.algorithm.cli_name(), result.rollouts);
    crate::plots::write_chart(stem, &crate::plots::Chart { title: &title, x_label: "objects of the type", y_label: "success rate", y_range: Some((0.0, 1.02)) }, &series)
}

/// Per-episode curve of a metric: each roll-out's `window`-episode moving average (NaN values,
/// e.g. the force ratio of a failed episode, left out of the average), then mean and
/// standard deviation over roll-outs at each episode: `(episode, mean, std)`, NaN before the
/// first full window.
pub fn metric_curve(result: &RunResult, window: usize, metric: impl Fn(&EpisodeRecord) -> f64) -> Vec<(f64, f64, f64)> {
    let curves: Vec<Vec<f64>> = sequences(result, None).iter().map(|s| moving_average(&s.iter().map(|x| metric(x)).collect::<Vec<_>>(), window)).collect();
    across_rollouts(&curves)
}

/// The thesis's figures 8-1 to 8-4 and the success curve for a study: `r0`, `J`, `J_force`,
/// `J_disturbance` (learners only) and the moving-average success and applied/minimal force
/// (every algorithm), mean ± std over roll-outs, all algorithms on shared axes; SVG and PNG.
/// Returns the figure file stems written.
pub fn write_study_figures(dir: &Path, results: &[RunResult], window: usize) -> Result<Vec<String>, CellError> {
    type Metric = fn(&EpisodeRecord) -> f64;
    let figures: [(&str, &str, &str, Option<(f64, f64)>, bool, Metric); 6] = [
        ("success", "success rate (moving average)", "success", Some((0.0, 1.02)), false, |r| f64::from(u8::from(r.success))),
        ("r0", "outer reward r0 (fig. 8-1)", "r0", None, true, |r| r.learning.r0),
        ("J", "return J (fig. 8-2)", "J", None, true, |r| r.learning.j),
        ("J_force", "force part of the return J_force (fig. 8-3)", "J_force", None, true, |r| r.learning.j_force),
        ("J_disturbance", "disturbance part of the return J_disturbance (fig. 8-4)", "J_disturbance", None, true, |r| r.learning.j_disturbance),
        ("force_over_minimum", "applied / minimal holding force (successful episodes)", "ratio", None, false, |r| {
            r.min_force_n.filter(|_| r.success).map_or(f64::NAN, |m| r.mean_force_n / m)
        }),
    ];
    let mut written = Vec::new();
    for (name, title, y_label, range, learners_only, metric) in figures {
        let series: Vec<crate::plots::Series> = results
            .iter()
            .filter(|r| !learners_only || r.algorithm.learns())
            .map(|r| crate::plots::Series { label: r.algorithm.cli_name().to_owned(), points: metric_curve(r, window, metric) })
            .collect();
        let title = format!("{title}, {window}-episode window");
        crate::plots::write_chart(&dir.join(format!("fig_{name}")), &crate::plots::Chart { title: &title, x_label: "episode", y_label, y_range: range }, &series)?;
        written.push(format!("fig_{name}"));
    }
    Ok(written)
}

/// The thesis's simulation numbers (docs/design.md §8): first 30 episodes and best moving average, %.
pub fn thesis_numbers(algorithm: Algorithm) -> Option<(&'static str, &'static str)> {
    match algorithm {
        Algorithm::Lift => Some(("67.7 ± 8.6 %", "96.3 ± 2.3 % (240–246)")),
        Algorithm::FlatQLambda => Some(("43.3 ± 8.6 %", "52.3 ± 18.1 % (after 265)")),
        Algorithm::LiftNoAssumptions => Some(("35.3 ± 11.8 %", "89.3 ± 5.3 % (after 273)")),
        Algorithm::LiftCmaEs | Algorithm::Romano => None,
    }
}

/// Writes `report.md` for a study: the headline table next to the thesis's, the orderings the
/// thesis found, and the figures.
pub fn write_report(path: &Path, scene: &Scene, summaries: &[Summary], figures: &[String]) -> Result<(), CellError> {
    let mut md = String::new();
    md.push_str(&format!("# Study: {}\n\n", scene.name));
    if let Some(s) = summaries.first() {
        md.push_str(&format!("{} roll-outs × {} episodes, seed {}, {}-episode windows; mean ± std over roll-outs.\n\n", s.rollouts, s.episodes, s.seed, s.success_window));
    }
    md.push_str("| algorithm | first window | best window (ends at) | last window | applied/minimal force, first → last window | within 1.25× of the minimum (all / last window) | damage (last window) | bruised (last window) | wall, this invocation | thesis: first 30 | thesis: best |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for s in summaries {
        let a = Algorithm::from_cli_name(&s.algorithm);
        let (tf, tb) = a.and_then(thesis_numbers).unwrap_or(("–", "–"));
        md.push_str(&format!(
            "| {} | {:.3} ± {:.3} | {:.3} ± {:.3} ({}) | {:.3} ± {:.3} | {:.2} → {:.2} ± {:.2} | {:.0} % / {:.0} % | {:.3} | {:.3} | {:.0} s | {tf} | {tb} |\n",
            s.algorithm,
            s.success_first_window.mean,
            s.success_first_window.std,
            s.success_best_window.mean,
            s.success_best_window.std,
            s.success_best_window.episode,
            s.success_last_window.mean,
            s.success_last_window.std,
            s.force_over_minimum_first_window.mean,
            s.force_over_minimum.mean,
            s.force_over_minimum.std,
            100.0 * s.force_efficiency.within_1_25,
            100.0 * s.force_efficiency.last_window_within_1_25,
            s.damage_rate_last_window,
            s.bruise_rate_last_window,
            s.wall_s,
        ));
    }
    let get = |name: &str| summaries.iter().find(|s| s.algorithm == name);
    if let Some(r) = &scene.experiment.reference {
        md.push_str(&format!("\nReference for this scene: {r}\n"));
    }
    md.push_str("\nThe thesis columns are its simulation experiment (docs/design.md §8).\n\n## The thesis's ordering\n\n");
    if let (Some(l), Some(f)) = (get("lift"), get("flat-qlambda")) {
        let ok = l.success_first_window.mean > f.success_first_window.mean;
        md.push_str(&format!(
            "* LIFT's first window above flat Q(λ)'s: **{}** ({:.3} vs {:.3})\n",
            if ok { "yes" } else { "no" },
            l.success_first_window.mean,
            f.success_first_window.mean
        ));
    }
    if let (Some(l), Some(n)) = (get("lift"), get("lift-no-assumptions")) {
        let ok = l.success_best_window.mean > n.success_first_window.mean;
        md.push_str(&format!(
            "* LIFT's best window above LIFT-without-assumptions' first: **{}** ({:.3} vs {:.3})\n",
            if ok { "yes" } else { "no" },
            l.success_best_window.mean,
            n.success_first_window.mean
        ));
    }
    if let Some(l) = get("lift") {
        md.push_str(&format!("* LIFT's best window ≥ 0.90: **{}** ({:.3})\n", if l.success_best_window.mean >= 0.90 { "yes" } else { "no" }, l.success_best_window.mean));
    }
    if let (Some(l), Some(r)) = (get("lift"), get("romano")) {
        md.push_str(&format!(
            "* Against the hand-tuned Romano controller: success in the last window {:.3} (LIFT) vs {:.3}, applied/minimal force {:.2} vs {:.2}\n",
            l.success_last_window.mean, r.success_last_window.mean, l.force_over_minimum.mean, r.force_over_minimum.mean
        ));
    }
    md.push_str("\n## Figures\n\n");
    for f in figures {
        md.push_str(&format!("![{f}]({f}.png)\n\n"));
    }
    md.push_str("Per algorithm, `ALGORITHM/` holds `episodes.csv`, `summary.json`, `skipped.csv`, the learners and `success.svg`/`.png`.\n");
    std::fs::write(path, md).map_err(|e| CellError::Io { path: path.to_owned(), source: e })
}

/// Writes each roll-out's final learners to `DIR/rollout-R.json` (`{"rollout", "algorithm",
/// "types": [{"food", "learner"}]}`; tables sparse), atomically: what a study keeps even when
/// a fault stopped it.
pub fn write_learners(dir: &Path, result: &RunResult) -> Result<(), CellError> {
    std::fs::create_dir_all(dir).map_err(|e| CellError::Io { path: dir.to_owned(), source: e })?;
    for (r, learners) in result.learners.iter().enumerate() {
        let types: Vec<serde_json::Value> = learners
            .iter()
            .zip(&result.food_types)
            .map(|(l, food)| serde_json::json!({ "food": food, "learner": l }))
            .collect();
        let doc = serde_json::json!({ "rollout": r, "algorithm": result.algorithm.cli_name(), "types": types });
        let text = serde_json::to_string(&doc).map_err(|e| CellError::Io { path: dir.to_owned(), source: std::io::Error::other(e) })?;
        let path = dir.join(format!("rollout-{r}.json"));
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(|e| CellError::Io { path: tmp.clone(), source: e })?;
        std::fs::rename(&tmp, &path).map_err(|e| CellError::Io { path: path.clone(), source: e })?;
    }
    Ok(())
}

/// Writes any serialisable value as pretty JSON, atomically (temp file + rename), so a crash
/// never leaves half a results file.
pub fn write_json_atomic(path: &Path, value: &impl Serialize) -> Result<(), CellError> {
    let io = |e: std::io::Error| CellError::Io { path: path.to_owned(), source: e };
    let text = serde_json::to_string_pretty(value).map_err(|e| io(std::io::Error::other(e)))?;
    let tmp = path.with_extension("json.tmp");
    if let Err(e) = std::fs::write(&tmp, text + "\n") {
        // A full disk leaves no half-written temp file behind.
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(io)
}

/// The folder a run's results are written into before they are moved into place.
pub const STAGING_DIR: &str = ".staging";

/// Writes a set of result files all or nothing: `write` fills a staging folder inside `out`,
/// and only when it has written everything are its entries moved over their namesakes in
/// `out` (a rename on one filesystem needs no space). If writing fails — a full disk, a
/// write error — the staging folder is removed and every earlier file of `out` is as it was.
pub fn write_staged<T>(out: &Path, write: impl FnOnce(&Path) -> Result<T, CellError>) -> Result<T, CellError> {
    let staging = out.join(STAGING_DIR);
    let io = |path: &Path, e: std::io::Error| CellError::Io { path: path.to_owned(), source: e };
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(|e| io(&staging, e))?;
    }
    std::fs::create_dir_all(&staging).map_err(|e| io(&staging, e))?;
    let value = match write(&staging) {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let entries: Vec<std::path::PathBuf> = std::fs::read_dir(&staging).map_err(|e| io(&staging, e))?.flatten().map(|e| e.path()).collect();
    for from in entries {
        let Some(name) = from.file_name() else { continue };
        let to = out.join(name);
        if from.is_dir() && to.is_dir() {
            // A folder of results (the learners) is replaced whole: no stale file of an
            // earlier run stays beside the new ones.
            std::fs::remove_dir_all(&to).map_err(|e| io(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| io(&to, e))?;
    }
    std::fs::remove_dir_all(&staging).map_err(|e| io(&staging, e))?;
    Ok(value)
}

/// What marks a folder as holding a run's results.
pub fn holds_a_run(dir: &Path) -> bool {
    ["summary.json", "episodes.csv", "checkpoints", "report.md"].iter().any(|f| dir.join(f).exists())
}

/// What one roll-out's cell left at its end.
struct Rollout {
    records: Vec<EpisodeRecord>,
    simulated_s: f64,
    skipped: Vec<crate::cell::SkippedEpisode>,
    stopped: Option<String>,
    learners: Vec<GraspLearner>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::EndReason;
    use crate::learn::EpisodeLearning;

    /// Issue 18: a roll-out a fault stopped early holds fewer records than `episodes`; the
    /// summary and every figure are still written (the panic "len is 1 but the index is 1").
    #[test]
    fn a_roll_out_stopped_early_still_gets_its_summary_and_figures() {
        let mut records: Vec<EpisodeRecord> = (0..10).map(|e| record(0, e, e % 2 == 0)).collect();
        records.push(record(1, 0, true));
        let result = RunResult { algorithm: Algorithm::Lift, records, rollouts: 2, episodes: 10, seed: 0, simulated_s: 1.0, skipped: vec![], food_types: vec!["x".into()], stopped: vec![(1, "link lost".into())], learners: vec![] };
        let dir = std::env::temp_dir().join(format!("liftcell-stopped-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = summarise(&result, 3, 0.0);
        assert_eq!(s.stopped.len(), 1);
        write_success_plot(&dir.join("success"), &result, 3).unwrap();
        write_study_figures(&dir, std::slice::from_ref(&result), 3).unwrap();
        assert!(dir.join("success.png").is_file() && dir.join("fig_success.png").is_file());
    }

    /// Issue 18: staged results are all or nothing — a write that fails leaves every earlier
    /// file as it was and no staging folder behind; one that succeeds replaces a results
    /// folder whole (no stale file of an earlier run stays).
    #[test]
    fn staged_results_are_all_or_nothing() {
        let out = std::env::temp_dir().join(format!("liftcell-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(out.join("learners")).unwrap();
        std::fs::write(out.join("summary.json"), "old").unwrap();
        std::fs::write(out.join("learners/rollout-1.json"), "stale").unwrap();
        let failed = write_staged(&out, |dir| {
            std::fs::write(dir.join("summary.json"), "new").unwrap();
            Err::<(), _>(CellError::Io { path: dir.join("episodes.csv"), source: std::io::Error::other("No space left on device") })
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "old");
        assert!(!out.join(STAGING_DIR).exists());
        write_staged(&out, |dir| {
            std::fs::write(dir.join("summary.json"), "new").unwrap();
            std::fs::create_dir_all(dir.join("learners")).unwrap();
            std::fs::write(dir.join("learners/rollout-0.json"), "fresh").map_err(|e| CellError::Io { path: dir.to_owned(), source: e })
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "new");
        assert!(out.join("learners/rollout-0.json").is_file());
        assert!(!out.join("learners/rollout-1.json").exists(), "a stale learner file stayed");
    }

    fn record(rollout: usize, episode: usize, success: bool) -> EpisodeRecord {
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
        let result = RunResult { algorithm: Algorithm::Lift, records, rollouts: 2, episodes: 10, seed: 0, simulated_s: 1.0, skipped: vec![], food_types: vec!["x".into()], stopped: vec![], learners: vec![] };
        let s = summarise(&result, 3, 0.0);
        assert_eq!(s.success_first_window.mean, 0.0);
        assert_eq!(s.success_last_window.mean, 1.0);
        assert_eq!(s.success_best_window.episode, 9, "the first episode where both windows are full");
        assert_eq!(s.success_best_window.mean, 1.0);
        assert!((s.force_over_minimum.mean - 2.0).abs() < 1e-12);
        let c = success_curves(&result, 3);
        assert!((c[0][6] - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.damage_rate - 12.0 / 20.0).abs() < 1e-12);
        assert_eq!(s.damage_rate_last_window, 0.0);
        // Episodes 1, 5, 9 of each roll-out bruised: 6 of 20, and 1 of the 3 in each last window.
        assert!((s.bruise_rate - 6.0 / 20.0).abs() < 1e-12);
        assert!((s.bruise_rate_last_window - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.per_type.len(), 1);
        assert!((s.per_type[0].bruise_rate - 6.0 / 20.0).abs() < 1e-12);
        assert_eq!(s.per_type[0].success_best_window.episode, 9);
    }

    #[test]
    fn force_efficiency_pools_the_successful_episodes() {
        // Successful episodes at 1.0×, 1.2×, 1.5× and 3.0× their minimum; a failure at 0.5×.
        let records: Vec<EpisodeRecord> = [(1.0, true), (1.2, true), (0.5, false), (1.5, true), (3.0, true)]
            .into_iter()
            .enumerate()
            .map(|(e, (ratio, ok))| EpisodeRecord { mean_force_n: 2.0 * ratio, ..record(0, e, ok) })
            .collect();
        let result = RunResult { algorithm: Algorithm::Lift, records, rollouts: 1, episodes: 5, seed: 0, simulated_s: 1.0, skipped: vec![], food_types: vec!["x".into()], stopped: vec![], learners: vec![] };
        let f = summarise(&result, 2, 0.0).force_efficiency;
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
        let result = RunResult { algorithm: Algorithm::Lift, records, rollouts: 1, episodes: 12, seed: 0, simulated_s: 1.0, skipped: vec![], food_types: vec!["a".into(), "b".into()], stopped: vec![], learners: vec![] };
        let s = summarise(&result, 2, 0.0);
        let (a, b) = (&s.per_type[0], &s.per_type[1]);
        assert_eq!((a.food.as_str(), a.objects_per_rollout), ("a", 6.0));
        assert_eq!(a.success_first_window.mean, 0.0);
        assert_eq!(a.success_best_window.episode, 3, "a's 3rd and 4th objects");
        assert_eq!(b.success_first_window.mean, 1.0);
    }
}
