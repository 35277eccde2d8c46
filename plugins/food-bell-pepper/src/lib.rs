//! liftcell-food-bell-pepper: a bell pepper, written outside the core as a run-time plugin.
//!
//! This crate is the worked example of a food-type plugin. It depends only on
//! `liftcell-food-abi`, fills one `const` descriptor and exports it; liftcell loads the
//! built `cdylib` when a scene lists it under `food.plugins`, checks the ABI version and every
//! value, and from then on treats the pepper like any compiled-in food.
//!
//! The numbers: a blocky bell pepper lying on its side, 95 mm long and 80 mm across, 170 g (a
//! typical medium pepper; it is hollow, so lighter than its volume suggests). Its four lobes
//! make it a short cylinder more than an ellipsoid for a pinch; an ellipsoid (the convex hull
//! the simulation has to use for one) rolls between the curved fingertip pads, so whether a
//! constant 8 N held it changed from one scale to the next (measured), where the cylinder
//! holds from 3 N on at every scale. Sizes vary by `s ~ Normal(1.0, 0.08)`. Its waxy skin grips silicone less than a
//! lettuce (μ = 0.45, assumed), so `m·g/(2μ)` is 1.0–3.2 N over the size range. The learner
//! acts over 1.5–8 N, and 8 N is the most ever commanded: a light, delicate fruit never needs
//! more. The wall gives little (stiffness 12 kN/m) and bruises above about 100 kPa (assumed
//! values).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use liftcell_food_abi::{Bins, Feature, FixedStr, FoodDescriptor, SHAPE_CYLINDER, export_food};

/// The bell pepper's descriptor.
pub const BELL_PEPPER: FoodDescriptor = FoodDescriptor {
    name: FixedStr::new("bell-pepper"),
    version: FixedStr::new(env!("CARGO_PKG_VERSION")),
    shape: SHAPE_CYLINDER,
    length_m: 0.095,
    width_m: 0.080,
    height_m: 0.080,
    mass_kg: 0.170,
    friction: 0.45,
    scale_mean: 1.0,
    scale_std: 0.08,
    scale_min: 0.8,
    scale_max: 1.2,
    stiffness_n_per_m: 12_000.0,
    damping_ratio: 1.0,
    damage_pressure_kpa: 100.0,
    max_grasp_force_n: 8.0,
    actions_n: 10,
    actions_min_n: 1.5,
    actions_max_n: 8.0,
    grasp_force: Bins { min: 0.0, max: 10.0, bins: 10 },
    disturbance: Bins { min: 0.0, max: 3.0, bins: 5 },
    feature_count: 2,
    features: [
        Feature { name: FixedStr::new("l_a"), bins: Bins { min: 75.0, max: 115.0, bins: 4 } },
        Feature { name: FixedStr::new("w_a"), bins: Bins { min: 62.0, max: 98.0, bins: 4 } },
        Feature::NONE,
        Feature::NONE,
        Feature::NONE,
        Feature::NONE,
        Feature::NONE,
        Feature::NONE,
    ],
    ..FoodDescriptor::TEMPLATE
};

export_food!(BELL_PEPPER);
