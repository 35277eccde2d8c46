//! Test fixture: a food plugin built "against" a future ABI version. liftcell must refuse
//! it with a message naming both versions (tests/food_plugins.rs).
#![forbid(unsafe_code)]

use liftcell_food_abi::{ABI_VERSION, FixedStr, FoodDescriptor, export_food};

/// A descriptor whose version word is not this liftcell's.
pub const FUTURE: FoodDescriptor = FoodDescriptor { abi_version: ABI_VERSION + 1, name: FixedStr::new("future-fruit"), ..FoodDescriptor::TEMPLATE };

export_food!(FUTURE);
