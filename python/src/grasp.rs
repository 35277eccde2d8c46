//! The Grasp-v0 environment's engine: cells that step one control tick of the hold at the
//! agent's force, run in parallel (`crate::lanes`), with the observation vector, the thesis's inner
//! reward, the end of the episode and Gymnasium 1.x's next-step autoreset computed in Rust, so
//! that one `step` of N cells is one call that hands back numpy arrays. The asynchronous
//! interface (`send`, `recv`, as EnvPool's) lets the envs that are ready step on while
//! another resets.

use liftcell_core::control::EndReason;
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::{ActionSpace, Discretiser, INNER_FAILURE_REWARD, inner_reward_parts};
use liftcell_core::scene::FeedType;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::PyScene;
use crate::cell::{CellCore, Snapshot};
use crate::lanes::Lanes;

/// Bound of a visual feature in the observation, mm.
pub const FEATURE_MAX_MM: f32 = 1000.0;
/// Bound of a force in the observation, N.
pub const FORCE_MAX_N: f32 = 500.0;
/// Raw texels of the six pads (3 × (14 + 13) × 6).
pub const TEXELS: usize = 486;
/// Objects in a row that never grip before a reset gives up.
const RESET_TRIES: usize = 100;

/// What the environment is: its food's force actions and disturbance bins, and its options.
#[derive(Debug, Clone)]
pub struct GraspSpec {
    pub actions: ActionSpace,
    pub disturbance: Discretiser,
    pub n_features: usize,
    pub continuous: bool,
    pub observe_texels: bool,
    /// The desired force while the hand closes on a new object (the initial action's), N.
    pub initial_force_n: f64,
}

impl GraspSpec {
    fn new(t: &FeedType, continuous: bool, observe_texels: bool, initial_action: Option<usize>) -> PyResult<Self> {
        let l = &t.spec.learning;
        let a0 = initial_action.unwrap_or(l.actions.middle());
        if a0 >= l.actions.n {
            return Err(PyValueError::new_err(format!("initial_action {a0} is outside 0..{}", l.actions.n - 1)));
        }
        Ok(Self {
            actions: l.actions,
            disturbance: l.disturbance,
            n_features: l.features.len(),
            continuous,
            observe_texels,
            initial_force_n: l.actions.force_n(a0),
        })
    }

    /// Length of one observation: the features, `F_g`, `F̃_g`, two contacts, and the texels.
    pub fn obs_len(&self) -> usize {
        self.n_features + 4 + if self.observe_texels { TEXELS } else { 0 }
    }

    /// The desired force (N) of an action and its fraction `a/(a_n − 1)` of the action range:
    /// a discrete action must be an index in `0..a_n`; a continuous one (N) is clipped to the
    /// force range.
    pub fn force_of(&self, action: f64) -> Result<(f64, f64), String> {
        let a = &self.actions;
        if !action.is_finite() {
            return Err(format!("the action must be finite, got {action}"));
        }
        if self.continuous {
            let f = action.clamp(a.min_n, a.max_n);
            return Ok((f, (f - a.min_n) / (a.max_n - a.min_n)));
        }
        if action.fract() != 0.0 || action < 0.0 || action >= a.n as f64 {
            return Err(format!("action {action} is outside 0..{}", a.n - 1));
        }
        let k = action as usize;
        Ok((a.force_n(k), a.fraction(k)))
    }

    /// The observation vector of a state, float32: features clipped to `0..FEATURE_MAX_MM`
    /// (missing or non-finite ones 0), forces clipped to `0..FORCE_MAX_N`, contacts 0/1, and
    /// with `observe_texels` the six pads' raw texels in DSA order.
    fn observe(&self, s: &Snapshot, out: &mut Vec<f32>) {
        let clip = |x: f64, hi: f32| if x.is_finite() { (x as f32).clamp(0.0, hi) } else { 0.0 };
        if s.features.len() == self.n_features {
            out.extend(s.features.iter().map(|&f| clip(f, FEATURE_MAX_MM)));
        } else {
            out.extend(std::iter::repeat_n(0.0, self.n_features));
        }
        let a = &s.afferents;
        out.extend([clip(a.grasp_force_n, FORCE_MAX_N), clip(a.disturbance_n, FORCE_MAX_N), a.left_contact as u8 as f32, a.right_contact as u8 as f32]);
        if self.observe_texels {
            for pad in &s.texels {
                out.extend(pad.iter().map(|&t| t as f32));
            }
        }
    }
}

/// One env's step: its observation and what the agent is told about it.
#[derive(Debug, Clone, Default)]
struct Outcome {
    obs: Vec<f32>,
    reward: f64,
    terminated: bool,
    truncated: bool,
    /// The episode ended on this step (its record is in `success`, `damaged`, `reason`).
    ended: bool,
    success: bool,
    damaged: bool,
    reason: Option<EndReason>,
    grasp_force_n: f64,
    desired_force_n: f64,
    /// The object's minimal holding force, N (NaN when unknown).
    min_force_n: f64,
    /// The cell's episode index.
    episode: usize,
}

/// A cell as an environment: after an episode has ended its next step is a reset.
struct GraspCell {
    core: CellCore,
    spec: Arc<GraspSpec>,
    needs_reset: bool,
}

enum Command {
    Reset,
    /// One tick at a checked force (N) and its action fraction.
    Step(f64, f64),
}

impl GraspCell {
    fn run(&mut self, command: Command) -> Result<Outcome, String> {
        match command {
            Command::Step(force, fraction) if !self.needs_reset => self.tick(force, fraction),
            _ => self.reset(),
        }
    }

    /// Whether `command` is a reset (tens of ticks) rather than one tick.
    fn is_long(&self, command: &Command) -> bool {
        matches!(command, Command::Reset) || self.needs_reset
    }

    /// The next object, ticked until the pads grip (an object never gripped is no episode to
    /// act in: the next one comes). Reward 0.
    fn reset(&mut self) -> Result<Outcome, String> {
        for _ in 0..RESET_TRIES {
            let (s, record) = self.core.reset(self.spec.initial_force_n)?;
            if record.is_none() {
                self.needs_reset = false;
                return Ok(self.outcome(&s, None, 0.0));
            }
        }
        Err(format!("{RESET_TRIES} objects in a row were never gripped"))
    }

    fn tick(&mut self, force: f64, fraction: f64) -> Result<Outcome, String> {
        let (s, record) = self.core.tick(force)?;
        let reward = match &record {
            Some(r) if !r.success => INNER_FAILURE_REWARD,
            _ => {
                let d = &self.spec.disturbance;
                let (rf, rd) = inner_reward_parts(fraction, d.bin(s.afferents.disturbance_n), d.bins);
                rf + rd
            }
        };
        let out = self.outcome(&s, record.as_ref(), reward);
        self.needs_reset = out.ended || out.truncated;
        Ok(out)
    }

    fn outcome(&self, s: &Snapshot, record: Option<&EpisodeRecord>, reward: f64) -> Outcome {
        let mut obs = Vec::with_capacity(self.spec.obs_len());
        self.spec.observe(s, &mut obs);
        let min_force = match record {
            Some(r) => r.min_force_n,
            None => s.min_force_parallel_n,
        };
        Outcome {
            obs,
            reward,
            terminated: record.is_some() && s.fault.is_none(),
            truncated: s.fault.is_some(),
            ended: record.is_some(),
            success: record.is_some_and(|r| r.success),
            damaged: record.is_some_and(|r| r.bruised),
            reason: record.map(|r| r.reason),
            grasp_force_n: s.afferents.grasp_force_n,
            desired_force_n: s.desired_force_n,
            min_force_n: min_force.unwrap_or(f64::NAN),
            episode: s.episode,
        }
    }
}

/// `num_envs` Grasp-v0 cells, roll-out streams `0..num_envs` of one seed, stepped in parallel
/// (`crate::lanes`) with the GIL released: all together (`reset`, `step`), or asynchronously
/// (`async_reset`, `send`, `recv`).
#[pyclass(name = "GraspVec", module = "liftcell._liftcell")]
pub struct PyGraspVec {
    lanes: Lanes<GraspCell, Command, Outcome>,
    n: usize,
    spec: Arc<GraspSpec>,
    /// The last `reset` or `step`: the wall time of the parallel part, and its busiest
    /// thread's own time on cells.
    timing: Mutex<(Duration, Duration)>,
}

impl PyGraspVec {
    /// One command to every cell; the outcomes in env order.
    fn run(&self, py: Python<'_>, commands: Vec<Command>) -> PyResult<Vec<Outcome>> {
        let (outcomes, wall, slowest) = py
            .detach(|| {
                let t = Instant::now();
                let (outcomes, slowest) = self.lanes.run(commands)?;
                Ok::<_, String>((outcomes, t.elapsed(), slowest))
            })
            .map_err(PyValueError::new_err)?;
        *self.timing.lock().unwrap_or_else(|p| p.into_inner()) = (wall, slowest);
        outcomes.into_iter().enumerate().map(|(i, o)| o.map_err(|e| PyValueError::new_err(format!("env {i}: {e}")))).collect()
    }

    /// The commands of actions (one per env of `ids`), every action checked.
    fn commands(&self, actions: &[f64], ids: impl Iterator<Item = usize>) -> PyResult<Vec<(usize, Command)>> {
        actions
            .iter()
            .zip(ids)
            .map(|(&a, i)| self.spec.force_of(a).map(|(f, x)| (i, Command::Step(f, x))).map_err(|e| PyValueError::new_err(format!("env {i}: {e}"))))
            .collect()
    }

    fn arrays<'py>(&self, py: Python<'py>, outcomes: &[Outcome]) -> PyResult<StepResult<'py>> {
        let rewards = PyArray1::from_slice(py, &outcomes.iter().map(|o| o.reward).collect::<Vec<_>>());
        let terminated = PyArray1::from_slice(py, &outcomes.iter().map(|o| o.terminated).collect::<Vec<_>>());
        let truncated = PyArray1::from_slice(py, &outcomes.iter().map(|o| o.truncated).collect::<Vec<_>>());
        Ok((self.observations(py, outcomes)?, rewards, terminated, truncated, info(py, outcomes)?))
    }

    fn observations<'py>(&self, py: Python<'py>, outcomes: &[Outcome]) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let d = self.spec.obs_len();
        let mut flat = Vec::with_capacity(outcomes.len() * d);
        for o in outcomes {
            flat.extend_from_slice(&o.obs);
        }
        let view = numpy::ndarray::ArrayView2::from_shape((outcomes.len(), d), &flat).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyArray2::from_array(py, &view))
    }
}

/// `info` as Gymnasium's vector environments give it: per key an array over the envs and a
/// boolean mask `_key` of the envs it holds for. The episode's end (`success`, `damaged`,
/// `reason`) is there only on steps where some env's episode ended. (Small arrays are copied
/// into fresh numpy arrays, the cheapest way to make them; masks that are the same array are
/// one object.)
fn info<'py>(py: Python<'py>, outcomes: &[Outcome]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let bools = |f: fn(&Outcome) -> bool| PyArray1::from_slice(py, &outcomes.iter().map(f).collect::<Vec<bool>>());
    let floats = |f: fn(&Outcome) -> f64| PyArray1::from_slice(py, &outcomes.iter().map(f).collect::<Vec<f64>>());
    let all = bools(|_| true);
    d.set_item("grasp_force_n", floats(|o| o.grasp_force_n))?;
    d.set_item("_grasp_force_n", &all)?;
    d.set_item("desired_force_n", floats(|o| o.desired_force_n))?;
    d.set_item("_desired_force_n", &all)?;
    d.set_item("min_force_n", floats(|o| o.min_force_n))?;
    if outcomes.iter().all(|o| o.min_force_n.is_finite()) {
        d.set_item("_min_force_n", &all)?;
    } else {
        d.set_item("_min_force_n", bools(|o| o.min_force_n.is_finite()))?;
    }
    if outcomes.iter().any(|o| o.ended) {
        let ended = bools(|o| o.ended);
        d.set_item("success", bools(|o| o.success))?;
        d.set_item("_success", &ended)?;
        d.set_item("damaged", bools(|o| o.damaged))?;
        d.set_item("_damaged", &ended)?;
        let reasons: Vec<Option<&str>> = outcomes.iter().map(|o| o.reason.map(EndReason::as_str)).collect();
        d.set_item("reason", reasons)?;
        d.set_item("_reason", &ended)?;
    }
    Ok(d)
}

/// The numbers of a 1-D array of actions or env ids as `f64`: float64 and int64 arrays (what
/// Box and Discrete spaces sample) are read as they are, any other array or sequence through
/// numpy's own conversion.
fn values(x: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(a) = x.cast::<PyArray1<f64>>() {
        return Ok(a.readonly().as_array().to_vec());
    }
    if let Ok(a) = x.cast::<PyArray1<i64>>() {
        return Ok(a.readonly().as_array().iter().map(|&v| v as f64).collect());
    }
    let a = x.py().import("numpy")?.call_method1("asarray", (x, "float64"))?.call_method1("reshape", (-1,))?;
    Ok(a.cast::<PyArray1<f64>>()?.readonly().as_array().to_vec())
}

type StepResult<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyDict>);

#[pymethods]
impl PyGraspVec {
    /// `num_envs` cells of `scene` on roll-out streams `0..num_envs` of `seed`, feeding `food`
    /// (default: the feed's first type). `continuous`: actions are forces (N) instead of
    /// indices; `observe_texels`: the observation ends with the 486 texels; `initial_action`:
    /// the force while the hand closes (default the middle action); `threads`: the lanes the
    /// cells are stepped in (default one per core, at most one per cell).
    #[new]
    #[pyo3(signature = (scene, num_envs, seed = 0, food = None, continuous = false, observe_texels = false, initial_action = None, threads = None))]
    #[allow(clippy::too_many_arguments, reason = "a Python constructor's keyword arguments are its parameters")]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        num_envs: usize,
        seed: u64,
        food: Option<&str>,
        continuous: bool,
        observe_texels: bool,
        initial_action: Option<usize>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        if num_envs == 0 || num_envs > 1024 {
            return Err(PyValueError::new_err(format!("num_envs must be in 1..=1024, got {num_envs}")));
        }
        let t = scene.food_or_first(food)?;
        let spec = Arc::new(GraspSpec::new(&t, continuous, observe_texels, initial_action)?);
        let (s, sp) = (scene.scene.clone(), spec.clone());
        let make = move |rollout: usize| {
            CellCore::new(&s, t.clone(), seed, rollout, 1_000_000, false).map(|core| GraspCell { core, spec: sp.clone(), needs_reset: true })
        };
        let lanes = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).min(num_envs);
        let lanes = py.detach(|| Lanes::new(num_envs, lanes, make, GraspCell::run, GraspCell::is_long)).map_err(PyValueError::new_err)?;
        Ok(Self { lanes, n: num_envs, spec, timing: Mutex::new((Duration::ZERO, Duration::ZERO)) })
    }

    /// Every cell's next object, ticked until the pads grip: `(observations, info)`, `info`
    /// with each cell's `episode` index too.
    fn reset<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let outcomes = self.run(py, (0..self.n).map(|_| Command::Reset).collect())?;
        let info = info(py, &outcomes)?;
        info.set_item("episode", PyArray1::from_slice(py, &outcomes.iter().map(|o| o.episode).collect::<Vec<_>>()))?;
        info.set_item("_episode", info.get_item("_grasp_force_n")?)?;
        Ok((self.observations(py, &outcomes)?, info))
    }

    /// One control tick of every cell at its action (float64, one per cell; an index, or a
    /// force in N when continuous); a cell whose episode ended on its last step resets instead
    /// (reward 0). Returns `(observations, rewards, terminated, truncated, info)`. Actions are
    /// all checked before any cell moves.
    fn step<'py>(&self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<StepResult<'py>> {
        let actions = &values(actions)?[..];
        if actions.len() != self.n {
            return Err(PyValueError::new_err(format!("{} actions for {} cells", actions.len(), self.n)));
        }
        let commands = self.commands(actions, 0..self.n)?.into_iter().map(|(_, c)| c).collect();
        let outcomes = self.run(py, commands)?;
        self.arrays(py, &outcomes)
    }

    /// Starts every cell's next object (as `reset`) without waiting: `recv` gives the first
    /// observations as they come.
    fn async_reset(&self) -> PyResult<()> {
        self.lanes.send((0..self.n).map(|i| (i, Command::Reset)).collect()).map_err(PyValueError::new_err)
    }

    /// Gives the envs `env_ids` (int64; default all) their actions and returns at once: the
    /// cells tick on the other cores (and on this thread during `recv`). An env whose last
    /// step has not been received is refused, as is a bad action, and then no env moves.
    #[pyo3(signature = (actions, env_ids = None))]
    fn send(&self, actions: &Bound<'_, PyAny>, env_ids: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let actions = &values(actions)?[..];
        let commands = match &env_ids {
            None if actions.len() == self.n => self.commands(actions, 0..self.n)?,
            None => return Err(PyValueError::new_err(format!("{} actions for {} cells", actions.len(), self.n))),
            Some(ids) => {
                let ids = values(ids)?;
                if let Some(bad) = ids.iter().find(|i| i.fract() != 0.0) {
                    return Err(PyValueError::new_err(format!("env id {bad} is not an integer")));
                }
                let ids: Vec<i64> = ids.iter().map(|&i| i as i64).collect();
                if ids.len() != actions.len() {
                    return Err(PyValueError::new_err(format!("{} actions for {} env ids", actions.len(), ids.len())));
                }
                if let Some(bad) = ids.iter().find(|&&i| i < 0 || i as usize >= self.n) {
                    return Err(PyValueError::new_err(format!("env {bad} does not exist (0..{})", self.n)));
                }
                self.commands(actions, ids.iter().map(|&i| i as usize))?
            }
        };
        self.lanes.send(commands).map_err(PyValueError::new_err)
    }

    /// The first `batch_size` envs to finish their step (or reset), in the order they
    /// finished: `(observations, rewards, terminated, truncated, info)` with `info["env_id"]`
    /// the envs, the GIL released while it waits.
    fn recv<'py>(&self, py: Python<'py>, batch_size: usize) -> PyResult<StepResult<'py>> {
        let done = py.detach(|| self.lanes.recv(batch_size)).map_err(PyValueError::new_err)?;
        let ids: Vec<i64> = done.iter().map(|(i, _)| *i as i64).collect();
        let outcomes = done.into_iter().map(|(i, o)| o.map_err(|e| PyValueError::new_err(format!("env {i}: {e}")))).collect::<PyResult<Vec<_>>>()?;
        let r = self.arrays(py, &outcomes)?;
        r.4.set_item("env_id", PyArray1::from_slice(py, &ids))?;
        Ok(r)
    }

    /// The last `reset` or `step`: `(wall s of the cells' parallel part, s of its busiest
    /// thread's own work on cells)`; the first minus the second is the cost of handing work to
    /// the other threads and back.
    #[getter]
    fn last_timing(&self) -> (f64, f64) {
        let (wall, slowest) = *self.timing.lock().unwrap_or_else(|p| p.into_inner());
        (wall.as_secs_f64(), slowest.as_secs_f64())
    }

    #[getter]
    fn obs_len(&self) -> usize {
        self.spec.obs_len()
    }

    #[getter]
    fn n_features(&self) -> usize {
        self.spec.n_features
    }

    /// `(a_n, force of action 0, force of action a_n − 1)`.
    #[getter]
    fn actions(&self) -> (usize, f64, f64) {
        (self.spec.actions.n, self.spec.actions.min_n, self.spec.actions.max_n)
    }

    fn __len__(&self) -> usize {
        self.n
    }
}
