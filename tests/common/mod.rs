//! Helpers the integration tests share: where the repository is, the `liftcell` binary, the
//! shipped and test scenes, and their backends. Each test file uses only some of them.
#![allow(dead_code, reason = "each integration test is its own crate and uses only some helpers")]

use liftcell_core::backend::BackendInstaller;
use liftcell_core::scene::{FeedType, Scene};
use std::path::Path;
use std::process::Command;
use std::sync::Arc;

/// The repository's root (the package's manifest folder).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `liftcell` binary this test run built.
pub fn liftcell() -> Command {
    Command::new(env!("CARGO_BIN_EXE_liftcell"))
}

/// A shipped scene (`scenes/NAME`), with its feed, through the compiled-in backends and
/// food types.
pub fn scene(name: &str) -> (Scene, Vec<FeedType>) {
    liftcell::backends().load_scene(&root().join("scenes").join(name), &mut liftcell::foods()).unwrap()
}

/// A test scene (`tests/scenes/NAME`), with its feed.
pub fn test_scene(name: &str) -> (Arc<Scene>, Vec<FeedType>) {
    let (s, feed) = liftcell::backends().load_scene(&root().join("tests/scenes").join(name), &mut liftcell::foods()).unwrap();
    (Arc::new(s), feed)
}

/// The installer of the backend `scene` selects.
pub fn backend(scene: &Scene) -> Box<BackendInstaller> {
    liftcell::backends().installer(scene).unwrap()
}
