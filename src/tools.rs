//! Tools that inspect a cell: the tick-by-tick trace, the force sweep's table, the vision
//! pipeline's error on simulated objects, and the plugin scan with its crash-safe probe.

use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy};
use liftcell_core::control::LoadRelease;
use liftcell_core::episode::{EpisodeRecord, EpisodeState};
use liftcell_core::food::FoodRegistry;
use liftcell_core::scene::{FeedType, Scene};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How long a probed plugin may take to load before it is refused (10 s;
/// `LIFTCELL_PLUGIN_PROBE_TIMEOUT_S` overrides it, e.g. for tests).
pub fn probe_timeout() -> std::time::Duration {
    let s = std::env::var("LIFTCELL_PLUGIN_PROBE_TIMEOUT_S").ok().and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite() && *v > 0.0).unwrap_or(10.0);
    std::time::Duration::from_secs_f64(s.min(3600.0))
}

/// Loads `path` in a child process first: a library whose constructor or entry point aborts,
/// crashes or loops takes the child down (or is killed after [`probe_timeout`]), not this
/// process. What is protected: loading (constructors, the entry point, the descriptor's
/// checks). What is not: a library that loads cleanly here is then trusted.
pub fn probe_plugin(path: &Path) -> Result<(), String> {
    use std::os::unix::process::ExitStatusExt;
    let exe = std::env::current_exe().map_err(|e| format!("food plugin {}: cannot probe it ({e})", path.display()))?;
    let mut child = std::process::Command::new(exe)
        .arg("probe-plugin")
        .arg(path)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("food plugin {}: cannot probe it ({e})", path.display()))?;
    let start = std::time::Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if start.elapsed() > probe_timeout() => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("food plugin {}: refused: loading it did not return within {:.1} s", path.display(), probe_timeout().as_secs_f64()));
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(5)),
            Err(e) => return Err(format!("food plugin {}: cannot probe it ({e})", path.display())),
        }
    };
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read as _;
        let _ = e.read_to_string(&mut stderr);
    }
    match (status.code(), status.signal()) {
        (Some(0), _) => Ok(()),
        (_, Some(sig)) => Err(format!("food plugin {}: refused: loading it crashed the probe process (signal {sig})", path.display())),
        (Some(_), _) if !stderr.trim().is_empty() => Err(stderr.trim().to_owned()),
        (code, _) => Err(format!("food plugin {}: refused: loading it ended the probe process (exit status {code:?})", path.display())),
    }
}

/// Loads every liftcell food plugin found in `dirs` into `registry` (a library in two folders,
/// as cargo leaves it in `target/release` and its `deps/`, counts once); returns what was
/// refused, and why.
pub fn scan_plugins(registry: &mut FoodRegistry, dirs: &[PathBuf]) -> Vec<liftcell_core::food::PluginError> {
    let suffix = std::env::consts::DLL_SUFFIX;
    let mut seen = std::collections::BTreeSet::new();
    let mut refused = Vec::new();
    for d in dirs {
        let Ok(entries) = std::fs::read_dir(d) else { continue };
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains("liftcell") && n.to_string_lossy().ends_with(suffix)))
            // A FIFO or a device named like a library would block the loader.
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        files.retain(|f| seen.insert(f.file_name().map(|n| n.to_owned())));
        for f in files {
            if let Err(e) = registry.load_plugin(&f) {
                refused.push(e);
            }
        }
    }
    refused
}

/// The columns of [`trace`]'s rows.
pub const TRACE_HEADER: &str =
    "tick,phase,loaded,f_des,f_g,f_dist,left_n,right_n,left_contact,right_contact,q3,q4,q5,q6,obj_x,obj_y,obj_z,tilt_deg,food_kpa,non_pad_n,plastic_mm3";

/// Why a trace ended early.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The scene's backend could not be built.
    #[error("{0}")]
    Backend(#[from] liftcell_core::backend::BackendError),
    /// The cell has no single hand to trace.
    #[error("the cell: {0}")]
    Cell(String),
    /// The backend lost its hardware.
    #[error("the backend stopped at tick {tick}: {why}")]
    Stopped {
        /// The tick it stopped at.
        tick: usize,
        /// Its reason.
        why: String,
    },
    /// A row could not be written.
    #[error("writing a row: {0}")]
    Write(#[from] std::io::Error),
}

/// One episode at a constant desired force, tick by tick, as CSV rows under [`TRACE_HEADER`]
/// (at most 2,000 ticks); an error when the backend faults (no hand there). Any backend: the object's pose, the pads' tilt and the force on the
/// rest of the hand come from the simulation when it runs (empty otherwise); `settled` swaps
/// the scene's load release for [`LoadRelease::SETTLED`].
pub fn trace(
    scene: &Scene,
    food: FeedType,
    force_n: f64,
    scale: f64,
    settled: bool,
    mut row: impl FnMut(String) -> std::io::Result<()>,
) -> Result<(), TraceError> {
    let mut s = scene.clone();
    if settled {
        s.controller.load_release = LoadRelease::SETTLED;
    }
    let s = Arc::new(s);
    let backend = crate::backends().installer(&s)?;
    let feed = FoodFeed::fixed(vec![food], 0, scale);
    let mut app = CellBuilder::new(s, feed, vec![ForcePolicy::Fixed { force_n }]).rollout(0).episodes(1).seed(0).build(&backend);
    let nan = |v: Option<f64>, digits: usize| v.filter(|v| v.is_finite()).map(|v| format!("{v:.digits$}")).unwrap_or_default();
    for tick in 0..2000 {
        app.update();
        let w = app.world_mut();
        let h = liftcell_core::cell::hand_state(w).ok_or_else(|| TraceError::Cell("no single hand with its components".into()))?;
        let (c, a, j, kpa, plastic) = (h.controller, h.afferents, h.joints, h.food.peak_kpa, h.food.plastic_mm3);
        let des = w.resource::<EpisodeState>().desired_force_n;
        let physics = w.get_resource::<liftcell_sim_rapier::SimBackend>().and_then(|sim| sim.world.as_ref());
        let pos = physics.and_then(|x| x.object_position());
        let tilt = physics.and_then(|x| x.distal_pad_tilt_rad());
        let other = physics.map(|x| x.non_pad_contact_n());
        let p = |i: usize| nan(pos.map(|p| f64::from([p.x, p.y, p.z][i])), 4);
        row(format!(
            "{tick},{:?},{},{des:.3},{:.3},{:.3},{:.3},{:.3},{},{},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{},{},{}",
            c.phase,
            c.load_released,
            a.grasp_force_n,
            a.disturbance_n,
            a.left_force_n,
            a.right_force_n,
            a.left_contact,
            a.right_contact,
            j.position_rad[3],
            j.position_rad[4],
            j.position_rad[5],
            j.position_rad[6],
            p(0),
            p(1),
            p(2),
            nan(tilt.map(f64::to_degrees), 2),
            nan(kpa, 1),
            nan(other, 3),
            nan(plastic, 1)
        ))?;
        if let Some(why) = &w.resource::<liftcell_core::backend::BackendFault>().0 {
            return Err(TraceError::Stopped { tick, why: why.clone() });
        }
        if w.resource::<EpisodeState>().done {
            break;
        }
    }
    Ok(())
}

/// The force sweep's table: per desired force, the share of the `objects` objects held,
/// bruised and damaged, and the means of the plastic volume, applied force and peak pressure
/// (`records` as [`liftcell_study::rollouts::force_sweep`] returns them: force-major).
pub fn force_sweep_table(food: &str, forces: &[f64], scales: &[f64], records: &[EpisodeRecord]) -> serde_json::Value {
    let objects = scales.len();
    let rows: Vec<serde_json::Value> = forces
        .iter()
        .enumerate()
        .map(|(i, &force)| {
            let rs = &records[(i * objects).min(records.len())..((i + 1) * objects).min(records.len())];
            let n = rs.len().max(1) as f64;
            let share = |p: &dyn Fn(&EpisodeRecord) -> bool| rs.iter().filter(|r| p(r)).count() as f64 / n;
            serde_json::json!({
                "desired_force_n": force,
                "objects": rs.len(),
                "held": share(&|r| r.held()),
                // What the cell is for: held (with an arm: set down in the crate) and unbruised.
                "success": share(&|r| r.success),
                "bruised": share(&|r| r.bruised),
                "damaged": share(&|r| r.damaged),
                "mean_plastic_volume_mm3": rs.iter().filter_map(|r| r.plastic_volume_mm3).sum::<f64>() / n,
                "mean_applied_force_n": rs.iter().map(|r| r.mean_force_n).sum::<f64>() / n,
                "mean_peak_pressure_kpa": rs.iter().map(|r| r.peak_pressure_kpa).sum::<f64>() / n,
            })
        })
        .collect();
    serde_json::json!({ "food": food, "scales": scales, "forces": rows })
}

/// Renders `n` objects (scale from the food's distribution, random pose on the support) and
/// compares the pipeline with the truth: median and 95th-percentile absolute errors.
pub fn vision_eval(s: &Scene, food: &FeedType, n: usize, seed: u64) -> serde_json::Value {
    use liftcell_core::vision::{VisionParams, detect};
    use liftcell_sim_rapier::camera::{DepthCamera, LyingObject};
    use rand::{Rng, SeedableRng};
    let spec = &food.spec;
    let cam = DepthCamera::new(&s.camera);
    let k = cam.intrinsics();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut el, mut ew, mut ea, mut failures) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut bias_l, mut bias_w) = (0.0, 0.0);
    let params: VisionParams = spec.vision;
    for _ in 0..n {
        let sample = food.food.sample(spec, &mut rng);
        let reference = cam.render(None, &mut rng);
        let (x, y) = (rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03));
        let yaw: f64 = rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2);
        let object = cam.render(Some(&LyingObject::on_support(&sample.shape, x, y, yaw)), &mut rng);
        match detect(&reference, &object, &k, &params) {
            Ok(found) => {
                let o = &found[0];
                let dl = o.l_a_mm - sample.ground_truth_feature_mm("l_a").unwrap_or(f64::NAN);
                let dw = o.w_a_mm - sample.ground_truth_feature_mm("w_a").unwrap_or(f64::NAN);
                bias_l += dl;
                bias_w += dw;
                el.push(dl.abs());
                ew.push(dw.abs());
                // Image angle of the world yaw: the camera looks straight down with image x
                // along world x and image y along world −y.
                let truth = -yaw;
                let mut d = (o.angle_rad - truth).rem_euclid(std::f64::consts::PI);
                if d > std::f64::consts::FRAC_PI_2 {
                    d = std::f64::consts::PI - d;
                }
                ea.push(d.to_degrees());
            }
            Err(e) => failures.push(e.to_string()),
        }
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v.get(((v.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
        serde_json::json!({ "median": q(0.5), "p95": q(0.95), "max": v.last().copied().unwrap_or(f64::NAN) })
    };
    serde_json::json!({
        "food": spec.name,
        "camera": format!("{:?}", s.camera.model),
        "camera_height_m": s.camera.position_m.get(2),
        "objects": n,
        "measured": el.len(),
        "failures": failures,
        "l_a_mean_error_mm": bias_l / el.len().max(1) as f64,
        "w_a_mean_error_mm": bias_w / ew.len().max(1) as f64,
        "l_a_abs_error_mm": stats(&mut el),
        "w_a_abs_error_mm": stats(&mut ew),
        "angle_abs_error_deg": stats(&mut ea),
    })
}

/// Renders the simulated camera's pair of depth frames of one object of `food` at `scale`
/// (the empty support and the object on it) into `out`: `reference.png`, `object.png`,
/// `intrinsics.json` and the object's true size (`truth.json`). Returns the intrinsics.
pub fn render(scene: &Scene, food: &FeedType, scale: f64, seed: u64, out: &Path) -> Result<liftcell_core::vision::Intrinsics, liftcell_study::StudyError> {
    use liftcell_study::{StudyError, results};
    use rand::SeedableRng;
    let sample = liftcell_core::food::FoodSample::at_scale(&food.spec, scale);
    let cam = liftcell_sim_rapier::camera::DepthCamera::new(&scene.camera);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (reference, object) = liftcell_sim_rapier::render_frames(&cam, &sample.shape, &mut rng);
    std::fs::create_dir_all(out).map_err(|e| StudyError::Io { path: out.to_owned(), source: e })?;
    for (name, image) in [("reference.png", &reference), ("object.png", &object)] {
        let path = out.join(name);
        image.write_png(&path).map_err(|e| StudyError::Io { path: path.clone(), source: std::io::Error::other(e) })?;
    }
    let k = cam.intrinsics();
    results::write_json_atomic(&out.join("intrinsics.json"), &k)?;
    let truth = serde_json::json!({
        "food": sample.type_name,
        "scale": sample.scale,
        "l_a_mm": sample.ground_truth_feature_mm("l_a"),
        "w_a_mm": sample.ground_truth_feature_mm("w_a"),
    });
    results::write_json_atomic(&out.join("truth.json"), &truth)?;
    Ok(k)
}
