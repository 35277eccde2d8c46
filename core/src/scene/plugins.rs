//! Where run-time food plugins are found.

use super::*;

/// The folders searched for plugins named without a path: beside the running executable and
/// in its `deps/` (cargo's layout: `cargo build` puts plugins beside the executable, `cargo
/// test` leaves them in `deps/`), then each folder of `LIFTCELL_PLUGIN_PATH`.
pub fn plugin_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(dir) = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_owned)) {
        if dir.ends_with("deps") {
            dirs.extend(dir.parent().map(Path::to_owned));
            dirs.push(dir);
        } else {
            dirs.push(dir.clone());
            dirs.push(dir.join("deps"));
        }
    }
    if let Some(paths) = std::env::var_os("LIFTCELL_PLUGIN_PATH") {
        dirs.extend(std::env::split_paths(&paths));
    }
    dirs
}

/// Finds a run-time plugin: a path (relative ones already resolved against the scene), or a
/// bare library name looked up beside the running executable (and in its `deps/`), then in
/// each folder of `LIFTCELL_PLUGIN_PATH`, with the platform's file name (`libNAME.so`,
/// `NAME.dll`, …).
pub fn find_plugin(entry: &Path) -> Result<PathBuf, String> {
    let is_name = entry.components().count() == 1 && entry.extension().is_none();
    if !is_name {
        return if entry.is_file() { Ok(entry.to_owned()) } else { Err(format!("no plugin file at {}", entry.display())) };
    }
    let file = liftcell_food_abi::plugin_file_name(&entry.to_string_lossy());
    let dirs = plugin_dirs();
    dirs.iter().map(|d| d.join(&file)).find(|p| p.is_file()).ok_or_else(|| {
        format!(
            "plugin `{}` not found: no {file} in {}; build it with `cargo build --release -p {}` or set LIFTCELL_PLUGIN_PATH",
            entry.display(),
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "),
            entry.to_string_lossy().replace('_', "-")
        )
    })
}
