//! Studies as the CLI runs them, for any front end (the CLI, a Python binding): one algorithm's
//! roll-outs with checkpoints and an optional recording, written into a folder
//! ([`run_study`]); several algorithms with the study's figures and report
//! ([`run_experiment`]); and the replay of a recording against the controller and learner
//! ([`replay_recording`]). Progress is reported through callbacks; nothing here prints.

use crate::error::StudyError;
use crate::results;
use crate::rollouts::{self, Checkpoints, RunResult, Summary};
use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{CellBuilder, FoodFeed, run_cell};
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::Algorithm;
use liftcell_core::record::{Recorder, RecordingMeta, install_recorder};
use liftcell_core::replay::{Mismatch, Replay, ReplayPlugin};
use liftcell_core::scene::{FeedType, Scene};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// One algorithm's study of a scene: what `liftcell run` takes besides the scene.
#[derive(Debug, Clone)]
pub struct Study {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Independent roll-outs.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Base seed (roll-out `r` uses stream `r`).
    pub seed: u64,
    /// Write a checkpoint after every episode into `OUT/checkpoints/`.
    pub checkpoints: bool,
    /// Continue from the checkpoints in `OUT/checkpoints/`.
    pub resume: bool,
    /// Record every tick of roll-out 0 into this folder: for [`replay_recording`] (a
    /// one-roll-out study, every episode), `liftcell view` and `liftcell export`.
    pub record: Option<PathBuf>,
    /// Record only these episodes of roll-out 0 (a recording to view, not to replay).
    pub record_episodes: Option<Vec<usize>>,
    /// Run only these roll-outs of the study (a shard, for [`merge_shards`]); `rollouts` is
    /// then the study's total.
    pub rollout_range: Option<std::ops::Range<usize>>,
}

/// A request a study refuses, named by its parameter: a front end shows it as its own
/// spelling of that parameter (`--rollouts` on the command line, `rollouts=` in Python), with
/// the same message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The parameter, as Python names it (`rollouts`, `rollout_range`, `out`).
    pub param: &'static str,
    /// What is wrong.
    pub message: String,
}

impl Refusal {
    pub(crate) fn new(param: &'static str, message: impl Into<String>) -> Self {
        Self { param, message: message.into() }
    }

    /// As the command line says it: `--rollouts: …`.
    pub fn flag(&self) -> String {
        format!("--{}: {}", self.param.replace('_', "-"), self.message)
    }

    /// As a keyword argument: `rollouts: …`.
    pub fn keyword(&self) -> String {
        format!("{}: {}", self.param, self.message)
    }
}

impl std::error::Error for Refusal {}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.keyword())
    }
}

impl Study {
    /// A study that resumes needs its checkpoints in `out/checkpoints`.
    pub fn check_resume(&self, out: &Path) -> Result<(), Refusal> {
        let dir = out.join("checkpoints");
        if self.resume && !dir.is_dir() {
            return Err(Refusal::new("resume", format!("no checkpoints in {} (run without resuming first)", dir.display())));
        }
        Ok(())
    }

    /// Every front end's check of a study's size and parts before anything runs: the bounds
    /// of `liftcell_core::limits`, a shard inside the study, a recording of episodes that
    /// exist in a roll-out this run runs. [`run_study`] refuses what this refuses.
    pub fn check(&self) -> Result<(), Refusal> {
        use liftcell_core::limits;
        if let Some(m) = limits::ROLLOUTS.check_count(self.rollouts as u64) {
            return Err(Refusal::new("rollouts", m));
        }
        if let Some(m) = limits::EPISODES.check_count(self.episodes as u64) {
            return Err(Refusal::new("episodes", m));
        }
        if let Some(m) = limits::check_study_size(self.rollouts as u64, self.episodes as u64) {
            return Err(Refusal::new("episodes", m));
        }
        if let Some(r) = &self.rollout_range
            && !(r.start < r.end && r.end <= self.rollouts)
        {
            return Err(Refusal::new("rollout_range", format!("{}..{} is not a non-empty part of the study's 0..{} roll-outs", r.start, r.end, self.rollouts)));
        }
        if self.resume && !self.checkpoints {
            return Err(Refusal::new("resume", "needs the checkpoints, which this run turns off"));
        }
        if self.record_episodes.is_some() && self.record.is_none() {
            return Err(Refusal::new("record_episodes", "needs a recording folder (record)"));
        }
        if self.record.is_some() {
            let runs_rollout_0 = self.rollout_range.as_ref().is_none_or(|r| r.start == 0);
            match &self.record_episodes {
                None if self.rollouts != 1 => {
                    return Err(Refusal::new(
                        "record",
                        "a whole recording holds one roll-out: run one, or choose episodes of roll-out 0 to record (record_episodes)",
                    ));
                }
                Some(_) if !runs_rollout_0 => {
                    return Err(Refusal::new(
                        "record_episodes",
                        "the episodes recorded are roll-out 0's, which this shard does not run: record in the shard that starts at roll-out 0",
                    ));
                }
                Some(list) => {
                    if list.is_empty() {
                        return Err(Refusal::new("record_episodes", "no episode named"));
                    }
                    if let Some(e) = list.iter().find(|&&e| e >= self.episodes) {
                        return Err(Refusal::new("record_episodes", format!("episode {e} is not in the run (episodes 0–{})", self.episodes - 1)));
                    }
                    let mut seen = std::collections::BTreeSet::new();
                    if let Some(e) = list.iter().find(|&&e| !seen.insert(e)) {
                        return Err(Refusal::new("record_episodes", format!("episode {e} is named twice")));
                    }
                }
                None => {}
            }
        }
        Ok(())
    }

    /// The recording folder this study would write over: one that already holds a recording,
    /// unless `force` replaces it.
    pub fn recording_in_the_way(&self, force: bool) -> Option<&Path> {
        self.record.as_deref().filter(|dir| !force && dir.join("meta.json").exists())
    }
}

/// Readies `out` for a run, a merge or a study, by the one rule every front end follows:
/// refused if it is an empty path, or something other than a folder; refused if it holds
/// another run's results or checkpoints (`summary.json`, `episodes.csv`, `checkpoints/`,
/// `report.md`), unless the run continues it (`resume`: whatever checkpoints are there) or
/// replaces it (`force`, and then
/// the old checkpoints go; the old results stay until the new ones replace them). `what`
/// names what may be there ("another run"). An occupied folder is its own answer, so each
/// front end can name its own remedies.
pub fn prepare_out(out: &Path, resume: bool, force: bool, what: &str) -> Result<(), OutRefusal> {
    if out.as_os_str().is_empty() {
        return Err(OutRefusal::Refused(Refusal::new("out", "an empty path: name the results folder")));
    }
    if out.exists() && !out.is_dir() {
        return Err(OutRefusal::Refused(Refusal::new("out", format!("{} is not a folder", out.display()))));
    }
    if resume || !results::holds_a_run(out) {
        return Ok(());
    }
    if !force {
        return Err(OutRefusal::Occupied(format!("{} holds {what} (summary.json, episodes.csv or checkpoints/)", out.display())));
    }
    let cp = out.join("checkpoints");
    if cp.is_dir() {
        std::fs::remove_dir_all(&cp).map_err(|e| OutRefusal::Refused(Refusal::new("out", format!("removing {}: {e}", cp.display()))))?;
    }
    Ok(())
}

/// Why [`prepare_out`] refused a results folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OutRefusal {
    /// It holds another run (what, where): continuing or replacing it are the front end's
    /// own words (`--resume`, `--force`, `force=True`).
    Occupied(String),
    /// Anything else.
    Refused(Refusal),
}

/// What a shard of a study leaves beside its results (`shard.json`): the run whole, for
/// [`merge_shards`].
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// The scene file.
    pub scene: PathBuf,
    /// The whole study's roll-outs (the shard runs part of them).
    #[serde(default)]
    pub study_rollouts: usize,
    /// [`study_fingerprint`] of the study the shard is part of.
    #[serde(default)]
    pub fingerprint: String,
    /// Wall-clock seconds of the shard.
    pub wall_s: f64,
    /// The shard's run.
    pub run: RunResult,
}

/// What a study's results depend on, as a SHA-256: the composed scene (every include
/// resolved) and its backend, the food types' descriptors as the feed resolved them (compiled
/// in or run-time plugins, overrides applied), their learners, the algorithm, seed, episodes
/// and roll-outs, and this liftcell's version. Shards of one study share it; a scene edited
/// between shards, another plugin or another liftcell gives another.
pub fn study_fingerprint(scene: &Scene, feed: &[FeedType], algorithm: Algorithm, seed: u64, episodes: usize, rollouts: usize) -> String {
    use sha2::Digest as _;
    let mut h = sha2::Sha256::new();
    for part in [scene.composed.text.as_str(), scene.backend.as_ron(), algorithm.cli_name(), env!("CARGO_PKG_VERSION")] {
        h.update(part.as_bytes());
        h.update([0]);
    }
    h.update(format!("{seed}\0{episodes}\0{rollouts}\0").as_bytes());
    for t in feed {
        h.update(serde_json::to_string(&(&t.spec, t.weight, &t.learner)).unwrap_or_default().as_bytes());
        h.update([0]);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The file a shard writes beside its results.
pub const SHARD_FILE: &str = "shard.json";

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io { path: path.to_owned(), source }
}

/// Runs `study` on the scene's backend and writes `episodes.csv`, `summary.json`,
/// `skipped.csv`, `learners/` and the success plots into `out` (all or nothing); returns the
/// run and its summary. `progress(rollout)` is called after every finished episode.
pub fn run_study(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    study: &Study,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(RunResult, Summary), StudyError> {
    study.check()?;
    study.check_resume(out)?;
    let mut backend = crate::installer(scene, feed, study.algorithm)?;
    if let Some(dir) = &study.record {
        let meta = RecordingMeta {
            scene: std::fs::canonicalize(&scene.source).unwrap_or_else(|_| scene.source.clone()),
            algorithm: study.algorithm.cli_name().to_owned(),
            seed: study.seed,
            rollout: 0,
            episodes: study.episodes,
            only_episodes: study.record_episodes.clone(),
        };
        let mut recorder = Recorder::create(dir, &meta).map_err(io(dir))?;
        let urdf = scene.urdf_path();
        if let (Ok(k), Ok(shapes)) = (liftcell_core::kinematics::HandKinematics::cached(&urdf), liftcell_core::kinematics::link_shapes(&urdf)) {
            recorder = recorder.with_kinematics(k, shapes.into_iter().map(|s| s.name).collect());
        }
        let recorder = std::sync::Mutex::new(Some(recorder));
        *backend = backend.and_then(move |app: &mut bevy_app::App| {
            // Roll-out 0's cell only (the others run beside it, in any order).
            if app.world().resource::<liftcell_core::episode::EpisodeLog>().rollout != 0 {
                return;
            }
            if let Some(r) = recorder.lock().ok().and_then(|mut r| r.take()) {
                install_recorder(app, r);
            }
        });
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let start = Instant::now();
    let Study { algorithm, rollouts, episodes, seed, .. } = *study;
    // `study.check()` above refused resuming without checkpoints.
    let cp = study.checkpoints.then(|| Checkpoints { dir: out.join("checkpoints"), resume: study.resume });
    let range = study.rollout_range.clone().unwrap_or(0..rollouts);
    let result = rollouts::RolloutPlan { scene, feed, algorithm, episodes, seed, backend: &backend }.range(range, progress, cp.as_ref())?;
    let wall_s = start.elapsed().as_secs_f64();
    if study.rollout_range.is_some() {
        // A shard leaves its run whole beside its results, for `merge_shards`.
        results::write_staged(out, |dir| {
            results::write_json_atomic(
                &dir.join(SHARD_FILE),
                &Shard {
                    scene: scene.source.clone(),
                    study_rollouts: study.rollouts,
                    fingerprint: study_fingerprint(scene, feed, study.algorithm, study.seed, study.episodes, study.rollouts),
                    wall_s,
                    run: result.clone(),
                },
            )
        })?;
    }
    let summary = results::write_run_outputs(out, scene, feed, &result, wall_s)?;
    Ok((result, summary))
}

/// What `liftcell experiment` compares: algorithms × seeds, each a study of `rollouts` ×
/// `episodes` (the seeds from [`experiment_seeds`]).
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The algorithms, in the report's order.
    pub algorithms: Vec<Algorithm>,
    /// Roll-outs per study.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Continue each study from its checkpoints where they exist.
    pub resume: bool,
}

/// Runs each of `plan.algorithms` as [`run_study`] would, once per seed of `seeds` (into
/// `OUT/ALGORITHM/`, or `OUT/ALGORITHM/seed-S/` when there are several seeds; with
/// checkpoints, resumed where `resume` and they exist), then the experiment's figures, the
/// claims table and `report.md` in `out`, every seed's roll-outs pooled; returns each
/// algorithm's pooled summary and the report's text. `progress(study index)` is called after every episode, a study being one
/// (algorithm, seed) pair in algorithm-major order.
pub fn run_experiment(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    plan: &Experiment,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ExperimentReport, StudyError> {
    let Experiment { algorithms, rollouts, episodes, seeds, resume } = plan;
    let (rollouts, episodes, resume) = (*rollouts, *episodes, *resume);
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut runs = Vec::new();
    let mut per_seed: Vec<Vec<RunResult>> = Vec::new();
    let mut summaries = Vec::new();
    for (i, &algorithm) in algorithms.iter().enumerate() {
        let mut these = Vec::new();
        let mut wall_s = 0.0;
        for (k, &seed) in seeds.iter().enumerate() {
            let dir = study_dir(out, algorithm, seed, seeds.len());
            let resume = resume && dir.join("checkpoints").is_dir();
            let study = Study { algorithm, rollouts, episodes, seed, checkpoints: true, resume, record: None, record_episodes: None, rollout_range: None };
            let (result, summary) = run_study(scene, feed, &study, &dir, &|_| progress(i * seeds.len() + k))?;
            wall_s += summary.wall_s;
            these.push(result);
        }
        let pooled = rollouts::pool_seeds(&these);
        let mut summary = rollouts::summarise(&pooled, scene.experiment.success_window, wall_s);
        summary.reference = scene.experiment.reference.clone();
        summaries.push(summary);
        runs.push(pooled);
        per_seed.push(these);
    }
    let protocol = scene.experiment.protocol;
    let pools: Vec<crate::claims::Rollouts<'_>> = per_seed.iter().filter_map(|r| crate::claims::Rollouts::of(&r.iter().collect::<Vec<_>>())).collect();
    let claims = crate::claims::claims(&pools, protocol, scene.experiment.success_window, crate::claims::RESAMPLES);
    let report = results::write_staged(out, |dir| {
        let figures = results::write_experiment_figures(dir, &runs, scene.experiment.success_window)?;
        results::write_json_atomic(&dir.join("claims.json"), &claims)?;
        results::write_report(&dir.join("report.md"), scene, seeds, &summaries, &claims, &figures)
    })?;
    Ok(ExperimentReport { summaries, report })
}

/// What an experiment gives back besides its files: each algorithm's pooled summary and the
/// text of `report.md`.
#[derive(Debug, Clone)]
pub struct ExperimentReport {
    /// Each algorithm's summary, every seed's roll-outs pooled.
    pub summaries: Vec<Summary>,
    /// `report.md`.
    pub report: String,
}

/// The seeds of an experiment of `n` seeds from `first`, checked with its size (`algorithms`
/// × `n` studies of `rollouts` × `episodes`): the seed count within its bound, the whole
/// within the study limit, and no seed past the largest.
pub fn experiment_seeds(first: u64, n: usize, algorithms: usize, rollouts: usize, episodes: usize) -> Result<Vec<u64>, Refusal> {
    if let Some(m) = liftcell_core::limits::SEEDS.check_count(n as u64) {
        return Err(Refusal::new("seeds", m));
    }
    if let Some(m) = liftcell_core::limits::check_study_size((rollouts * n * algorithms) as u64, episodes as u64) {
        return Err(Refusal::new("seeds", format!("{n}: {m}")));
    }
    (0..n as u64)
        .map(|k| first.checked_add(k))
        .collect::<Option<Vec<u64>>>()
        .ok_or_else(|| Refusal::new("seed", format!("{first} with {n} seeds runs past the largest seed")))
}

/// Where one (algorithm, seed) study of an experiment writes: `OUT/ALGORITHM/` for a
/// one-seed experiment, `OUT/ALGORITHM/seed-S/` otherwise.
pub fn study_dir(out: &Path, algorithm: Algorithm, seed: u64, seeds: usize) -> PathBuf {
    let dir = out.join(algorithm.cli_name());
    if seeds > 1 { dir.join(format!("seed-{seed}")) } else { dir }
}

/// Merges the shards of one study (`run --rollout-range A..B` into each of `dirs`) into
/// `out`: the files the whole study writes, `episodes.csv` byte for byte and `summary.json`
/// but for its wall time (the shards' sum). Returns the merged run's summary.
pub fn merge_shards(dirs: &[PathBuf], out: &Path, load: SceneLoader) -> Result<Summary, StudyError> {
    let mut shards = Vec::new();
    for d in dirs {
        let path = d.join(SHARD_FILE);
        let text = liftcell_core::record::read_bounded(&path, liftcell_core::record::MAX_RECORDING_FILE_BYTES)
            .map_err(|e| StudyError::Shards(format!("{e} (write shards with `run --rollout-range A..B`)")))?;
        let shard: Shard = serde_json::from_str(&text).map_err(|e| StudyError::Shards(format!("{}: {e}", path.display())))?;
        shards.push(shard);
    }
    let scene_path = shards.first().map(|s| s.scene.clone()).ok_or_else(|| StudyError::Shards("nothing to merge: name the shards' folders".into()))?;
    if let Some(other) = shards.iter().find(|s| s.scene != scene_path) {
        return Err(StudyError::Shards(format!("the shards are of different scenes: {} and {}", scene_path.display(), other.scene.display())));
    }
    // Every shard is checked against itself and against the study it names before any is
    // trusted: a hand-edited or truncated shard.json is refused, never merged.
    let first = &shards[0];
    for (d, s) in dirs.iter().zip(&shards) {
        let at = |m: String| format!("{}: {m}", d.join(SHARD_FILE).display());
        if s.fingerprint.is_empty() || s.study_rollouts == 0 {
            return Err(StudyError::Shards(at("written by an older liftcell (no study size or fingerprint): run the shard again".into())));
        }
        if (s.study_rollouts, &s.fingerprint) != (first.study_rollouts, &first.fingerprint) {
            return Err(StudyError::Shards(at(format!(
                "another study than {}'s: the scene, its plugins, the algorithm, seed, size or liftcell differ",
                dirs[0].display()
            ))));
        }
        if !(s.wall_s.is_finite() && s.wall_s >= 0.0) {
            return Err(StudyError::Shards(at(format!("wall_s {} is not a duration", s.wall_s))));
        }
        s.run.check(s.study_rollouts).map_err(|e| StudyError::Shards(at(e)))?;
    }
    let study_rollouts = first.study_rollouts;
    let shards_fingerprint = first.fingerprint.clone();
    let wall_s: f64 = shards.iter().map(|s| s.wall_s).sum();
    let merged = rollouts::merge_runs(shards.into_iter().map(|s| s.run).collect()).map_err(StudyError::Shards)?;
    if merged.rollouts != study_rollouts {
        return Err(StudyError::Shards(format!("roll-outs {}..{study_rollouts} are missing: the study has {study_rollouts} roll-outs", merged.rollouts)));
    }
    let (scene, feed) = load(&scene_path)?;
    let now = study_fingerprint(&scene, &feed, merged.algorithm, merged.seed, merged.episodes, study_rollouts);
    if now != shards_fingerprint {
        return Err(StudyError::Shards(format!(
            "{} (or a food type's plugin, or liftcell) has changed since the shards ran: run them again",
            scene_path.display()
        )));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    results::write_run_outputs(out, &scene, &feed, &merged, wall_s)
}

/// How a front end reads a scene and its feed: the CLI probes run-time plugins in a child
/// process first (`liftcell::load_scene`), Python loads them in its own
/// ([`crate::load_scene_unprobed`]).
pub type SceneLoader = fn(&Path) -> Result<(Scene, Vec<FeedType>), liftcell_core::error::SceneError>;

/// What a replay found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayReport {
    /// Ticks in the recording.
    pub recorded_ticks: usize,
    /// Ticks the cell ran and compared.
    pub replayed_ticks: usize,
    /// The recording holds every depth frame it names.
    pub complete: bool,
    /// Depth frames named but missing.
    pub missing_frames: Vec<String>,
    /// The replayed episodes.
    pub episodes: Vec<serde_json::Value>,
    /// Every tick compared, every frame there, and no difference.
    pub identical: bool,
    /// How many differences.
    pub mismatches: usize,
    /// The first five.
    pub first_mismatches: Vec<Mismatch>,
    /// Why the recording cannot be replayed whole (cut short, empty), if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Re-runs the controller and learner of a recording (`run --record`) on its recorded sensor
/// frames and compares every command. A recording cut short or empty is reported as not
/// identical, with the reason (a check that cannot fail is no check); an error when it is
/// unreadable or its scene no longer loads.
pub fn replay_recording(recording: &Path, load: SceneLoader) -> Result<ReplayReport, StudyError> {
    let (meta, ticks) = liftcell_core::record::read_recording(recording)?;
    if let Some(only) = &meta.only_episodes {
        return Err(StudyError::Recording(format!(
            "{}: this recording holds episodes {} of roll-out 0 only (`run --record-episodes`): replay needs a whole roll-out (`run --record` with one roll-out); `liftcell view` and `liftcell export` read it",
            recording.display(),
            only.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
        )));
    }
    if let Err(why) = liftcell_core::record::check_complete(recording, ticks.len()) {
        return Ok(ReplayReport {
            recorded_ticks: ticks.len(),
            replayed_ticks: 0,
            complete: false,
            missing_frames: Vec::new(),
            episodes: Vec::new(),
            identical: false,
            mismatches: 0,
            first_mismatches: Vec::new(),
            error: Some(why.to_string()),
        });
    }
    let (s, feed) = load(&meta.scene)?;
    let s = Arc::new(s);
    let algorithm =
        Algorithm::from_cli_name(&meta.algorithm).ok_or_else(|| StudyError::Recording(format!("recording: unknown algorithm `{}`", meta.algorithm)))?;
    let n_ticks = ticks.len();
    let plugin = ReplayPlugin::new(recording, ticks);
    // The recorded backend's gravity, so the minimal forces are those of the run.
    let gravity = crate::backends().installer(&s)?.gravity_m_s2;
    let installer = BackendInstaller::new(move |app: &mut bevy_app::App| {
        app.add_plugins(plugin.clone());
    })
    .with_gravity(gravity);
    let mut types = feed.clone();
    types.iter_mut().for_each(|t| t.learner.settings.algorithm = algorithm);
    let policies = rollouts::fresh_policies(algorithm, &types);
    let cell_feed = FoodFeed::new(types, s.food.order);
    let mut app = CellBuilder::new(s.clone(), cell_feed, policies).rollout(meta.rollout).episodes(meta.episodes).seed(meta.seed).build(&installer);
    let records: Vec<EpisodeRecord> = run_cell(&mut app, |_| {});
    let r = app.world().resource::<Replay>();
    Ok(ReplayReport {
        recorded_ticks: n_ticks,
        replayed_ticks: r.compared,
        complete: r.missing_frames.is_empty(),
        missing_frames: r.missing_frames.clone(),
        episodes: records
            .iter()
            .map(|e| serde_json::json!({ "episode": e.episode, "initial_action": e.initial_action, "features": e.features, "success": e.success }))
            .collect(),
        identical: r.mismatches.is_empty() && r.compared == n_ticks && r.missing_frames.is_empty(),
        mismatches: r.mismatches.len(),
        first_mismatches: r.mismatches.iter().take(5).cloned().collect(),
        error: None,
    })
}
