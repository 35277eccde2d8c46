//! The host side: open a plugin file, check it, copy its descriptor out. The only `unsafe`
//! code of liftcell's food plugins lives here.

use crate::{ABI_VERSION, ENTRY_SYMBOL, EntryFn, FoodDescriptor};
use std::path::{Path, PathBuf};

/// Why a plugin file was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LoadError {
    /// The file could not be opened as a shared library.
    Open {
        /// The file.
        path: PathBuf,
        /// The loader's message.
        reason: String,
    },
    /// The library does not export the entry point.
    MissingEntry {
        /// The file.
        path: PathBuf,
    },
    /// The entry point returned null.
    NullDescriptor {
        /// The file.
        path: PathBuf,
    },
    /// Built against another ABI version.
    AbiVersion {
        /// The file.
        path: PathBuf,
        /// What it says.
        found: u32,
    },
    /// Same version number, different layout size: a broken or mismatched build.
    Size {
        /// The file.
        path: PathBuf,
        /// What it says.
        found: u32,
    },
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let expected_size = std::mem::size_of::<FoodDescriptor>();
        match self {
            LoadError::Open { path, reason } => write!(f, "cannot load food plugin {}: {reason}", path.display()),
            LoadError::MissingEntry { path } => write!(
                f,
                "{} is not a liftcell food plugin: it exports no `{}` symbol",
                path.display(),
                String::from_utf8_lossy(&ENTRY_SYMBOL[..ENTRY_SYMBOL.len() - 1])
            ),
            LoadError::NullDescriptor { path } => write!(f, "food plugin {} returned no descriptor", path.display()),
            LoadError::AbiVersion { path, found } => write!(
                f,
                "food plugin {} was built against food ABI version {found}, this liftcell speaks version {ABI_VERSION}: rebuild the plugin against liftcell-food-abi {}",
                path.display(),
                env!("CARGO_PKG_VERSION")
            ),
            LoadError::Size { path, found } => write!(
                f,
                "food plugin {} has a {found}-byte descriptor, ABI version {ABI_VERSION} has {expected_size} bytes: rebuild the plugin",
                path.display()
            ),
        }
    }
}

impl std::error::Error for LoadError {}

/// A loaded plugin: where it came from and a copy of its descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct PluginFood {
    /// The library file.
    pub path: PathBuf,
    /// The descriptor, copied out of the library.
    pub descriptor: FoodDescriptor,
}

/// The platform's file name of a library called `stem` (`libstem.so`, `libstem.dylib`,
/// `stem.dll`).
pub fn plugin_file_name(stem: &str) -> String {
    libloading::library_filename(stem).to_string_lossy().into_owned()
}

/// Loads the plugin at `path`, checks its ABI version and descriptor size, and copies the
/// descriptor. The library stays loaded for the rest of the process.
pub fn load(path: &Path) -> Result<PluginFood, LoadError> {
    let path_buf = path.to_owned();
    // SAFETY: loading a library runs its initialisers; a liftcell plugin has none beyond
    // what rustc emits. This is the documented risk of any plugin system.
    let library = unsafe { libloading::Library::new(path) }.map_err(|e| {
        // libloading's message is "dlopen failed"; the loader's own reason is its source.
        let reason = match std::error::Error::source(&e) {
            Some(why) => format!("{e}: {why}"),
            None => e.to_string(),
        };
        LoadError::Open { path: path_buf.clone(), reason }
    })?;
    // Never unloaded: see the crate docs.
    let library: &'static libloading::Library = Box::leak(Box::new(library));
    // SAFETY: the symbol's type is the ABI's; a library exporting the name with another
    // signature is outside the contract.
    let entry: libloading::Symbol<'static, EntryFn> = unsafe { library.get(ENTRY_SYMBOL) }.map_err(|_| LoadError::MissingEntry { path: path_buf.clone() })?;
    // SAFETY: the entry takes no arguments and returns a pointer to static data.
    let ptr = unsafe { entry() };
    if ptr.is_null() {
        return Err(LoadError::NullDescriptor { path: path_buf });
    }
    // Only the two leading words are common to every version: read them first.
    // SAFETY: every descriptor version starts with `abi_version: u32, size: u32`.
    let [version, size] = unsafe { std::ptr::read_unaligned(ptr.cast::<[u32; 2]>()) };
    if version != ABI_VERSION {
        return Err(LoadError::AbiVersion { path: path_buf, found: version });
    }
    if size as usize != std::mem::size_of::<FoodDescriptor>() {
        return Err(LoadError::Size { path: path_buf, found: size });
    }
    // SAFETY: same version and size: the layout is this crate's `FoodDescriptor`, which is
    // plain `Copy` data valid for any bit pattern the plugin can put in it (no enums, no
    // references, no bool).
    let descriptor = unsafe { std::ptr::read_unaligned(ptr) };
    Ok(PluginFood { path: path_buf, descriptor })
}
