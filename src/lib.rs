//! liftcell: the command line's library. It puts the crates together into the program a user
//! runs: the compiled-in backends ([`backends`]) and food types ([`foods`]), scene loading
//! with both ([`load_scene`]), studies as the CLI runs them ([`study`]), the result files of a
//! run or a study ([`results`], [`plots`])
//! the tools that inspect a cell ([`tools`]: trace, force sweep, vision evaluation, the
//! plugin scan), the episode viewer ([`view`]) and the MCAP export ([`export`]). `src/main.rs` only parses arguments and calls these.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod export;
pub mod plots;
pub mod results;
pub mod ros2;
pub mod study;
pub mod tools;
pub mod view;

use liftcell_core::backend::Backends;
use liftcell_core::error::SceneError;
use liftcell_core::food::FoodRegistry;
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
pub fn installer(
    scene: &Scene,
    feed: &[FeedType],
    algorithm: liftcell_core::learn::Algorithm,
) -> Result<Box<liftcell_core::backend::BackendInstaller>, String> {
    let backend = backends().installer(scene)?;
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

/// [`foods`], with every run-time plugin probed in a child process before this one loads it
/// ([`tools::probe_plugin`]): what the CLI loads scenes with.
pub fn foods_probed() -> FoodRegistry {
    let mut r = foods();
    r.set_probe(Arc::new(tools::probe_plugin));
    r
}

/// Reads and checks a scene with the compiled-in backends and food types (plugins probed):
/// every problem of the file, its backend section and its feed, located at `file:line:col`.
pub fn load_scene(path: &Path) -> Result<(Scene, Vec<FeedType>), SceneError> {
    Scene::load_with_feed(path, &mut foods_probed(), &backends())
}

/// [`load_scene`] without the probe (plugins load in this process): for tests and programs
/// that trust their plugins.
pub fn load_scene_unprobed(path: &Path) -> Result<(Scene, Vec<FeedType>), SceneError> {
    Scene::load_with_feed(path, &mut foods(), &backends())
}
