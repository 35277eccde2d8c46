//! `liftcell._liftcell`: the compiled half of the Python package. A scene loads as in the CLI
//! (the compiled-in backends and foods, run-time plugins probed the same way); a `Cell`
//! (`cell`) is one roll-out's cell on the scene's backend, stepped one 30 Hz control tick at a
//! time with the desired force given from Python; `GraspVec` (`grasp`) is the Grasp-v0
//! environment's engine for N cells in parallel; [`run`] is `liftcell run`. The pure-Python
//! half (`liftcell/`) builds the Gymnasium environments on these.

mod arm;
mod cell;
mod grasp;
mod lanes;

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
pub struct PyScene {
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
    match liftcell_study::load_scene_unprobed(&path) {
        Ok((scene, feed)) => Ok(PyScene { scene: Arc::new(scene), feed }),
        Err(e) => Err(SceneError::new_err(e.to_string())),
    }
}

/// `liftcell run`: the scene's study of `algorithm` into `out` (episodes.csv, summary.json,
/// learners, plots); returns the summary as JSON. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (scene, algorithm = None, rollouts = None, episodes = None, seed = None, out = PathBuf::from("results"), rollout_range = None, record = None, record_episodes = None, force = false))]
#[allow(clippy::too_many_arguments, reason = "a Python function's keyword arguments are its parameters: `liftcell run`'s flags")]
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
    record_episodes: Option<Vec<usize>>,
    force: bool,
) -> PyResult<String> {
    let algorithm = match algorithm {
        Some(name) => Algorithm::from_cli_name(name)
            .ok_or_else(|| PyValueError::new_err(format!("algorithm: unknown `{name}`: {}", Algorithm::ALL.map(Algorithm::cli_name).join(", "))))?,
        None => scene.scene.learner.algorithm,
    };
    let e = &scene.scene.experiment;
    let study = liftcell_study::study::Study {
        algorithm,
        rollouts: rollouts.unwrap_or(e.rollouts),
        episodes: episodes.unwrap_or(e.episodes),
        seed: seed.unwrap_or(e.seed),
        checkpoints: false,
        resume: false,
        record,
        record_episodes,
        rollout_range: rollout_range.map(|(a, b)| a..b),
    };
    // The CLI's checks, with the same messages (`rollouts: …` for `--rollouts: …`).
    study.check().map_err(|r| study_error(r.into()))?;
    out_ready(&out, force)?;
    if let Some(dir) = study.recording_in_the_way(force) {
        return Err(PyValueError::new_err(format!(
            "record: {} holds a recording: pass force=True to replace it, or record into another folder",
            dir.display()
        )));
    }
    let (s, feed) = (scene.scene.clone(), scene.feed.clone());
    let summary = py.detach(move || liftcell_study::study::run_study(&s, &feed, &study, &out, &|_| {}).map(|(_, summary)| summary));
    let summary = summary.map_err(study_error)?;
    serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Merges the shards of a study (`run(..., rollout_range=(a, b))` into each folder) into `out`;
/// returns the summary as JSON.
#[pyfunction]
#[pyo3(signature = (shards, out, force = false))]
fn merge(py: Python<'_>, shards: Vec<PathBuf>, out: PathBuf, force: bool) -> PyResult<String> {
    out_ready(&out, force)?;
    let summary = py.detach(move || liftcell_study::study::merge_shards(&shards, &out, liftcell_study::load_scene_unprobed)).map_err(study_error)?;
    serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The results folder's rule, as the CLI's `--out` and `--force` follow it: an empty path,
/// a file, or a folder holding another run's results is refused unless `force`.
fn out_ready(out: &std::path::Path, force: bool) -> PyResult<()> {
    liftcell_study::study::prepare_out(out, false, force, "another run").map_err(|r| match r {
        liftcell_study::study::OutRefusal::Occupied(m) => PyValueError::new_err(format!("out: {m}: pass force=True to replace it, or another out")),
        liftcell_study::study::OutRefusal::Refused(r) => PyValueError::new_err(r.keyword()),
    })
}

/// The vision pipeline on a reference and an object depth image (`width × height` little-endian
/// `u16` depths in mm, row-major, 0 = no reading) with pinhole intrinsics `(fx, fy, cx, cy)`
/// px and the default parameters (or `params`, a JSON object of `VisionParams` fields): the
/// objects found, largest first, as JSON — the same as `liftcell vision`.
#[pyfunction]
#[pyo3(signature = (reference, object, width, height, intrinsics, params = None))]
fn measure(
    py: Python<'_>,
    reference: &[u8],
    object: &[u8],
    width: usize,
    height: usize,
    intrinsics: (f64, f64, f64, f64),
    params: Option<&str>,
) -> PyResult<String> {
    use liftcell_core::vision::{DepthImage, Intrinsics, VisionParams, detect};
    let image = |bytes: &[u8], what: &str| -> PyResult<DepthImage> {
        if bytes.len() != 2 * width * height {
            return Err(PyValueError::new_err(format!(
                "{what}: {} bytes for a {width} × {height} image of u16 (expected {})",
                bytes.len(),
                2 * width * height
            )));
        }
        Ok(DepthImage { width, height, data: bytes.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect() })
    };
    let (r, o) = (image(reference, "reference")?, image(object, "object")?);
    let (fx, fy, cx, cy) = intrinsics;
    let k = Intrinsics { fx, fy, cx, cy };
    // The bounds of liftcell_core::limits, as for a scene's camera and `liftcell vision`.
    if let Some((field, m)) = k.check(width, height).into_iter().next() {
        return Err(PyValueError::new_err(format!("intrinsics: {field} {m}")));
    }
    let p: VisionParams = match params {
        Some(text) => serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("params: {e}")))?,
        None => VisionParams::default(),
    };
    if let Some((field, m)) = p.check().into_iter().next() {
        return Err(PyValueError::new_err(format!("params: {field} {m}")));
    }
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
    m.add_class::<cell::PyCell>()?;
    m.add_class::<grasp::PyGraspVec>()?;
    m.add_class::<arm::PyArm>()?;
    m.add("FEATURE_MAX_MM", grasp::FEATURE_MAX_MM)?;
    m.add("FORCE_MAX_N", grasp::FORCE_MAX_N)?;
    m.add("TEXELS", grasp::TEXELS)?;
    m.add("OUTER_FAILURE_REWARD", liftcell_core::learn::OUTER_FAILURE_REWARD)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(measure, m)?)?;
    Ok(())
}

/// A study's error as Python raises it: a file that cannot be read or written is `OSError`;
/// everything else (a refused parameter, by its keyword; a bad scene; shards that do not make
/// a study) is `ValueError`.
fn study_error(e: liftcell_study::StudyError) -> PyErr {
    match e {
        liftcell_study::StudyError::Io { .. } => pyo3::exceptions::PyOSError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}
