//! One roll-out's cell driven from Python: [`CellCore`] ticks a cell built as `liftcell run`
//! builds it and reads its state into a [`Snapshot`]; [`PyCell`] is the low-level `Cell` class.

use bevy_app::SubApp;
use liftcell_core::afferents::Afferents;
use liftcell_core::backend::{BackendFault, BackendInstaller, Gravity};
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, Learner};
use liftcell_core::control::{GraspController, Phase};
use liftcell_core::episode::{EpisodeLog, EpisodeRecord, EpisodeState};
use liftcell_core::hand::{NUM_JOINTS, NUM_PADS, pad_cells};
use liftcell_core::learn::{ActionSpace, Algorithm, GraspLearner};
use liftcell_core::scene::{FeedType, Scene};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex};

use crate::PyScene;

/// The cell's state after a tick, as the hand's components and the episode hold it.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub episode: usize,
    pub features: Vec<f64>,
    pub desired_force_n: f64,
    pub afferents: Afferents,
    pub texels: [Vec<u16>; NUM_PADS],
    pub position_rad: [f64; NUM_JOINTS],
    pub velocity_rad_s: [f64; NUM_JOINTS],
    pub phase: Phase,
    pub loaded: bool,
    pub peak_pressure_kpa: f64,
    /// The friction limit of the object between parallel pads, N (no object: `None`).
    pub min_force_parallel_n: Option<f64>,
    pub fault: Option<String>,
}

/// What a tick gives: the state after it, and the finished episode's record when the episode
/// ended on this tick.
pub type Step = (Snapshot, Option<EpisodeRecord>);

/// One roll-out's cell and how many of its episodes Python has seen end. The cell is the main
/// `SubApp` of the cell's `App` (ticking it is what `App::update` does for an app without
/// sub-apps), which, unlike the `App` with its runner, may move between threads.
pub struct CellCore {
    app: SubApp,
    episodes_done: usize,
    /// The cell's own LIFT learner chooses the forces (else the force comes from Python).
    learns: bool,
    /// The food type's largest grasp force, N: a desired force is within [0, this].
    max_force_n: f64,
}

impl CellCore {
    pub fn new(scene: &Arc<Scene>, t: FeedType, seed: u64, rollout: usize, episodes: usize, learns: bool) -> Result<Self, String> {
        let backend: Box<BackendInstaller> = liftcell_study::backends().installer(scene).map_err(|e| e.to_string())?;
        let policy = if learns {
            let mut config = t.learner.clone();
            config.settings.algorithm = Algorithm::Lift;
            ForcePolicy::Learn(Box::new(GraspLearner::new(config)))
        } else {
            ForcePolicy::Fixed { force_n: 0.0 }
        };
        let max_force_n = t.spec.max_grasp_force_n;
        let feed = FoodFeed::new(vec![t], scene.food.order);
        let mut app = CellBuilder::new(scene.clone(), feed, vec![policy]).rollout(rollout).episodes(episodes).seed(seed).build(&backend);
        let app = std::mem::take(app.main_mut());
        Ok(Self { app, episodes_done: 0, learns, max_force_n })
    }

    /// The episode's initial action is `a0` (the cell's learner adapts from it).
    pub fn choose_initial(&mut self, a0: usize) -> Result<f64, String> {
        let w = self.app.world_mut();
        let mut learner = w.query::<&mut Learner>().iter_mut(w).next().ok_or("the cell has no learner")?;
        let Some(ForcePolicy::Learn(l)) = learner.0.first_mut() else { return Err("the cell does not learn (Cell(..., learns=True))".into()) };
        l.choose_initial(a0);
        let force = l.config().ranges.actions.force_n(a0.min(l.config().ranges.actions.n - 1));
        let mut e = w.resource_mut::<EpisodeState>();
        e.desired_force_n = force;
        e.initial_force_n = force;
        Ok(force)
    }

    /// One control tick with the forces the cell's own learner picks.
    pub fn advance(&mut self) -> Result<Step, String> {
        self.app.update();
        let record = self.finished();
        Ok((self.snapshot(), record))
    }

    /// A force from Python: finite and within [0, the food type's largest grasp force], as
    /// `liftcell trace --force` takes it.
    fn check_force(&self, what: &str, force_n: f64) -> Result<(), String> {
        match liftcell_core::limits::Range::new(0.0, self.max_force_n, "N").check(force_n) {
            Some(m) => Err(format!("{what}: {m}")),
            None => Ok(()),
        }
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
        // The controller alone: this runs every tick of `run_until`, and the whole hand state
        // would copy the six pads' texels each time.
        let w = self.app.world_mut();
        w.query_filtered::<&GraspController, bevy_ecs::query::With<liftcell_core::schedule::Hand>>()
            .single(w)
            .expect("the cell has one hand with its controller")
            .phase
    }

    fn finished(&mut self) -> Option<EpisodeRecord> {
        let log = self.app.world().resource::<EpisodeLog>();
        if log.records.len() > self.episodes_done {
            self.episodes_done = log.records.len();
            log.records.last().cloned()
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
                return Ok((self.snapshot(), Some(r)));
            }
            if self.app.world().resource::<EpisodeState>().done {
                return Err(self.stopped());
            }
            if ready(self) {
                return Ok((self.snapshot(), None));
            }
        }
        Err("the episode did not start within 100,000 ticks".into())
    }

    /// Starts the next episode at `initial_force` and runs it until the pads grip.
    pub fn reset(&mut self, initial_force: f64) -> Result<Step, String> {
        self.check_force("initial force", initial_force)?;
        self.set_force(initial_force);
        self.run_until(|c| c.phase() == Phase::Holding)
    }

    /// Starts the next episode and runs it until its features are known, the hand closing.
    pub fn begin(&mut self) -> Result<Step, String> {
        let start = self.app.world().resource::<EpisodeState>().index;
        self.run_until(|c| {
            let e = c.app.world().resource::<EpisodeState>();
            let ready = e.index == start && e.sample.is_some() && !e.features_pending;
            ready && c.phase() == Phase::Closing
        })
    }

    /// One control tick at desired force `force` (N).
    pub fn tick(&mut self, force: f64) -> Result<Step, String> {
        self.check_force("desired force", force)?;
        self.set_force(force);
        self.app.update();
        let record = self.finished();
        Ok((self.snapshot(), record))
    }

    /// The cell's state now.
    pub fn snapshot(&mut self) -> Snapshot {
        let h = liftcell_core::cell::hand_state(self.app.world_mut()).expect("the cell has one hand with its components");
        let w = self.app.world();
        let episode = w.resource::<EpisodeState>();
        let gravity = w.resource::<Gravity>().0;
        let (c, j) = (&h.controller, &h.joints);
        Snapshot {
            episode: episode.index,
            features: episode.features.clone(),
            desired_force_n: episode.desired_force_n,
            afferents: h.afferents,
            texels: h.tactile.pads,
            position_rad: j.position_rad,
            velocity_rad_s: j.velocity_rad_s,
            phase: c.phase,
            loaded: c.load_released,
            peak_pressure_kpa: episode.peak_pressure_kpa,
            min_force_parallel_n: episode.sample.as_ref().map(|s| liftcell_core::episode::friction_limit_n(s.mass_kg, s.friction, 0.0, gravity)),
            fault: w.resource::<BackendFault>().0.clone(),
        }
    }
}

impl Snapshot {
    /// The state as the keyword arguments of `liftcell.Observation`: numbers, and numpy arrays
    /// (the texels `uint16` in each pad's rows × columns grid).
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let a = &self.afferents;
        d.set_item("episode", self.episode)?;
        d.set_item("features", PyArray1::from_slice(py, &self.features))?;
        d.set_item("desired_force_n", self.desired_force_n)?;
        d.set_item("grasp_force_n", a.grasp_force_n)?;
        d.set_item("disturbance_n", a.disturbance_n)?;
        d.set_item("left_force_n", a.left_force_n)?;
        d.set_item("right_force_n", a.right_force_n)?;
        d.set_item("contacts", PyArray1::from_slice(py, &[a.left_contact, a.right_contact]))?;
        let pads = self
            .texels
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let (cols, rows) = pad_cells(i);
                PyArray1::from_slice(py, t).reshape([rows, cols])
            })
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("texels", pyo3::types::PyTuple::new(py, pads)?)?;
        d.set_item("position_rad", PyArray1::from_slice(py, &self.position_rad))?;
        d.set_item("velocity_rad_s", PyArray1::from_slice(py, &self.velocity_rad_s))?;
        d.set_item("phase", format!("{:?}", self.phase))?;
        d.set_item("loaded", self.loaded)?;
        d.set_item("peak_pressure_kpa", self.peak_pressure_kpa)?;
        d.set_item("min_force_parallel_n", self.min_force_parallel_n)?;
        d.set_item("fault", self.fault.clone())?;
        Ok(d)
    }
}

/// A finished episode's row of `episodes.csv` as a dict (the CSV's field names and values).
pub fn record_dict<'py>(py: Python<'py>, record: &EpisodeRecord) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(record).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// One roll-out's cell: the scene's backend, one food type, the desired force set from Python.
/// It ticks with the GIL released.
#[pyclass(name = "Cell", module = "liftcell._liftcell")]
pub struct PyCell {
    core: Mutex<CellCore>,
    /// The food type's force actions.
    actions: ActionSpace,
}

impl PyCell {
    fn with<'py>(&self, py: Python<'py>, f: impl FnOnce(&mut CellCore) -> Result<Step, String> + Send) -> PyResult<PyStep<'py>> {
        let step = py.detach(|| f(&mut self.core()));
        to_py(py, step)
    }

    fn core(&self) -> std::sync::MutexGuard<'_, CellCore> {
        self.core.lock().unwrap_or_else(|p| p.into_inner())
    }
}

type PyStep<'py> = (Bound<'py, PyDict>, Option<Bound<'py, PyAny>>);

fn to_py<'py>(py: Python<'py>, step: Result<Step, String>) -> PyResult<PyStep<'py>> {
    let (snapshot, record) = step.map_err(PyValueError::new_err)?;
    Ok((snapshot.to_dict(py)?, record.map(|r| record_dict(py, &r)).transpose()?))
}

#[pymethods]
impl PyCell {
    /// A cell of `scene` for roll-out `rollout` of seed `seed` (the same streams as `liftcell
    /// run`), feeding only `food` (default: the feed's first type), for `episodes` episodes.
    #[new]
    #[pyo3(signature = (scene, seed = 0, rollout = 0, food = None, episodes = 1_000_000, learns = false))]
    fn new(scene: &PyScene, seed: u64, rollout: usize, food: Option<&str>, episodes: usize, learns: bool) -> PyResult<Self> {
        let t = scene.food_or_first(food)?;
        let actions = t.spec.learning.actions;
        let core = CellCore::new(&scene.scene, t, seed, rollout, episodes, learns).map_err(PyValueError::new_err)?;
        Ok(Self { core: Mutex::new(core), actions })
    }

    /// With `learns=True`: this episode's initial action is `a0`; returns its force, N.
    fn choose_initial(&self, a0: usize) -> PyResult<f64> {
        self.core().choose_initial(a0).map_err(PyValueError::new_err)
    }

    /// With `learns=True`: one control tick at the force the cell's LIFT inner loop picks.
    fn advance<'py>(&self, py: Python<'py>) -> PyResult<PyStep<'py>> {
        self.with(py, |c| c.advance())
    }

    /// Starts the next episode with `initial_force` (N; default the middle force action's,
    /// where the outer loop starts) and runs it until the pads grip (phase `Holding`) or the
    /// episode ends without a grip.
    #[pyo3(signature = (initial_force = None))]
    fn reset<'py>(&self, py: Python<'py>, initial_force: Option<f64>) -> PyResult<PyStep<'py>> {
        let force = initial_force.unwrap_or_else(|| self.actions.force_n(self.actions.middle()));
        self.with(py, |c| c.reset(force))
    }

    /// The desired force (N) of force action `a` of the food type.
    fn action_force(&self, a: i64) -> PyResult<f64> {
        match usize::try_from(a) {
            Ok(k) if k < self.actions.n => Ok(self.actions.force_n(k)),
            _ => Err(PyValueError::new_err(format!("action {a} is outside 0..{}", self.actions.n - 1))),
        }
    }

    /// Starts the next episode and runs it until its object's features are known (the hand
    /// still closing, no force applied yet).
    fn begin<'py>(&self, py: Python<'py>) -> PyResult<PyStep<'py>> {
        self.with(py, |c| c.begin())
    }

    /// One control tick with desired force `force` (N).
    fn tick<'py>(&self, py: Python<'py>, force: f64) -> PyResult<PyStep<'py>> {
        self.with(py, |c| c.tick(force))
    }

    /// The cell's state now.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.core().snapshot().to_dict(py)
    }
}
