//! Discretisation of continuous signals and the force action space (docs/design.md §6).

use serde::{Deserialize, Serialize};

/// Bins a value over `[min, max]` into `bins` bins:
/// `clamp(floor((x − min)/(max − min)·n), 0, n−1)` (docs/design.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Discretiser {
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin.
    pub max: f64,
    /// Number of bins (≥ 1).
    pub bins: usize,
}

impl Discretiser {
    /// The bin of `x`. Non-finite values land in the outermost bins (NaN in bin 0), so a bad
    /// sensor value can never index outside a table.
    pub fn bin(&self, x: f64) -> usize {
        let t = (x - self.min) / (self.max - self.min) * self.bins as f64;
        if t.is_nan() {
            return 0;
        }
        (t.floor().max(0.0) as usize).min(self.bins - 1)
    }
}

/// Discrete grasp-force actions: action `k` means `min + k·(max − min)/(n − 1)` newtons.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpace {
    /// Number of actions `a_n` (≥ 2).
    pub n: usize,
    /// Force of action 0, N.
    pub min_n: f64,
    /// Force of action `n − 1`, N.
    pub max_n: f64,
}

impl ActionSpace {
    /// Desired grasp force of action `a`, N.
    pub fn force_n(&self, a: usize) -> f64 {
        self.min_n + a as f64 * (self.max_n - self.min_n) / (self.n - 1) as f64
    }

    /// The middle action, `(a_n − 1)/2` rounded down: where the learners' outer loop starts.
    pub fn middle(&self) -> usize {
        (self.n.max(1) - 1) / 2
    }

    /// Action index normalised to [0, 1]: `a/(a_n − 1)`.
    pub fn fraction(&self, a: usize) -> f64 {
        a as f64 / (self.n - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discretisation_follows_the_spec_formula() {
        let d = Discretiser { min: 100.0, max: 150.0, bins: 10 };
        assert_eq!(d.bin(100.0), 0);
        assert_eq!(d.bin(104.999), 0);
        assert_eq!(d.bin(105.0), 1);
        assert_eq!(d.bin(149.9), 9);
        assert_eq!(d.bin(150.0), 9, "the upper edge is clamped into the last bin");
        assert_eq!(d.bin(10.0), 0);
        assert_eq!(d.bin(1e9), 9);
        assert_eq!(d.bin(f64::NAN), 0);
        assert_eq!(d.bin(f64::INFINITY), 9);
        assert_eq!(d.bin(f64::NEG_INFINITY), 0);
    }

    #[test]
    fn actions_span_the_force_range() {
        let a = ActionSpace { n: 20, min_n: 1.5, max_n: 30.0 };
        assert_eq!(a.force_n(0), 1.5);
        assert!((a.force_n(19) - 30.0).abs() < 1e-12);
        assert!((a.force_n(1) - 3.0).abs() < 1e-12);
        assert_eq!(a.fraction(19), 1.0);
    }
}
