//! Imitated tactile afferents (docs/design.md §4, thesis 4-2).
//!
//! SA-I is the grasp force `F_g = (F_gl + F_gr)/2` from the two distal pads. FA-I is a
//! first-order Butterworth high-pass (5 Hz) of each finger's force, discretised with the
//! bilinear transform at the sensor rate: `F̃_g = max(|HP(F_gl)|, |HP(F_gr)|)`. The filter
//! coefficients are derived from the configured rate, never hard-coded. LIFT reads these two
//! only; the FA-II and SA-II channels of Romano et al. (2011) are not computed (nothing in
//! the cell would read them).

use bevy_ecs::prelude::*;

/// Coefficients of `y[n] = b0·(x[n] − x[n−1]) − a1·y[n−1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighPassCoefficients {
    /// Feed-forward gain.
    pub b0: f64,
    /// Feedback coefficient (note the sign convention above).
    pub a1: f64,
}

impl HighPassCoefficients {
    /// First-order Butterworth high-pass with cut-off `cutoff_hz` sampled at `rate_hz`,
    /// bilinear transform with pre-warping: `K = tan(π·fc/fs)`, `b0 = 1/(1+K)`,
    /// `a1 = (K−1)/(K+1)`.
    pub fn butterworth(cutoff_hz: f64, rate_hz: f64) -> Self {
        let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
        Self { b0: 1.0 / (1.0 + k), a1: (k - 1.0) / (k + 1.0) }
    }
}

/// A first-order high-pass filter with its one sample of memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighPass {
    coefficients: HighPassCoefficients,
    last_input: Option<f64>,
    last_output: f64,
}

impl HighPass {
    /// A filter at rest.
    pub fn new(coefficients: HighPassCoefficients) -> Self {
        Self { coefficients, last_input: None, last_output: 0.0 }
    }

    /// Filters one sample. The first sample primes the memory (output 0), so a pad that
    /// starts loaded does not produce a spurious step.
    pub fn step(&mut self, x: f64) -> f64 {
        let prev = self.last_input.replace(x).unwrap_or(x);
        let y = self.coefficients.b0 * (x - prev) - self.coefficients.a1 * self.last_output;
        self.last_output = y;
        y
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.last_input = None;
        self.last_output = 0.0;
    }
}

/// Options of the afferent encoder.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AfferentOptions {
    /// FA-I cut-off, Hz (docs/design.md §4: 5 Hz).
    #[serde(default = "default_fa1_cutoff")]
    pub fa1_cutoff_hz: f64,
}

fn default_fa1_cutoff() -> f64 {
    5.0
}

impl Default for AfferentOptions {
    // Written out (not derived): a derived default would set the cut-off to 0 Hz, which turns
    // the high-pass into an integrator. Regression: `default_options_filter_at_5_hz`.
    fn default() -> Self {
        Self { fa1_cutoff_hz: default_fa1_cutoff() }
    }
}

/// The afferent signals of one tick.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Afferents {
    /// Left fingertip force `F_gl` (F3 distal pad), N.
    pub left_force_n: f64,
    /// Right fingertip force `F_gr` (F1 distal pad), N.
    pub right_force_n: f64,
    /// SA-I grasp force `F_g`, N.
    pub grasp_force_n: f64,
    /// FA-I force disturbance `F̃_g`, N.
    pub disturbance_n: f64,
    /// Left distal pad in contact.
    pub left_contact: bool,
    /// Right distal pad in contact.
    pub right_contact: bool,
}

/// The filters behind [`Afferents`]: one FA-I high-pass per finger.
#[derive(Component, Debug, Clone)]
pub struct AfferentEncoder {
    left: HighPass,
    right: HighPass,
}

impl AfferentEncoder {
    /// An encoder for a sensor running at `rate_hz`.
    pub fn new(options: &AfferentOptions, rate_hz: f64) -> Self {
        let hp = HighPassCoefficients::butterworth(options.fa1_cutoff_hz, rate_hz);
        Self { left: HighPass::new(hp), right: HighPass::new(hp) }
    }

    /// Resets every filter (new episode).
    pub fn reset(&mut self) {
        self.left.reset();
        self.right.reset();
    }

    /// Encodes one tick from the two fingertip forces.
    pub fn encode(&mut self, left_force_n: f64, right_force_n: f64, left_contact: bool, right_contact: bool) -> Afferents {
        let hl = self.left.step(left_force_n);
        let hr = self.right.step(right_force_n);
        let grasp_force_n = 0.5 * (left_force_n + right_force_n);
        Afferents { left_force_n, right_force_n, grasp_force_n, disturbance_n: hl.abs().max(hr.abs()), left_contact, right_contact }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_at_30_hz_match_spec() {
        let c = HighPassCoefficients::butterworth(5.0, 30.0);
        assert!((c.b0 - 0.63397).abs() < 1e-5, "b0 = {}", c.b0);
        assert!((c.a1 + 0.26795).abs() < 1e-5, "a1 = {}", c.a1);
    }

    #[test]
    fn default_options_filter_at_5_hz() {
        let mut enc = AfferentEncoder::new(&AfferentOptions::default(), 30.0);
        let mut a = enc.encode(7.0, 7.0, true, true);
        for _ in 0..100 {
            a = enc.encode(7.0, 7.0, true, true);
        }
        assert!(a.disturbance_n < 1e-9, "a constant force is no disturbance: {}", a.disturbance_n);
    }

    #[test]
    fn coefficients_follow_the_rate() {
        let slow = HighPassCoefficients::butterworth(5.0, 30.0);
        let fast = HighPassCoefficients::butterworth(5.0, 1000.0);
        assert!(fast.b0 > slow.b0 && fast.b0 < 1.0);
        assert!(fast.a1 < slow.a1);
    }

    #[test]
    fn high_pass_rejects_a_constant_force() {
        let mut hp = HighPass::new(HighPassCoefficients::butterworth(5.0, 30.0));
        let mut y = 1.0;
        for _ in 0..200 {
            y = hp.step(7.0);
        }
        assert!(y.abs() < 1e-12);
    }

    #[test]
    fn high_pass_step_response_decays_geometrically() {
        let c = HighPassCoefficients::butterworth(5.0, 30.0);
        let mut hp = HighPass::new(c);
        hp.step(0.0);
        let y0 = hp.step(1.0);
        assert!((y0 - c.b0).abs() < 1e-12);
        let y1 = hp.step(1.0);
        assert!((y1 - (-c.a1 * y0)).abs() < 1e-12);
    }

    #[test]
    fn sa1_is_the_mean_and_fa1_the_larger_disturbance() {
        let mut enc = AfferentEncoder::new(&AfferentOptions { fa1_cutoff_hz: 5.0 }, 30.0);
        enc.encode(0.0, 0.0, false, false);
        let a = enc.encode(4.0, 2.0, true, true);
        assert!((a.grasp_force_n - 3.0).abs() < 1e-12);
        let b0 = HighPassCoefficients::butterworth(5.0, 30.0).b0;
        assert!((a.disturbance_n - 4.0 * b0).abs() < 1e-12);
    }
}
