//! Test fixture: a food plugin that takes down the process that loads it — its entry point
//! aborts (`LIFTCELL_TEST_PLUGIN=abort`, the default) or never returns (`hang`).
//! `liftcell plugins` and `check` must refuse it with the reason and go on
//! (tests/food_plugins.rs).
#![forbid(unsafe_code)]

use liftcell_food_abi::{FixedStr, FoodDescriptor, export_food_after};

/// What the entry point does before answering.
pub fn misbehave() {
    match std::env::var("LIFTCELL_TEST_PLUGIN").as_deref() {
        Ok("hang") => loop {
            std::thread::sleep(std::time::Duration::from_secs(1));
        },
        _ => std::process::abort(),
    }
}

/// The descriptor it would answer with.
pub const CRASHER: FoodDescriptor = FoodDescriptor { name: FixedStr::new("crasher"), ..FoodDescriptor::TEMPLATE };

export_food_after!(misbehave(), CRASHER);
