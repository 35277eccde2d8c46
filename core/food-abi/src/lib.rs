//! liftcell-food-abi: the contract between liftcell and a food-type plugin loaded at run time.
//!
//! A run-time plugin is a `cdylib` that exports one C-ABI function, [`ENTRY_SYMBOL`], which
//! returns a pointer to a `#[repr(C)]` [`FoodDescriptor`] in static memory. Nothing but plain
//! data crosses the boundary: fixed-size NUL-terminated strings, numbers and fixed arrays, no
//! `String`, `Vec`, trait object or allocation, so host and plugin may be built by different
//! compilers. The descriptor starts with [`ABI_VERSION`] and its own size; the host reads
//! those two words first and refuses anything else.
//!
//! A plugin is three lines plus its data:
//!
//! ```
//! use liftcell_food_abi::*;
//! pub const PEPPER: FoodDescriptor = FoodDescriptor {
//!     name: FixedStr::new("bell-pepper"),
//!     version: FixedStr::new("0.1.0"),
//!     ..FoodDescriptor::TEMPLATE
//! };
//! export_food!(PEPPER);
//! # assert_eq!(PEPPER.name.as_str().unwrap(), "bell-pepper");
//! ```
//!
//! With the `host` feature, [`load`] opens a plugin file, checks the version and size, and
//! copies the descriptor into owned Rust values ([`PluginFood`]). The library is never
//! unloaded (a Rust `cdylib` with thread-local destructors crashes on unload): it is leaked
//! on purpose and stays mapped for the life of the process.
#![warn(missing_docs)]
#![cfg_attr(not(feature = "host"), forbid(unsafe_code))]

/// The version of [`FoodDescriptor`]'s layout. Bump it on any change to the struct.
pub const ABI_VERSION: u32 = 1;

/// The name of the exported entry point (NUL-terminated for the loader).
pub const ENTRY_SYMBOL: &[u8] = b"liftcell_food_descriptor\0";

/// How many visual features a descriptor can list.
pub const MAX_FEATURES: usize = 8;

/// Shape family: a cylinder lying with its axis along the object's length.
pub const SHAPE_CYLINDER: u32 = 1;
/// Shape family: a capsule (a cylinder with hemispherical ends), length end to end.
pub const SHAPE_CAPSULE: u32 = 2;
/// Shape family: an ellipsoid with the three full axes given.
pub const SHAPE_ELLIPSOID: u32 = 3;

/// A fixed-capacity, NUL-terminated UTF-8 string.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct FixedStr<const N: usize>(pub [u8; N]);

impl<const N: usize> FixedStr<N> {
    /// The string `s`; fails to compile (in a `const`) if it does not fit with its NUL.
    pub const fn new(s: &str) -> Self {
        let bytes = s.as_bytes();
        assert!(bytes.len() < N, "string too long for its FixedStr");
        let mut out = [0u8; N];
        let mut i = 0;
        while i < bytes.len() {
            out[i] = bytes[i];
            i += 1;
        }
        Self(out)
    }

    /// The text up to the first NUL, or why it is not a valid string.
    pub fn as_str(&self) -> Result<&str, String> {
        let end = self.0.iter().position(|&b| b == 0).ok_or_else(|| format!("string of {N} bytes has no terminating NUL"))?;
        std::str::from_utf8(&self.0[..end]).map_err(|e| format!("string is not UTF-8: {e}"))
    }
}

impl<const N: usize> std::fmt::Debug for FixedStr<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str().unwrap_or("<invalid>"))
    }
}

/// A discretisation: `bins` bins over `[min, max]`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bins {
    /// Lower edge.
    pub min: f64,
    /// Upper edge.
    pub max: f64,
    /// Number of bins.
    pub bins: u32,
}

/// One visual feature of the learner's outer state.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feature {
    /// Feature name (`l_a`, `w_a`, `w_b`, `w_c`, `h_a`, `h_b`, `h_c`).
    pub name: FixedStr<8>,
    /// Its range, mm, and bins.
    pub bins: Bins,
}

impl Feature {
    /// An unused slot.
    pub const NONE: Feature = Feature { name: FixedStr([0; 8]), bins: Bins { min: 0.0, max: 0.0, bins: 0 } };
}

/// Everything liftcell needs to know about one food type, as plain C data (version 1).
/// Lengths in metres at scale 1, masses in kg, forces in N, pressures in kPa.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoodDescriptor {
    /// Must be [`ABI_VERSION`].
    pub abi_version: u32,
    /// Must be `size_of::<FoodDescriptor>()`.
    pub size: u32,
    /// Type name, as scenes refer to it.
    pub name: FixedStr<32>,
    /// The plugin's version.
    pub version: FixedStr<16>,
    /// [`SHAPE_CYLINDER`], [`SHAPE_CAPSULE`] or [`SHAPE_ELLIPSOID`].
    pub shape: u32,
    /// Length along the object's long axis, m.
    pub length_m: f64,
    /// Width across the axis (horizontal, the pinch direction), m.
    pub width_m: f64,
    /// Height (vertical), m. Cylinders and capsules need `height_m == width_m`.
    pub height_m: f64,
    /// Mass at scale 1, kg; `0` to use `density_kg_m3` instead.
    pub mass_kg: f64,
    /// Density, kg/m³, used when `mass_kg` is 0.
    pub density_kg_m3: f64,
    /// Coulomb friction against the pad silicone.
    pub friction: f64,
    /// Per-episode scale `s ~ Normal(mean, std)` clamped to `[min, max]`.
    pub scale_mean: f64,
    /// Standard deviation of the scale.
    pub scale_std: f64,
    /// Lower clamp of the scale.
    pub scale_min: f64,
    /// Upper clamp of the scale.
    pub scale_max: f64,
    /// Contact stiffness of the flesh under a pad, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping ratio of the flesh (1 = critically damped).
    pub damping_ratio: f64,
    /// Pressure above which the food is damaged, kPa.
    pub damage_pressure_kpa: f64,
    /// Largest grasp force ever commanded, N.
    pub max_grasp_force_n: f64,
    /// Number of force actions of its learner.
    pub actions_n: u32,
    /// Smallest force action, N.
    pub actions_min_n: f64,
    /// Largest force action, N.
    pub actions_max_n: f64,
    /// Discretisation of the grasp force, N.
    pub grasp_force: Bins,
    /// Discretisation of the force disturbance, N.
    pub disturbance: Bins,
    /// How many entries of `features` are used.
    pub feature_count: u32,
    /// The outer state's visual features, in order.
    pub features: [Feature; MAX_FEATURES],
    /// Vision: keep difference pixels strictly above this, mm.
    pub vision_threshold_mm: u32,
    /// Vision: side of the opening kernel, px.
    pub vision_kernel_px: u32,
    /// Vision: opening iterations.
    pub vision_open_iterations: u32,
    /// Vision: smallest contour area, px².
    pub vision_min_area_px: f64,
    /// Vision: largest contour area, px².
    pub vision_max_area_px: f64,
    /// Vision: median window for depths, px.
    pub vision_median_window_px: u32,
}

impl FoodDescriptor {
    /// A starting point with the version fields filled and the thesis's vision defaults;
    /// every food value is zero and must be set (the host validates them).
    pub const TEMPLATE: FoodDescriptor = FoodDescriptor {
        abi_version: ABI_VERSION,
        size: std::mem::size_of::<FoodDescriptor>() as u32,
        name: FixedStr([0; 32]),
        version: FixedStr([0; 16]),
        shape: 0,
        length_m: 0.0,
        width_m: 0.0,
        height_m: 0.0,
        mass_kg: 0.0,
        density_kg_m3: 0.0,
        friction: 0.0,
        scale_mean: 1.0,
        scale_std: 0.0,
        scale_min: 1.0,
        scale_max: 1.0,
        stiffness_n_per_m: 0.0,
        damping_ratio: 1.0,
        damage_pressure_kpa: 0.0,
        max_grasp_force_n: 0.0,
        actions_n: 0,
        actions_min_n: 0.0,
        actions_max_n: 0.0,
        grasp_force: Bins { min: 0.0, max: 0.0, bins: 0 },
        disturbance: Bins { min: 0.0, max: 0.0, bins: 0 },
        feature_count: 0,
        features: [Feature::NONE; MAX_FEATURES],
        vision_threshold_mm: 15,
        vision_kernel_px: 2,
        vision_open_iterations: 5,
        vision_min_area_px: 500.0,
        vision_max_area_px: 100_000.0,
        vision_median_window_px: 5,
    };
}

/// The signature of [`ENTRY_SYMBOL`].
pub type EntryFn = unsafe extern "C" fn() -> *const FoodDescriptor;

/// Exports a `const` [`FoodDescriptor`] as the plugin's entry point. The function never
/// unwinds into the host: a panic (there is none in returning a static) yields null, which
/// the host reports.
#[macro_export]
macro_rules! export_food {
    ($descriptor:expr) => {
        /// The plugin's entry point (C ABI): a pointer to its static food descriptor.
        #[unsafe(no_mangle)]
        pub extern "C" fn liftcell_food_descriptor() -> *const $crate::FoodDescriptor {
            static DESCRIPTOR: $crate::FoodDescriptor = $descriptor;
            ::std::panic::catch_unwind(|| &DESCRIPTOR as *const $crate::FoodDescriptor).unwrap_or(::std::ptr::null())
        }
    };
}

/// [`export_food!`] whose entry point first evaluates `$before`: for test fixtures of a
/// plugin that aborts, crashes or hangs while it is loaded (the host must survive it).
#[doc(hidden)]
#[macro_export]
macro_rules! export_food_after {
    ($before:expr, $descriptor:expr) => {
        /// The plugin's entry point (C ABI), after `$before`.
        #[unsafe(no_mangle)]
        pub extern "C" fn liftcell_food_descriptor() -> *const $crate::FoodDescriptor {
            static DESCRIPTOR: $crate::FoodDescriptor = $descriptor;
            $before;
            &DESCRIPTOR as *const $crate::FoodDescriptor
        }
    };
}

#[cfg(feature = "host")]
mod host;
#[cfg(feature = "host")]
pub use host::{LoadError, PluginFood, load, plugin_file_name};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_strings_round_trip_and_reject_garbage() {
        let s: FixedStr<8> = FixedStr::new("w_a");
        assert_eq!(s.as_str().unwrap(), "w_a");
        assert!(FixedStr::<4>([b'a'; 4]).as_str().unwrap_err().contains("NUL"));
        assert!(FixedStr::<4>([0xff, 0, 0, 0]).as_str().unwrap_err().contains("UTF-8"));
    }

    #[test]
    fn the_template_carries_the_version_and_size() {
        assert_eq!(FoodDescriptor::TEMPLATE.abi_version, ABI_VERSION);
        assert_eq!(FoodDescriptor::TEMPLATE.size as usize, std::mem::size_of::<FoodDescriptor>());
    }
}
