//! liftcell-food-lettuce: the thesis's simulated lettuce as a compiled-in food-type plugin.
//!
//! The thesis models a lettuce for collision as a cylinder and scales it every episode by
//! `s ~ Normal(0.9, 0.1)` (lengths × s, mass × s³; SPEC §7). It does not give the base size or
//! mass; the values here are chosen so that
//! * the visual features fall inside the learner's ranges (thesis table 7-2):
//!   `l_a = 140·s` mm ∈ [100, 150] and `w_a = 70·s` mm ∈ [30, 80] for s ∈ [0.72, 1.07], and
//! * the friction-limited holding force `m·g/(2μ)` spans a good part of the 1.5–30 N action
//!   range: 0.9 kg at s = 1 and μ = 0.5 (a dry head against the pads' silicone) give
//!   1.9 N at s = 0.6, 8.8 N at s = 1 and 15.3 N at s = 1.2.
//!
//! 0.9 kg is heavier than a real head of this size (1.7 g/cm³): a real-density head would
//! need less than 5 N everywhere, too little to exercise the force range the thesis uses.
//! Draws are clamped to s ∈ [0.6, 1.25] so an extreme draw still fits the open hand.
//!
//! Flesh: a whole head gives a few millimetres under a firm pinch (stiffness 4 kN/m, an
//! assumed value of the right order for a compact head). Bruising above 40 kPa sustained for
//! 0.1 s: an assumed threshold (lettuce is among the most easily damaged produce) placed,
//! when it was set, so that squeezing with the top quarter of the 1.5–30 N range bruised
//! (sustained peak ≈ 24 kPa at 8 N, 35 kPa at 15 N, 47 kPa at 22 N). With the thesis's
//! pre-grasp the simulated pinch does not press a lettuce much harder than 8 N (README
//! "Known gaps"), so few grasps bruise now (0.7 % of LIFT's last window).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use liftcell_core::food::{BodyKind, Compliance, SoftBody, FoodLearning, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution};
use liftcell_core::learn::{ActionSpace, Discretiser, FeatureBins};

/// A lettuce head as a deformable body (`body: Some(Soft)` in a scene's feed entry).
pub const SOFT: SoftBody = SoftBody { young_modulus_kpa: 150.0, poisson_ratio: 0.25, yield_stress_kpa: 20.0, bruise_volume_mm3: 5000.0, cell_mm: 10.0 };

/// The lettuce food type.
#[derive(Debug, Clone, Copy, Default)]
pub struct Lettuce;

impl FoodType for Lettuce {
    fn name(&self) -> &str {
        "lettuce"
    }

    fn version(&self) -> &str {
        env!("CARGO_PKG_VERSION")
    }

    fn spec(&self) -> FoodSpec {
        FoodSpec {
            name: "lettuce".into(),
            shape: FoodShape::Cylinder { radius_m: 0.035, length_m: 0.140 },
            mass: Mass::Kg(0.9),
            friction: 0.245,
            scale: ScaleDistribution { mean: 0.9, std: 0.1, min: 0.6, max: 1.25 },
            compliance: Compliance { stiffness_n_per_m: 4000.0, damping_ratio: 1.0 },
            damage_pressure_kpa: 40.0,
            body: BodyKind::Rigid,
            soft: Some(SOFT),
            max_grasp_force_n: 30.0,
            // Thesis tables 7-2 and 7-3, simulation.
            learning: FoodLearning {
                actions: ActionSpace { n: 20, min_n: 1.5, max_n: 30.0 },
                features: vec![
                    FeatureBins { name: "l_a".into(), bins: Discretiser { min: 100.0, max: 150.0, bins: 10 } },
                    FeatureBins { name: "w_a".into(), bins: Discretiser { min: 30.0, max: 80.0, bins: 10 } },
                ],
                grasp_force: Discretiser { min: 0.0, max: 30.0, bins: 10 },
                disturbance: Discretiser { min: 0.0, max: 30.0, bins: 10 },
            },
            vision: Default::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use liftcell_core::food::FoodSample;

    #[test]
    fn features_of_typical_lettuces_fall_in_the_thesis_ranges() {
        let spec = Lettuce.spec();
        assert!(spec.check("food").is_empty(), "{:?}", spec.check("food"));
        for s in [0.75, 0.9, 1.05] {
            let x = FoodSample::at_scale(&spec, s);
            let l = x.ground_truth_feature_mm("l_a").unwrap();
            let w = x.ground_truth_feature_mm("w_a").unwrap();
            assert!((100.0..=150.0).contains(&l), "l_a {l}");
            assert!((30.0..=80.0).contains(&w), "w_a {w}");
        }
        let big = FoodSample::at_scale(&spec, 2.0);
        assert!((big.mass_kg - 0.9 * 8.0).abs() < 1e-12, "mass scales with s³");
    }
}
