//! `liftcell._liftcell`: the compiled half of the Python package. A scene loads as in the CLI
//! (the compiled-in backends and foods, run-time plugins probed the same way); a [`PyCell`]
//! is one roll-out's cell on the scene's backend, stepped one 30 Hz control tick at a time
//! with the desired force given from Python; [`run`] is `liftcell run`. The pure-Python half
//! (`liftcell/`) builds the Gymnasium environments on these.

use bevy_app::App;
use liftcell_core::afferents::Afferents;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{self, EpisodeLog, EpisodeState, FoodFeed, ForcePolicy, Hand, Learner, build_cell};
use liftcell_core::control::{GraspController, Phase};
use liftcell_core::hand::{JointState, TactileFrame};
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

create_exception!(_liftcell, SceneError, PyException, "A scene file that cannot be used: every problem, one `file:line:col: message` line each.");

/// A loaded, checked scene and its resolved feed.
#[pyclass(name = "Scene", module = "liftcell._liftcell", frozen)]
struct PyScene {
    scene: Arc<Scene>,
    feed: Vec<FeedType>,
}

#[pymethods]
impl PyScene {
    /// The scene's name.
    #[getter]
    fn name(&self) -> String {
        self.scene.name.clone()
    }

    /// The scene file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.scene.source.clone()
    }

    /// The food types of the feed, in order.
    #[getter]
    fn food_types(&self) -> Vec<String> {
        self.feed.iter().map(|t| t.spec.name.clone()).collect()
    }

    /// The control rate, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.scene.controller.rate_hz
    }

    /// The scene's study: `(rollouts, episodes, seed)`.
    #[getter]
    fn experiment(&self) -> (usize, usize, u64) {
        (self.scene.experiment.rollouts, self.scene.experiment.episodes, self.scene.experiment.seed)
    }

    /// The learner's ranges of food type `food` as JSON (actions, features, grasp force and
    /// disturbance discretisations) and its largest force, N.
    fn learning_json(&self, food: &str) -> PyResult<(String, f64)> {
        let t = self.food(food)?;
        Ok((serde_json::to_string(&t.spec.learning).map_err(|e| PyValueError::new_err(e.to_string()))?, t.spec.max_grasp_force_n))
    }

    fn __repr__(&self) -> String {
        format!("Scene({:?}, {})", self.scene.name, self.scene.source.display())
    }
}

impl PyScene {
    fn food_or_first(&self, food: Option<&str>) -> PyResult<FeedType> {
        match food {
            Some(f) => self.food(f).cloned(),
            None => self.feed.first().cloned().ok_or_else(|| PyValueError::new_err("the scene's feed is empty")),
        }
    }

    fn food(&self, food: &str) -> PyResult<&FeedType> {
        self.feed.iter().find(|t| t.spec.name == food).ok_or_else(|| {
            PyValueError::new_err(format!("the scene feeds {}, not `{food}`", self.feed.iter().map(|t| t.spec.name.as_str()).collect::<Vec<_>>().join(", ")))
        })
    }
}

/// Reads and checks a scene as `liftcell check` does; raises `SceneError` with every problem.
/// Run-time food plugins load into this process (the CLI's crash-safe probe runs the
/// `liftcell` executable, which a Python process is not); they are found by path, beside the
/// Python executable, or in `LIFTCELL_PLUGIN_PATH`.
#[pyfunction]
fn load_scene(path: PathBuf) -> PyResult<PyScene> {
    match liftcell::load_scene_unprobed(&path) {
        Ok((scene, feed)) => Ok(PyScene { scene: Arc::new(scene), feed }),
        Err(e) => Err(SceneError::new_err(e.to_string())),
    }
}

/// One roll-out's cell and how many of its episodes Python has seen end: what [`PyCell`] and
/// each worker of [`PyVecCell`] drive.
struct CellCore {
    app: App,
    episodes_done: usize,
    /// The cell's own LIFT learner chooses the forces (else the force comes from Python).
    learns: bool,
}

/// What a step gives Python: the observation as JSON, and the finished episode's record as
/// JSON when it ended on this step.
type Step = (String, Option<String>);

fn hand<C: bevy_ecs::component::Component>(app: &mut App) -> &C {
    let w = app.world_mut();
    let e = w.query_filtered::<bevy_ecs::entity::Entity, bevy_ecs::query::With<Hand>>().single(w).expect("the cell has one hand");
    w.get::<C>(e).expect("the hand has its components")
}

impl CellCore {
    fn new(scene: &Arc<Scene>, t: FeedType, seed: u64, rollout: usize, episodes: usize, learns: bool) -> Result<Self, String> {
        let backend: Box<BackendInstaller> = liftcell::backends().installer(scene)?;
        let policy = if learns {
            let mut config = t.learner.clone();
            config.settings.algorithm = Algorithm::Lift;
            ForcePolicy::Learn(liftcell_core::learn::GraspLearner::new(config))
        } else {
            ForcePolicy::Fixed { force_n: 0.0 }
        };
        let feed = FoodFeed::new(vec![t], scene.food.order);
        let app = build_cell(scene.clone(), feed, vec![policy], rollout, episodes, seed, &backend);
        Ok(Self { app, episodes_done: 0, learns })
    }

    /// The episode's initial action is `a0` (the cell's learner adapts from it).
    fn choose_initial(&mut self, a0: usize) -> Result<f64, String> {
        let w = self.app.world_mut();
        let mut learner = w.query::<&mut Learner>().iter_mut(w).next().ok_or("the cell has no learner")?;
        let Some(ForcePolicy::Learn(l)) = learner.0.first_mut() else { return Err("the cell does not learn (Cell(..., learns=True))".into()) };
        l.choose_initial(a0);
        let force = l.config().actions.force_n(a0.min(l.config().actions.n - 1));
        let mut e = w.resource_mut::<EpisodeState>();
        e.desired_force_n = force;
        e.initial_force_n = force;
        Ok(force)
    }

    /// One control tick with the forces the cell's own learner picks.
    fn advance(&mut self) -> Result<Step, String> {
        self.app.update();
        let record = self.finished();
        Ok((self.observation(), record))
    }

    fn set_force(&mut self, force_n: f64) {
        if self.learns {
            return;
        }
        let w = self.app.world_mut();
        if let Some(mut learner) = w.query::<&mut Learner>().iter_mut(w).next() {
            for p in learner.0.iter_mut() {
                *p = ForcePolicy::Fixed { force_n };
            }
        }
        let holding = w.query::<&GraspController>().iter(w).next().is_some_and(|c| c.phase == Phase::Holding);
        if holding {
            w.resource_mut::<EpisodeState>().desired_force_n = force_n;
        }
    }

    fn phase(&mut self) -> Phase {
        hand::<GraspController>(&mut self.app).phase
    }

    fn finished(&mut self) -> Option<String> {
        let log = self.app.world().resource::<EpisodeLog>();
        if log.records.len() > self.episodes_done {
            self.episodes_done = log.records.len();
            log.records.last().map(|r| serde_json::to_string(r).unwrap_or_default())
        } else {
            None
        }
    }

    fn stopped(&self) -> String {
        self.app.world().resource::<EpisodeLog>().stopped.clone().unwrap_or_else(|| "every episode of the cell has run".into())
    }

    /// Ticks until `ready` (or the episode ends, or the cell has no episode left).
    fn run_until(&mut self, mut ready: impl FnMut(&mut Self) -> bool) -> Result<Step, String> {
        for _ in 0..100_000 {
            self.app.update();
            if let Some(r) = self.finished() {
                return Ok((self.observation(), Some(r)));
            }
            if self.app.world().resource::<EpisodeState>().done {
                return Err(self.stopped());
            }
            if ready(self) {
                return Ok((self.observation(), None));
            }
        }
        Err("the episode did not start within 100,000 ticks".into())
    }

    fn reset(&mut self, initial_force: f64) -> Result<Step, String> {
        self.set_force(initial_force);
        self.run_until(|c| c.phase() == Phase::Holding)
    }

    fn begin(&mut self) -> Result<Step, String> {
        let start = self.app.world().resource::<EpisodeState>().index;
        self.run_until(|c| {
            let e = c.app.world().resource::<EpisodeState>();
            let ready = e.index == start && e.sample.is_some() && !e.features_pending;
            ready && c.phase() == Phase::Closing
        })
    }

    fn tick(&mut self, force: f64) -> Result<Step, String> {
        if !force.is_finite() {
            return Err(format!("the desired force must be finite, got {force}"));
        }
        self.set_force(force);
        self.app.update();
        let record = self.finished();
        Ok((self.observation(), record))
    }

    fn observation(&mut self) -> String {
        let episode = self.app.world().resource::<EpisodeState>().clone();
        let fault = self.app.world().resource::<liftcell_core::backend::BackendFault>().0.clone();
        let gravity = self.app.world().resource::<liftcell_core::backend::Gravity>().0;
        let a = hand::<Afferents>(&mut self.app).clone();
        let texels = hand::<TactileFrame>(&mut self.app).pads.clone();
        let j = hand::<JointState>(&mut self.app).clone();
        let c = hand::<GraspController>(&mut self.app).clone();
        let min_force = episode.sample.as_ref().map(|s| cell::friction_limit_n(s.mass_kg, s.friction, 0.0, gravity));
        serde_json::json!({
            "episode": episode.index,
            "features": episode.features,
            "desired_force_n": episode.desired_force_n,
            "grasp_force_n": a.grasp_force_n,
            "disturbance_n": a.disturbance_n,
            "left_force_n": a.left_force_n,
            "right_force_n": a.right_force_n,
            "contacts": [a.left_contact, a.right_contact],
            "texels": texels,
            "position_rad": j.position_rad,
            "velocity_rad_s": j.velocity_rad_s,
            "phase": format!("{:?}", c.phase),
            "loaded": c.load_released,
            "peak_pressure_kpa": episode.peak_pressure_kpa,
            "min_force_parallel_n": min_force,
            "fault": fault,
        })
        .to_string()
    }
}

/// One roll-out's cell: the scene's backend, one food type, the desired force set from Python.
#[pyclass(name = "Cell", module = "liftcell._liftcell", unsendable)]
struct PyCell(CellCore);

#[pymethods]
impl PyCell {
    /// A cell of `scene` for roll-out `rollout` of seed `seed` (the same streams as `liftcell
    /// run`), feeding only `food` (default: the feed's first type), for `episodes` episodes.
    #[new]
    #[pyo3(signature = (scene, seed = 0, rollout = 0, food = None, episodes = 1_000_000, learns = false))]
    fn new(scene: &PyScene, seed: u64, rollout: usize, food: Option<&str>, episodes: usize, learns: bool) -> PyResult<Self> {
        let t = scene.food_or_first(food)?;
        CellCore::new(&scene.scene, t, seed, rollout, episodes, learns).map(Self).map_err(PyValueError::new_err)
    }

    /// With `learns=True`: this episode's initial action is `a0`; returns its force, N.
    fn choose_initial(&mut self, a0: usize) -> PyResult<f64> {
        self.0.choose_initial(a0).map_err(PyValueError::new_err)
    }

    /// With `learns=True`: one control tick at the force the cell's LIFT inner loop picks.
    fn advance(&mut self) -> PyResult<Step> {
        self.0.advance().map_err(PyValueError::new_err)
    }

    /// Starts the next episode with `initial_force` (N) and runs it until the pads grip
    /// (phase `Holding`) or the episode ends without a grip.
    fn reset(&mut self, initial_force: f64) -> PyResult<Step> {
        self.0.reset(initial_force).map_err(PyValueError::new_err)
    }

    /// Starts the next episode and runs it until its object's features are known (the hand
    /// still closing, no force applied yet).
    fn begin(&mut self) -> PyResult<Step> {
        self.0.begin().map_err(PyValueError::new_err)
    }

    /// One control tick with desired force `force` (N).
    fn tick(&mut self, force: f64) -> PyResult<Step> {
        self.0.tick(force).map_err(PyValueError::new_err)
    }

    /// The cell's state now, as JSON.
    fn observation(&mut self) -> String {
        self.0.observation()
    }
}

/// What a worker of [`PyVecCell`] is told to do.
enum Command {
    Reset(f64),
    Tick(f64),
    Observe,
}

/// `num_envs` cells, each owned by a thread of its own (a cell is not `Send`), stepped
/// together with the GIL released: roll-out streams `0..num_envs` of one seed.
#[pyclass(name = "VecCell", module = "liftcell._liftcell")]
struct PyVecCell {
    // A Mutex only to make the class `Sync` (a receiver is `Send`); one step holds them all.
    workers: Vec<std::sync::Mutex<Worker>>,
}

type Worker = (std::sync::mpsc::Sender<Command>, std::sync::mpsc::Receiver<Result<Step, String>>);

#[pymethods]
impl PyVecCell {
    #[new]
    #[pyo3(signature = (scene, num_envs, seed = 0, food = None))]
    fn new(py: Python<'_>, scene: &PyScene, num_envs: usize, seed: u64, food: Option<&str>) -> PyResult<Self> {
        if num_envs == 0 || num_envs > 1024 {
            return Err(PyValueError::new_err(format!("num_envs must be in 1..=1024, got {num_envs}")));
        }
        let t = scene.food_or_first(food)?;
        let mut workers = Vec::with_capacity(num_envs);
        let mut ready = Vec::with_capacity(num_envs);
        for r in 0..num_envs {
            let (tx, rx) = std::sync::mpsc::channel::<Command>();
            let (back_tx, back_rx) = std::sync::mpsc::channel::<Result<Step, String>>();
            let (scene, t) = (scene.scene.clone(), t.clone());
            let (ok_tx, ok_rx) = std::sync::mpsc::channel::<Result<(), String>>();
            std::thread::Builder::new()
                .name(format!("liftcell-cell-{r}"))
                .spawn(move || {
                    let mut cell = match CellCore::new(&scene, t, seed, r, 1_000_000, false) {
                        Ok(c) => {
                            let _ = ok_tx.send(Ok(()));
                            c
                        }
                        Err(e) => {
                            let _ = ok_tx.send(Err(e));
                            return;
                        }
                    };
                    while let Ok(cmd) = rx.recv() {
                        let reply = match cmd {
                            Command::Reset(f) => cell.reset(f),
                            Command::Tick(f) => cell.tick(f),
                            Command::Observe => Ok((cell.observation(), None)),
                        };
                        if back_tx.send(reply).is_err() {
                            break;
                        }
                    }
                })
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            workers.push(std::sync::Mutex::new((tx, back_rx)));
            ready.push(ok_rx);
        }
        py.detach(move || ready.iter().map(|r| r.recv().unwrap_or_else(|_| Err("a cell thread ended".into()))).collect::<Result<Vec<()>, String>>())
            .map_err(PyValueError::new_err)?;
        Ok(Self { workers })
    }

    /// One step of every cell: `(mode, force)` per cell — mode 0: one control tick at `force`;
    /// 1: start the cell's next episode at `force` and run it until the pads grip; 2: only
    /// observe. All cells run in parallel, the GIL released.
    fn step(&self, py: Python<'_>, commands: Vec<(u8, f64)>) -> PyResult<Vec<Step>> {
        if commands.len() != self.workers.len() {
            return Err(PyValueError::new_err(format!("{} commands for {} cells", commands.len(), self.workers.len())));
        }
        if let Some((_, f)) = commands.iter().find(|(_, f)| !f.is_finite()) {
            return Err(PyValueError::new_err(format!("the desired force must be finite, got {f}")));
        }
        if let Some((m, _)) = commands.iter().find(|(m, _)| *m > 2) {
            return Err(PyValueError::new_err(format!("mode {m}: expected 0 (tick), 1 (reset) or 2 (observe)")));
        }
        py.detach(|| {
            let workers: Vec<_> = self.workers.iter().map(|w| w.lock().unwrap_or_else(|p| p.into_inner())).collect();
            for (w, &(mode, f)) in workers.iter().zip(&commands) {
                let cmd = match mode {
                    0 => Command::Tick(f),
                    1 => Command::Reset(f),
                    _ => Command::Observe,
                };
                w.0.send(cmd).map_err(|_| "a cell thread ended".to_owned())?;
            }
            workers.iter().map(|w| w.1.recv().unwrap_or_else(|_| Err("a cell thread ended".into()))).collect::<Result<Vec<Step>, String>>()
        })
        .map_err(PyValueError::new_err)
    }

    /// The number of cells.
    fn __len__(&self) -> usize {
        self.workers.len()
    }
}

/// `liftcell run`: the scene's study of `algorithm` into `out` (episodes.csv, summary.json,
/// learners, plots); returns the summary as JSON. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (scene, algorithm = None, rollouts = None, episodes = None, seed = None, out = PathBuf::from("results"), rollout_range = None, record = None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scene: &PyScene,
    algorithm: Option<&str>,
    rollouts: Option<usize>,
    episodes: Option<usize>,
    seed: Option<u64>,
    out: PathBuf,
    rollout_range: Option<(usize, usize)>,
    record: Option<PathBuf>,
) -> PyResult<String> {
    let algorithm = match algorithm {
        Some(name) => Algorithm::from_cli_name(name).ok_or_else(|| PyValueError::new_err(format!("unknown algorithm `{name}`: lift, flat-qlambda, lift-no-assumptions, lift-cmaes or romano")))?,
        None => scene.scene.learner.algorithm,
    };
    let e = &scene.scene.experiment;
    let study = liftcell::study::Study {
        algorithm,
        rollouts: rollouts.unwrap_or(e.rollouts),
        episodes: episodes.unwrap_or(e.episodes),
        seed: seed.unwrap_or(e.seed),
        checkpoints: false,
        resume: false,
        record,
        record_episodes: None,
        rollout_range: rollout_range.map(|(a, b)| a..b),
    };
    if let Some(r) = &study.rollout_range
        && !(r.start < r.end && r.end <= study.rollouts)
    {
        return Err(PyValueError::new_err(format!("rollout_range {}..{} is not a non-empty part of 0..{}", r.start, r.end, study.rollouts)));
    }
    let (s, feed) = (scene.scene.clone(), scene.feed.clone());
    let summary = py.detach(move || liftcell::study::run_study(&s, &feed, &study, &out, &|_| {}).map(|(_, summary)| summary));
    let summary = summary.map_err(|e| PyValueError::new_err(e.to_string()))?;
    serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Merges the shards of a study (`run(..., rollout_range=(a, b))` into each folder) into `out`;
/// returns the summary as JSON.
#[pyfunction]
fn merge(py: Python<'_>, shards: Vec<PathBuf>, out: PathBuf) -> PyResult<String> {
    let summary = py.detach(move || liftcell::study::merge_shards(&shards, &out)).map_err(PyValueError::new_err)?;
    serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The vision pipeline on a reference and an object depth image (`width × height` little-endian
/// `u16` depths in mm, row-major, 0 = no reading) with pinhole intrinsics `(fx, fy, cx, cy)`
/// px and the default parameters (or `params`, a JSON object of `VisionParams` fields): the
/// objects found, largest first, as JSON — the same as `liftcell vision`.
#[pyfunction]
#[pyo3(signature = (reference, object, width, height, intrinsics, params = None))]
fn measure(py: Python<'_>, reference: &[u8], object: &[u8], width: usize, height: usize, intrinsics: (f64, f64, f64, f64), params: Option<&str>) -> PyResult<String> {
    use liftcell_core::vision::{DepthImage, Intrinsics, VisionParams, detect};
    let image = |bytes: &[u8], what: &str| -> PyResult<DepthImage> {
        if bytes.len() != 2 * width * height {
            return Err(PyValueError::new_err(format!("{what}: {} bytes for a {width} × {height} image of u16 (expected {})", bytes.len(), 2 * width * height)));
        }
        Ok(DepthImage { width, height, data: bytes.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect() })
    };
    let (r, o) = (image(reference, "reference")?, image(object, "object")?);
    let (fx, fy, cx, cy) = intrinsics;
    if ![fx, fy, cx, cy].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
        return Err(PyValueError::new_err(format!("intrinsics: expected finite fx, fy > 0 and cx, cy, got {intrinsics:?}")));
    }
    let p: VisionParams = match params {
        Some(text) => serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("params: {e}")))?,
        None => VisionParams::default(),
    };
    let k = Intrinsics { fx, fy, cx, cy };
    let found = py.detach(|| detect(&r, &o, &k, &p));
    match found {
        Ok(objects) => serde_json::to_string(&objects).map_err(|e| PyValueError::new_err(e.to_string())),
        Err(e) => Err(PyValueError::new_err(format!("vision: {e}"))),
    }
}

#[pymodule]
fn _liftcell(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<PyScene>()?;
    m.add_class::<PyCell>()?;
    m.add_class::<PyVecCell>()?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(measure, m)?)?;
    Ok(())
}
