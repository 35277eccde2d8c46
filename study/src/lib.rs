//! liftcell-study: one home for a study. It puts the compiled-in backends ([`backends`]) and
//! food types ([`foods`]) together with scenes ([`load_scene_unprobed`]), runs roll-outs with
//! their checkpoints, shards and merge ([`rollouts`], [`study`]), measures a run
//! ([`rollouts::metrics`]) and the thesis's claims ([`claims`]), and writes the results
//! files, plots and report ([`results`], [`plots`]).
//!
//! The words, as the README uses them: an *episode* is one grasp of one object; a
//! *roll-out* is one learner's sequence of episodes in its own cell, from its own random
//! stream; a *study* is the roll-outs of one algorithm at one seed and the files they write
//! (`liftcell run`: [`study::Study`], its roll-outs run by a [`rollouts::RolloutPlan`] into a
//! [`rollouts::RunResult`]); an *experiment* compares studies, algorithms × seeds, with the
//! figures, the claims table and the report (`liftcell experiment`: [`study::Experiment`]).
//!
//! The command line (`liftcell`) and the Python extension both depend on this crate, and
//! neither repeats what it checks; it links no CLI parsing, progress bars, MCAP or emulator.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod claims;
pub mod error;
pub mod plots;
pub mod results;
pub mod rollouts;
pub mod ros2;
pub mod study;
pub mod trip;

pub use error::StudyError;

use liftcell_core::backend::{BackendInstaller, Backends};
use liftcell_core::error::SceneError;
use liftcell_core::food::FoodRegistry;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use std::path::Path;
use std::sync::Arc;

/// The backends compiled into liftcell: the rapier simulation (`Sim`) and the real SDH2 with
/// its DSACON32m pads, or their emulator (`Sdh`).
pub fn backends() -> Backends {
    Backends::default().with::<liftcell_sim_rapier::SimRapierPlugin>().with::<liftcell_sdh::SdhPlugin>()
}

/// The installer of a scene's cells: its backend, with the scene's ROS 2 camera source and
/// live topics where it asks for them ([`ros2::extend`]; `algorithm` names the episodes'
/// rows on the live topic).
pub fn installer(scene: &Scene, feed: &[FeedType], algorithm: Algorithm) -> Result<Box<BackendInstaller>, StudyError> {
    // A field the backend cannot use is the scene's problem, at its line.
    let backend = backends().installer(scene).map_err(|e| StudyError::Scene(e.located(scene)))?;
    ros2::extend(scene, feed, algorithm, backend)
}

/// The food types compiled into liftcell (lettuce, courgette); run-time plugins are loaded
/// into it as scenes name them.
pub fn foods() -> FoodRegistry {
    let mut r = FoodRegistry::new();
    r.register(Arc::new(liftcell_food_lettuce::Lettuce));
    r.register(Arc::new(liftcell_food_courgette::Courgette));
    r
}

/// Reads and checks a scene with the compiled-in backends and food types, its run-time
/// plugins loaded in this process (the CLI probes them in a child process first): every
/// problem of the file, its backend section and its feed, located at `file:line:col`.
pub fn load_scene_unprobed(path: &Path) -> Result<(Scene, Vec<FeedType>), SceneError> {
    backends().load_scene(path, &mut foods())
}
