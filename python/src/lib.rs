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
    fn food(&self, food: &str) -> PyResult<&FeedType> {
        self.feed.iter().find(|t| t.spec.name == food).ok_or_else(|| {
            PyValueError::new_err(format!("the scene feeds {}, not `{food}`", self.feed.iter().map(|t| t.spec.name.as_str()).collect::<Vec<_>>().join(", ")))
        })
    }
}

/// Reads and checks a scene as `liftcell check` does; raises `SceneError` with every problem.
#[pyfunction]
fn load_scene(path: PathBuf) -> PyResult<PyScene> {
    match liftcell::load_scene(&path) {
        Ok((scene, feed)) => Ok(PyScene { scene: Arc::new(scene), feed }),
        Err(e) => Err(SceneError::new_err(e.to_string())),
    }
}

/// One roll-out's cell: the scene's backend, one food type, the desired force set from Python.
#[pyclass(name = "Cell", module = "liftcell._liftcell", unsendable)]
struct PyCell {
    app: App,
    episodes_done: usize,
}

fn hand<C: bevy_ecs::component::Component>(app: &mut App) -> &C {
    let w = app.world_mut();
    let e = w.query_filtered::<bevy_ecs::entity::Entity, bevy_ecs::query::With<Hand>>().single(w).expect("the cell has one hand");
    w.get::<C>(e).expect("the hand has its components")
}

impl PyCell {
    fn set_force(&mut self, force_n: f64) {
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

    fn finished(&mut self) -> Option<liftcell_core::cell::EpisodeRecord> {
        let log = self.app.world().resource::<EpisodeLog>();
        if log.records.len() > self.episodes_done {
            self.episodes_done = log.records.len();
            log.records.last().cloned()
        } else {
            None
        }
    }
}

#[pymethods]
impl PyCell {
    /// A cell of `scene` for roll-out `rollout` of seed `seed` (the same streams as `liftcell
    /// run`), feeding only `food` (default: the feed's first type), for `episodes` episodes.
    #[new]
    #[pyo3(signature = (scene, seed = 0, rollout = 0, food = None, episodes = 1_000_000))]
    fn new(scene: &PyScene, seed: u64, rollout: usize, food: Option<&str>, episodes: usize) -> PyResult<Self> {
        let t = match food {
            Some(f) => scene.food(f)?.clone(),
            None => scene.feed.first().cloned().ok_or_else(|| PyValueError::new_err("the scene's feed is empty"))?,
        };
        let backend: Box<BackendInstaller> = liftcell::backends().installer(&scene.scene).map_err(PyValueError::new_err)?;
        let feed = FoodFeed::new(vec![t], scene.scene.food.order);
        let app = build_cell(scene.scene.clone(), feed, vec![ForcePolicy::Fixed { force_n: 0.0 }], rollout, episodes, seed, &backend);
        Ok(Self { app, episodes_done: 0 })
    }

    /// Starts the next episode with `initial_force` (N) and runs it until the pads grip
    /// (phase `Holding`) or the episode ends without a grip. Returns `(observation JSON,
    /// record JSON or None)`.
    fn reset(&mut self, initial_force: f64) -> PyResult<(String, Option<String>)> {
        self.set_force(initial_force);
        for _ in 0..100_000 {
            self.app.update();
            if let Some(r) = self.finished() {
                return Ok((self.observation()?, Some(serde_json::to_string(&r).unwrap_or_default())));
            }
            if self.phase() == Phase::Holding {
                return Ok((self.observation()?, None));
            }
            if self.app.world().resource::<EpisodeState>().done {
                return Err(PyValueError::new_err(self.app.world().resource::<EpisodeLog>().stopped.clone().unwrap_or_else(|| "every episode of the cell has run".into())));
            }
        }
        Err(PyValueError::new_err("the episode did not start within 100,000 ticks"))
    }

    /// Starts the next episode and runs it until its object's features are known (the hand
    /// still closing, no force applied yet). Returns `(observation JSON, record JSON if the
    /// episode already ended, else None)`.
    fn begin(&mut self) -> PyResult<(String, Option<String>)> {
        let start = self.app.world().resource::<EpisodeState>().index;
        for _ in 0..100_000 {
            self.app.update();
            if let Some(r) = self.finished() {
                return Ok((self.observation()?, Some(serde_json::to_string(&r).unwrap_or_default())));
            }
            let e = self.app.world().resource::<EpisodeState>();
            if e.done {
                return Err(PyValueError::new_err(self.app.world().resource::<EpisodeLog>().stopped.clone().unwrap_or_else(|| "every episode of the cell has run".into())));
            }
            if e.index == start && e.sample.is_some() && !e.features_pending && self.phase() == Phase::Closing {
                return Ok((self.observation()?, None));
            }
        }
        Err(PyValueError::new_err("the episode did not start within 100,000 ticks"))
    }

    /// One control tick with desired force `force` (N). Returns `(observation JSON, record
    /// JSON when the episode ended this tick, else None)`; after the end the cell opens the
    /// hand on its own at the next `reset`.
    fn tick(&mut self, force: f64) -> PyResult<(String, Option<String>)> {
        if !force.is_finite() {
            return Err(PyValueError::new_err(format!("the desired force must be finite, got {force}")));
        }
        self.set_force(force);
        self.app.update();
        let record = self.finished().map(|r| serde_json::to_string(&r).unwrap_or_default());
        Ok((self.observation()?, record))
    }

    /// The cell's state now, as JSON: features, afferents, texels, joints, phase, the backend's
    /// fault.
    fn observation(&mut self) -> PyResult<String> {
        let episode = self.app.world().resource::<EpisodeState>().clone();
        let fault = self.app.world().resource::<liftcell_core::backend::BackendFault>().0.clone();
        let a = hand::<Afferents>(&mut self.app).clone();
        let texels = hand::<TactileFrame>(&mut self.app).pads.clone();
        let j = hand::<JointState>(&mut self.app).clone();
        let c = hand::<GraspController>(&mut self.app).clone();
        let min_force = episode.sample.as_ref().map(|s| cell::friction_limit_n(s.mass_kg, s.friction, 0.0, self.app.world().resource::<liftcell_core::backend::Gravity>().0));
        let v = serde_json::json!({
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
        });
        Ok(v.to_string())
    }
}

/// `liftcell run`: the scene's study of `algorithm` into `out` (episodes.csv, summary.json,
/// learners, plots); returns the summary as JSON. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (scene, algorithm = None, rollouts = None, episodes = None, seed = None, out = PathBuf::from("results"), rollout_range = None))]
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
        record: None,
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

#[pymodule]
fn _liftcell(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<PyScene>()?;
    m.add_class::<PyCell>()?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    Ok(())
}
