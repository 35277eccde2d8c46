//! The minimal holding force of an object (bisection over constant forces) and force sweeps.

use crate::error::StudyError;
use liftcell_core::backend::BackendInstaller;
use liftcell_core::cell::{CellBuilder, FoodFeed, ForcePolicy, run_cell};
use liftcell_core::control::LoadRelease;
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::scene::{FeedType, Scene};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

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
        liftcell_core::episode::friction_limit_n(self.mass_kg, self.friction, self.pad_tilt_rad, gravity_m_s2)
    }

    /// The textbook limit between parallel pads, `m·g/(2μ)` (the pad tilt ignored).
    pub fn parallel_estimate_n(&self, gravity_m_s2: f64) -> f64 {
        liftcell_core::episode::friction_limit_n(self.mass_kg, self.friction, 0.0, gravity_m_s2)
    }
}

/// Holds or drops: one episode with a constant desired force at a fixed scale.
fn holds(scene: &Arc<Scene>, feed: &FoodFeed, force_n: f64, backend: &BackendInstaller) -> Option<EpisodeRecord> {
    let policies = vec![ForcePolicy::Fixed { force_n }; feed.types.len()];
    let mut app = CellBuilder::new(scene.clone(), feed.clone(), policies).rollout(0).episodes(1).seed(0).build(backend);
    run_cell(&mut app, |_| {}).into_iter().next().filter(|r| r.held())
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
) -> Result<MinForce, StudyError> {
    let mut scene = scene.clone();
    // A constant force needs no features: skip rendering and measuring them.
    scene.features = liftcell_core::scene::FeatureSource::GroundTruth;
    if quasi_static {
        scene.controller.load_release = LoadRelease::SETTLED;
    }
    let scene = Arc::new(scene);
    let spec = food.spec.clone();
    let sample = liftcell_core::food::FoodSample::at_scale(&spec, scale);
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
            return Err(StudyError::MinForce(format!(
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
pub fn sweep_forces(actions: &liftcell_core::learn::ActionSpace) -> Vec<f64> {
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
) -> Result<Vec<EpisodeRecord>, StudyError> {
    let jobs: Vec<(f64, f64)> = forces.iter().flat_map(|&f| scales.iter().map(move |&sc| (f, sc))).collect();
    jobs.par_iter()
        .map(|&(force_n, scale)| {
            let feed = FoodFeed::fixed(vec![food.clone()], 0, scale);
            let mut app = CellBuilder::new(scene.clone(), feed, vec![ForcePolicy::Fixed { force_n }]).rollout(0).episodes(1).seed(0).build(backend);
            let r = run_cell(&mut app, |_| {}).into_iter().next();
            progress();
            r.ok_or_else(|| StudyError::MinForce(format!("the episode at {force_n} N, scale {scale} gave no record (skipped or stopped by its backend)")))
        })
        .collect()
}
