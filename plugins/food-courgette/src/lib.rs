//! liftcell-food-courgette: the three courgettes of the thesis's real-world experiment
//! (docs/design.md §8) as a compiled-in food type.
//!
//! | courgette | mass | l_a | w_a |
//! |---|---|---|---|
//! | small | 259 g | 21.5 cm | 4.5 cm |
//! | medium | 318 g | 23.5 cm | 5.0 cm |
//! | large | 428 g | 25.0 cm | 5.5 cm |
//!
//! Each episode picks one of the three at random, as the thesis did. A courgette is modelled
//! as a capsule (rounded ends) of that length and width. Friction 0.6 (a waxy skin on
//! silicone, assumed); the friction limit `m·g/(2μ)` is then 2.1–3.5 N, inside the real-world
//! action range of 1.5–15 N. Firm flesh: stiffness 20 kN/m, bruising above 150 kPa
//! (assumed values of the order reported for firm vegetables).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use liftcell_core::food::{BodyKind, Compliance, FoodSample, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution, SoftBody};
use liftcell_core::learn::{ActionSpace, Discretiser, FeatureBins, LearnerRanges};
use rand::Rng;

/// The three courgettes: `(mass kg, length m, width m)`.
#[allow(clippy::approx_constant)] // 0.318 kg is a courgette, not 1/π
pub const COURGETTES: [(f64, f64, f64); 3] = [(0.259, 0.215, 0.045), (0.318, 0.235, 0.050), (0.428, 0.250, 0.055)];

/// Courgette flesh as a deformable body (`body: Some(Soft)` in a scene's feed entry): firm
/// flesh of the order of the low-MPa moduli reported for cucumber and potato parenchyma
/// (Mohsenin, *Physical Properties of Plant and Animal Materials*, 1986), a nearly
/// incompressible tissue (ν = 0.35), yield at 250 kPa von Mises (assumed), bruised past
/// 0.2 cm³ of yielded flesh (assumed).
pub const SOFT: SoftBody = SoftBody { young_modulus_kpa: 2000.0, poisson_ratio: 0.35, yield_stress_kpa: 250.0, bruise_volume_mm3: 200.0, cell_mm: 10.0 };

/// The courgette food type.
#[derive(Debug, Clone, Copy, Default)]
pub struct Courgette;

impl FoodType for Courgette {
    fn name(&self) -> &str {
        "courgette"
    }

    fn version(&self) -> &str {
        env!("CARGO_PKG_VERSION")
    }

    /// The medium courgette; `sample` picks one of the three.
    fn spec(&self) -> FoodSpec {
        let (mass, length, width) = COURGETTES[1];
        FoodSpec {
            name: "courgette".into(),
            shape: FoodShape::Capsule { radius_m: 0.5 * width, length_m: length },
            mass: Mass::Kg(mass),
            friction: 0.6,
            scale: ScaleDistribution { mean: 1.0, std: 0.0, min: 0.9, max: 1.1 },
            compliance: Compliance { stiffness_n_per_m: 20_000.0, damping_ratio: 1.0 },
            damage_pressure_kpa: 150.0,
            body: BodyKind::Rigid,
            soft: Some(SOFT),
            max_grasp_force_n: 15.0,
            // Thesis tables 7-2 and 7-3, real world.
            learning: LearnerRanges {
                actions: ActionSpace { n: 10, min_n: 1.5, max_n: 15.0 },
                features: vec![
                    FeatureBins { name: "l_a".into(), bins: Discretiser { min: 210.0, max: 235.0, bins: 3 } },
                    FeatureBins { name: "w_a".into(), bins: Discretiser { min: 35.0, max: 45.0, bins: 3 } },
                ],
                grasp_force: Discretiser { min: 0.0, max: 10.0, bins: 10 },
                disturbance: Discretiser { min: 0.0, max: 3.0, bins: 5 },
            },
            vision: Default::default(),
        }
    }

    /// One of the three courgettes, uniformly. The spec's shape and mass are those of the
    /// medium one; a scene that overrides them rescales all three alike, and the sample's
    /// `scale` is its length relative to the medium courgette's.
    fn sample(&self, spec: &FoodSpec, rng: &mut dyn rand::RngCore) -> FoodSample {
        let (mass, length, width) = COURGETTES[rng.random_range(0..COURGETTES.len())];
        let (base_mass, base_length, base_width) = COURGETTES[1];
        let [spec_length, spec_width, _] = spec.shape.extents_m();
        let mut sample = FoodSample::at_scale(spec, length / base_length);
        let (length, width) = (length * spec_length / base_length, width * spec_width / base_width);
        sample.shape = FoodShape::Capsule { radius_m: 0.5 * width, length_m: length };
        sample.mass_kg = match spec.mass {
            Mass::Kg(m) => mass * m / base_mass,
            Mass::DensityKgM3(_) => spec.mass.of(&sample.shape, 1.0),
        };
        sample
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn draws_are_the_three_thesis_courgettes() {
        let spec = Courgette.spec();
        assert!(spec.check("food").is_empty(), "{:?}", spec.check("food"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..60 {
            let s = Courgette.sample(&spec, &mut rng);
            let l = s.ground_truth_feature_mm("l_a").unwrap().round() as i64;
            let w = s.ground_truth_feature_mm("w_a").unwrap().round() as i64;
            let (m, _, _) = COURGETTES.iter().find(|c| (c.1 * 1e3).round() as i64 == l).expect("a thesis length");
            assert!((s.mass_kg - m).abs() < 1e-12);
            seen.insert((l, w));
        }
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![(215, 45), (235, 50), (250, 55)]);
    }
}
