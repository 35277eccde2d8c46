//! The bounds of every number that reaches the core — scene values, command-line flags,
//! the emulator's world-port requests and run-time food-plugin descriptors alike — in one
//! place, so a value is refused with the same range wherever it comes from.
//!
//! Bounds are what a machine can run: finite, positive where a zero or a negative has no
//! meaning, and capped where a larger value would never return or would not fit in memory
//! (a 1e308 Hz physics rate, 2³² solver iterations, a soft body meshed at 1 mm). Each check
//! answers `None` or the message "must be …, got …" that the caller files under its field.

/// A closed range with its unit, for messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Smallest value allowed.
    pub min: f64,
    /// Largest value allowed.
    pub max: f64,
    /// Unit for the message ("Hz", "s", "" for none).
    pub unit: &'static str,
}

impl Range {
    /// `[min, max]` in `unit`.
    pub const fn new(min: f64, max: f64, unit: &'static str) -> Self {
        Self { min, max, unit }
    }

    /// `None` if `v` is finite and within the range, else what is wrong.
    pub fn check(&self, v: f64) -> Option<String> {
        (!(v.is_finite() && v >= self.min && v <= self.max)).then(|| self.refusal(&show(v)))
    }

    /// The same for a count (shown exactly, however large).
    pub fn check_count(&self, v: u64) -> Option<String> {
        (!((v as f64) >= self.min && (v as f64) <= self.max)).then(|| self.refusal(&v.to_string()))
    }

    fn refusal(&self, got: &str) -> String {
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        format!("must be within [{}, {}]{unit}, got {got}", self.min, self.max)
    }
}

/// A number as a person reads it: `1e308`, not three hundred digits.
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

/// Pressure of one raw texel count, Pa (a DSA pad reads 71.4).
pub const PAD_PA_PER_COUNT: Range = Range::new(0.01, 100_000.0, "Pa");
/// Control rate, Hz.
pub const CONTROL_RATE_HZ: Range = Range::new(1.0, 1000.0, "Hz");
/// Any duration of the controller (hold, closing, opening, contact lost), s.
pub const DURATION_S: Range = Range::new(1e-3, 3600.0, "s");
/// Opening iterations of the vision pipeline.
pub const OPEN_ITERATIONS: Range = Range::new(0.0, 100.0, "");
/// Median window of the vision pipeline, px.
pub const MEDIAN_WINDOW_PX: Range = Range::new(1.0, 101.0, "px");
/// Opening kernel, px.
pub const KERNEL_PX: Range = Range::new(1.0, 31.0, "px");
/// A pinhole camera's focal length, px (a 640 px wide image at 1e5 px sees 0.4°).
pub const FOCAL_PX: Range = Range::new(1.0, 100_000.0, "px");
/// Initial table values.
pub const Q_INIT: Range = Range::new(-1e6, 1e6, "");
/// Roll-outs of a study.
pub const ROLLOUTS: Range = Range::new(1.0, 1000.0, "");
/// Seeds of an experiment (`experiment --seeds`).
pub const SEEDS: Range = Range::new(1.0, 100.0, "");
/// Episodes of a roll-out.
pub const EPISODES: Range = Range::new(1.0, 1_000_000.0, "");
/// Objects of a force sweep or a vision evaluation.
pub const OBJECTS: Range = Range::new(1.0, 100_000.0, "");
/// An object's scale factor.
pub const SCALE: Range = Range::new(0.05, 20.0, "");
/// A bisection's resolution, N.
pub const RESOLUTION_N: Range = Range::new(1e-3, 10.0, "N");
/// A camera height above the support, m.
pub const CAMERA_HEIGHT_M: Range = Range::new(0.05, 20.0, "m");
/// A camera's frame age bound and its silence timeout, s.
pub const CAMERA_WAIT_S: Range = Range::new(1e-3, 600.0, "s");
/// Largest depth image a camera source takes, bytes (a 4096 × 4096 32FC1 frame).
pub const MAX_DEPTH_IMAGE_BYTES: u64 = 64 << 20;
/// Largest depth image side a camera source takes, px.
pub const MAX_DEPTH_IMAGE_SIDE_PX: u32 = 4096;
/// A probability.
pub const PROBABILITY: Range = Range::new(0.0, 1.0, "");
/// An injected delay or stall of the emulator, ms.
pub const FAULT_DELAY_MS: Range = Range::new(0.0, 600_000.0, "ms");
/// An object's mass, kg (what the emulator's world port accepts).
pub const MASS_KG: Range = Range::new(1e-6, 100.0, "kg");
/// A friction coefficient.
pub const FRICTION: Range = Range::new(1e-6, 5.0, "");
/// Finite-element nodes a soft body may have: its factorisation's time and memory grow
/// faster than the node count (2 mm cells on a lettuce, ~97,000 nodes, asked for ~6 GB; 4 mm,
/// ~13,000, took over a minute per episode); the lettuce's 10 mm mesh has 1,377.
pub const SOFT_NODES: u64 = 5_000;
/// Smallest depth image the vision pipeline accepts, px per side (the opening and the
/// contour search need an interior).
pub const MIN_IMAGE_SIDE_PX: u32 = 8;

/// Frame rate of the emulator's ROS 2 camera node.
pub const CAMERA_RATE_HZ: Range = Range::new(0.1, 1000.0, "Hz");
/// Entries one food type's inner value table may have (outer states × grasp-force bins ×
/// disturbance bins × actions): 50 million f64 entries, with their traces, are about 0.8 GB.
pub const INNER_ENTRIES: u64 = 50_000_000;
/// Extra actions the inner loop may take above the initial one (`learner.n_adapt`; the food's
/// action count caps it anyway).
pub const N_ADAPT: Range = Range::new(0.0, 1000.0, "actions");

/// Record count a run may hold in memory: roll-outs × episodes.
pub const RECORDS: u64 = 20_000_000;

/// `None` if `rollouts × episodes` records fit ([`RECORDS`]), else what is wrong.
pub fn check_study_size(rollouts: u64, episodes: u64) -> Option<String> {
    let n = rollouts.saturating_mul(episodes);
    (n > RECORDS).then(|| format!("{rollouts} roll-outs × {episodes} episodes = {n} episode records; at most {RECORDS} fit in memory"))
}

/// The nodes of the structured soft-body mesh of a `length × width × height` (m) object
/// meshed at `cell_mm`: the count the mesher makes (an even number of cells, at least 4,
/// along the length and across the larger of width and height).
pub fn soft_nodes(length_m: f64, width_m: f64, height_m: f64, cell_mm: f64) -> u64 {
    let even = |v: f64| {
        let n = v.ceil().clamp(4.0, 1e9) as u64;
        n + n % 2
    };
    // The same arithmetic as the mesher (`length / cell_m`), rounding included.
    let cell_m = cell_mm * 1e-3;
    let nx = even(length_m / cell_m);
    let n = even(width_m.max(height_m) / cell_m);
    (nx + 1).saturating_mul(n + 1).saturating_mul(n + 1)
}

/// The arm's path limits (`arm.limits`): joint speed, acceleration and jerk, and the tool's
/// Cartesian speed.
pub const ARM_JOINT_VELOCITY_RAD_S: Range = Range::new(1e-3, 10.0, "rad/s");
/// Joint acceleration of the arm's path.
pub const ARM_JOINT_ACCELERATION_RAD_S2: Range = Range::new(1e-3, 100.0, "rad/s²");
/// Joint jerk of the arm's path.
pub const ARM_JOINT_JERK_RAD_S3: Range = Range::new(1e-2, 10_000.0, "rad/s³");
/// The tool's speed along the arm's path.
pub const ARM_TOOL_SPEED_M_S: Range = Range::new(1e-3, 5.0, "m/s");
/// How far the hand rises off the support before it travels, and the obstacles' clearance.
pub const ARM_DISTANCE_M: Range = Range::new(0.0, 2.0, "m");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_non_finite_and_out_of_range_values_with_the_range() {
        assert_eq!(CONTROL_RATE_HZ.check(120.0), None);
        let msg = CONTROL_RATE_HZ.check(1e308).unwrap();
        assert!(msg.contains("[1, 1000] Hz") && msg.ends_with("got 1e308"), "{msg}");
        assert!(DURATION_S.check(f64::NAN).is_some());
        assert!(EPISODES.check_count(4_294_967_296).is_some());
        assert!(check_study_size(u64::MAX, 300).is_some());
        assert_eq!(check_study_size(10, 300), None);
        // The shipped lettuce mesh is far below the cap; 2 mm cells are far above it.
        assert_eq!(soft_nodes(0.14, 0.07, 0.07, 10.0), 17 * 9 * 9, "the lettuce's 16 × 8 × 8 cells");
        assert!(soft_nodes(0.14, 0.07, 0.07, 2.0) > SOFT_NODES);
    }
}
