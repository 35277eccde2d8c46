//! Studies as the CLI runs them, for any front end (the CLI, a Python binding): one algorithm's
//! roll-outs with checkpoints and an optional recording, written into a folder
//! ([`run_study`]); several algorithms with the study's figures and report
//! ([`run_experiment`]); and the replay of a recording against the controller and learner
//! ([`replay_recording`]). Progress is reported through callbacks; nothing here prints.

use crate::results;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{EpisodeRecord, FoodFeed, build_cell, run_cell};
use liftcell_core::error::CellError;
use liftcell_core::experiment::{self, Checkpoints, RunResult, Summary};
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
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CellError + '_ {
    move |source| CellError::Io { path: path.to_owned(), source }
}

/// Runs `study` on the scene's backend and writes `episodes.csv`, `summary.json`,
/// `skipped.csv`, `learners/` and the success plots into `out` (all or nothing); returns the
/// run and its summary. `progress(rollout)` is called after every finished episode.
pub fn run_study(scene: &Arc<Scene>, feed: &[FeedType], study: &Study, out: &Path, progress: &(dyn Fn(usize) + Sync)) -> Result<(RunResult, Summary), CellError> {
    let mut backend = crate::backends().installer(scene).map_err(CellError::Backend)?;
    if let Some(dir) = &study.record {
        if study.rollouts != 1 && study.record_episodes.is_none() {
            return Err(CellError::Backend("a whole recording holds one roll-out: run it with one, or choose episodes of roll-out 0 to record".into()));
        }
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
        backend = Box::new(backend.and_then(move |app: &mut bevy_app::App| {
            // Roll-out 0's cell only (the others run beside it, in any order).
            if app.world().resource::<liftcell_core::cell::EpisodeLog>().rollout != 0 {
                return;
            }
            if let Some(r) = recorder.lock().ok().and_then(|mut r| r.take()) {
                install_recorder(app, r);
            }
        }));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let start = Instant::now();
    let Study { algorithm, rollouts, episodes, seed, .. } = *study;
    let result = if study.checkpoints {
        let dir = out.join("checkpoints");
        if study.resume && !dir.is_dir() {
            return Err(CellError::Checkpoint(format!("no checkpoints in {} to resume from (run without resuming first)", dir.display())));
        }
        let cp = Checkpoints { dir, resume: study.resume };
        experiment::run_rollouts_checkpointed(scene, feed, algorithm, rollouts, episodes, seed, &backend, progress, &cp)?
    } else {
        if study.resume {
            return Err(CellError::Checkpoint("resuming needs the checkpoints this study does not write".into()));
        }
        experiment::run_rollouts(scene, feed, algorithm, rollouts, episodes, seed, &backend, progress)
    };
    let summary = results::write_run_outputs(out, scene, feed, &result, start.elapsed().as_secs_f64())?;
    Ok((result, summary))
}

/// Runs each of `algorithms` as [`run_study`] would (into `OUT/ALGORITHM/`, with checkpoints,
/// resumed where `resume` and they exist), then the study's figures and `report.md` in
/// `out`; returns the summaries. `progress(algorithm index)` is called after every episode.
#[allow(clippy::too_many_arguments)]
pub fn run_experiment(
    scene: &Arc<Scene>,
    feed: &[FeedType],
    algorithms: &[Algorithm],
    rollouts: usize,
    episodes: usize,
    seed: u64,
    resume: bool,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Summary>, CellError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut runs = Vec::new();
    let mut summaries = Vec::new();
    for (i, &algorithm) in algorithms.iter().enumerate() {
        let dir = out.join(algorithm.cli_name());
        let resume = resume && dir.join("checkpoints").is_dir();
        let study = Study { algorithm, rollouts, episodes, seed, checkpoints: true, resume, record: None, record_episodes: None };
        let (result, summary) = run_study(scene, feed, &study, &dir, &|_| progress(i))?;
        summaries.push(summary);
        runs.push(result);
    }
    results::write_staged(out, |dir| {
        let figures = results::write_study_figures(dir, &runs, scene.experiment.success_window)?;
        results::write_report(&dir.join("report.md"), scene, &summaries, &figures)
    })?;
    Ok(summaries)
}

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
pub fn replay_recording(recording: &Path) -> Result<ReplayReport, String> {
    let (meta, ticks) = liftcell_core::record::read_recording(recording)?;
    if let Some(only) = &meta.only_episodes {
        return Err(format!(
            "{}: this recording holds episodes {} of roll-out 0 only (`run --record-episodes`): replay needs a whole roll-out (`run --record` with one roll-out); `liftcell view` and `liftcell export` read it",
            recording.display(),
            only.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
        ));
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
            error: Some(why),
        });
    }
    let (s, feed) = crate::load_scene(&meta.scene).map_err(|e| e.to_string())?;
    let s = Arc::new(s);
    let algorithm = Algorithm::from_cli_name(&meta.algorithm).ok_or_else(|| format!("recording: unknown algorithm `{}`", meta.algorithm))?;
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
    let policies = experiment::fresh_policies(algorithm, &types);
    let cell_feed = FoodFeed::new(types, s.food.order);
    let mut app = build_cell(s.clone(), cell_feed, policies, meta.rollout, meta.episodes, meta.seed, &installer);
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
