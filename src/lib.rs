//! liftcell: the command line's library. Studies, their results and the compiled-in
//! backends and food types are the study crate's ([`liftcell_study`], re-exported here as
//! [`backends`], [`foods`], [`installer`], [`load_scene_unprobed`]); this crate adds what only
//! the program a user runs needs: loading scenes with every run-time plugin probed in a child
//! process first ([`load_scene`]), the tools that inspect a cell ([`tools`]: trace, force
//! sweep, vision evaluation, the plugin scan), the episode viewer ([`view`]), the MCAP export
//! ([`export`]) and the emulator's ROS 2 camera node ([`ros2`]). `src/main.rs` only parses
//! arguments and calls these.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod export;
pub mod ros2;
pub mod tools;
pub mod view;

pub use liftcell_study::{backends, foods, installer, load_scene_unprobed};

use liftcell_core::error::SceneError;
use liftcell_core::food::FoodRegistry;
use liftcell_core::scene::{FeedType, Scene};
use std::path::Path;
use std::sync::Arc;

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
    backends().load_scene(path, &mut foods_probed())
}
