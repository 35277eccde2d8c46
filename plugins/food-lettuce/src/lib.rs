//! liftcell-food-lettuce: the thesis's simulated lettuce as a compiled-in food-type plugin.
//!
//! The thesis models a lettuce for collision as a cylinder and scales it every episode by
//! `s ~ Normal(0.9, 0.1)` (lengths × s, mass × s³; docs/design.md §7). It does not give the
//! base size, mass or friction; the values here are chosen so that
//! * the visual features fall inside the learner's ranges (thesis table 7-2):
//!   `l_a = 140·s` mm ∈ [100, 150] and `w_a = 70·s` mm ∈ [30, 80] for s ∈ [0.72, 1.07], and
//! * **the force decides**, with the spread the thesis's own baselines imply. LIFT without
//!   assumptions leaves its untried outer entries tied, so its first episodes all start at
//!   the middle force (15 N) and read the plant's hold rate there: 35.3 % in the thesis. Flat
//!   Q(λ), whose untried inner states tie the same way (docs/design.md §6), starts every hold
//!   there too and held 43.3 %. So about two heads in five held at the middle action of the
//!   thesis's plant. With the pads meeting the head parallel, a head is held by friction
//!   alone when the grip reaches `m·g/(2μ)`, which for 0.9 kg at s = 1 and μ = 0.19 runs from
//!   8.0 N (s = 0.7) over 16.9 N (s = 0.9) to 30.9 N (s = 1.1; the pads' slight convergence
//!   brings the tilt-corrected limit to 26 N, and the bisected minimum is 28.8 N). Over the
//!   size distribution the lowest action (1.5 N) then holds no head, the middle action about
//!   two in five and the top action (30 N) all but the largest (`liftcell force-sweep
//!   scenes/lettuce_sim.ron --objects 200`: 0 / 41.0 / 99.0 %, 0 / 40.5 / 99.0 % with the
//!   earlier 120 Hz × 8 physics; heads above s ≈ 1.14, about one draw in 150, cannot be held
//!   within the range). μ was set by that sweep (at 120 Hz × 8): 0.20 holds 47 % at the middle
//!   action, 0.185 leaves 97.5 % at the top; the size distribution, the
//!   learner's tables, the rewards and the action range are the thesis's, untouched.
//!
//! μ = 0.19 is a wet, waxy leaf on the pads' silicone (a lubricated contact; dry produce on
//! rubber reads 0.4–0.6). 0.9 kg is heavier than a real head of this size (1.7 g/cm³): with
//! a real density (~0.6 g/cm³) the same spread would need μ ≈ 0.07, an ice-like contact. The
//! two are one choice, the ratio `m/μ` that places the friction limits in the action range;
//! the soft-body scene (`scenes/lettuce_soft.ron`) keeps μ = 0.5, because its question is
//! another one: whether a head is held *without bruising*, which needs a holding force below
//! the bruising pressure (a wet μ puts the friction limit of most heads above it).
//! Draws are clamped to s ∈ [0.6, 1.25] so an extreme draw still fits the open hand.
//!
//! Flesh: a whole head gives a few millimetres under a firm pinch (stiffness 4 kN/m, an
//! assumed value of the right order for a compact head). Bruising above 40 kPa sustained for
//! 0.1 s: an assumed threshold (lettuce is among the most easily damaged produce), placed so
//! that squeezing with the top quarter of the 1.5–30 N range bruises (sustained peak
//! ≈ 24 kPa at 8 N, 35 kPa at 15 N, 47 kPa at 22 N).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use liftcell_core::food::{BodyKind, Compliance, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution, SoftBody};
use liftcell_core::learn::LearnerRanges;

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
            friction: 0.19,
            scale: ScaleDistribution { mean: 0.9, std: 0.1, min: 0.6, max: 1.25 },
            compliance: Compliance { stiffness_n_per_m: 4000.0, damping_ratio: 1.0 },
            damage_pressure_kpa: 40.0,
            body: BodyKind::Rigid,
            soft: Some(SOFT),
            max_grasp_force_n: 30.0,
            // Thesis tables 7-2 and 7-3, simulation.
            learning: LearnerRanges::thesis_lettuce(),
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
