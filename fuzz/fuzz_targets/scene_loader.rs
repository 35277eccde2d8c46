//! The scene loader on arbitrary text: composition, parsing, every value check and the feed
//! resolution answer with located issues or a scene — no panic, no hang. Includes resolve
//! against the repository's `scenes/` folder, so the text may pull in the shipped cell.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let mut registry = liftcell::foods();
    let at = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/fuzz.ron"));
    let _ = liftcell::backends().scene_from_str(text, at, &mut registry);
});
