//! The hand's vocabulary: the thesis's joint order, the firmware's axis order, and the six
//! tactile pads.
//!
//! Everything above a backend speaks the thesis's joint vector `θ = [θ0 … θ6]` in radians
//! (docs/design.md §2). The SDH firmware numbers its axes differently and speaks degrees; the one and
//! only translation between the two is [`THESIS_TO_FIRMWARE`], pinned by unit tests. Pads are
//! kept in the DSACON32m matrix order (`finger·2 + part`, docs/sdh_protocol.md §2) because that is the
//! order in which both the real sensor and the simulation produce them.

use bevy_ecs::prelude::*;

/// Number of joints (axes) of the SDH.
pub const NUM_JOINTS: usize = 7;
/// Number of tactile pads (matrices) of the SDH's DSA sensor.
pub const NUM_PADS: usize = 6;

/// Firmware axis for each thesis joint index: `THESIS_TO_FIRMWARE[thesis] = firmware`.
///
/// Thesis (docs/design.md §2): θ0 base rotation of F1/F3; θ1, θ2 = F2 (thumb); θ3, θ4 = F1; θ5, θ6 = F3.
/// Firmware (docs/sdh_protocol.md §1): axis 0 base; 1, 2 = finger 0; 3, 4 = finger 1 (thumb);
/// 5, 6 = finger 2. Thesis finger `Fi` is firmware finger `i − 1`.
pub const THESIS_TO_FIRMWARE: [usize; NUM_JOINTS] = [0, 3, 4, 1, 2, 5, 6];

/// Thesis joint index for each firmware axis (the inverse of [`THESIS_TO_FIRMWARE`]).
pub const FIRMWARE_TO_THESIS: [usize; NUM_JOINTS] = invert(THESIS_TO_FIRMWARE);

const fn invert(map: [usize; NUM_JOINTS]) -> [usize; NUM_JOINTS] {
    let mut out = [0; NUM_JOINTS];
    let mut i = 0;
    while i < NUM_JOINTS {
        out[map[i]] = i;
        i += 1;
    }
    out
}

/// Thesis joint indices with a name, so control code never writes a bare `3`.
pub mod joint {
    /// θ0: coupled base rotation of F1 and F3.
    pub const BASE: usize = 0;
    /// θ1: F2 (thumb) proximal.
    pub const F2_PROXIMAL: usize = 1;
    /// θ2: F2 (thumb) distal.
    pub const F2_DISTAL: usize = 2;
    /// θ3: F1 (right finger) proximal.
    pub const F1_PROXIMAL: usize = 3;
    /// θ4: F1 (right finger) distal.
    pub const F1_DISTAL: usize = 4;
    /// θ5: F3 (left finger) proximal.
    pub const F3_PROXIMAL: usize = 5;
    /// θ6: F3 (left finger) distal.
    pub const F3_DISTAL: usize = 6;
}

/// Converts a vector in thesis order (radians) to firmware order (degrees).
pub fn thesis_rad_to_firmware_deg(thesis: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
    let mut fw = [0.0; NUM_JOINTS];
    for (t, &value) in thesis.iter().enumerate() {
        fw[THESIS_TO_FIRMWARE[t]] = value.to_degrees();
    }
    fw
}

/// Converts a vector in firmware order (degrees) to thesis order (radians).
pub fn firmware_deg_to_thesis_rad(fw: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
    let mut thesis = [0.0; NUM_JOINTS];
    for (a, &value) in fw.iter().enumerate() {
        thesis[FIRMWARE_TO_THESIS[a]] = value.to_radians();
    }
    thesis
}

/// A thesis finger of the pinch grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finger {
    /// F1, the right finger (firmware finger 0).
    F1,
    /// F2, the thumb (firmware finger 1).
    F2,
    /// F3, the left finger (firmware finger 2).
    F3,
}

impl Finger {
    /// Firmware finger number (0, 1, 2).
    pub const fn firmware_index(self) -> usize {
        match self {
            Finger::F1 => 0,
            Finger::F2 => 1,
            Finger::F3 => 2,
        }
    }
}

/// Which of a finger's two pads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PadPart {
    /// On the proximal link: 6×14 texels.
    Proximal,
    /// On the distal link: 6×13 texels.
    Distal,
}

/// DSA matrix index of a pad: `finger·2 + part` (docs/sdh_protocol.md §2).
pub const fn pad_index(finger: Finger, part: PadPart) -> usize {
    finger.firmware_index() * 2
        + match part {
            PadPart::Proximal => 0,
            PadPart::Distal => 1,
        }
}

/// Texel grid of pad `index`: `(cells_x, cells_y)` = (across the finger, along the finger).
pub const fn pad_cells(index: usize) -> (usize, usize) {
    if index.is_multiple_of(2) { (6, 14) } else { (6, 13) }
}

/// Measured joint angles and velocities, thesis order, SI units. Filled by the backend.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct JointState {
    /// Joint angles, rad.
    pub position_rad: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub velocity_rad_s: [f64; NUM_JOINTS],
}

/// What one joint is told to do this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointMode {
    /// Track a velocity (rad/s), with an optional acceleration feed-forward (rad/s²) for
    /// controllers of type "velocity with acceleration" (SDH `con=2`).
    Velocity {
        /// Target velocity, rad/s.
        velocity_rad_s: f64,
        /// Target acceleration, rad/s², when the controller uses it.
        acceleration_rad_s2: Option<f64>,
    },
    /// Go to an angle (rad).
    Position {
        /// Target angle, rad.
        position_rad: f64,
    },
}

impl JointMode {
    /// Zero velocity: the joint holds where it is.
    pub const HOLD: JointMode = JointMode::Velocity { velocity_rad_s: 0.0, acceleration_rad_s2: None };

    /// True if every number in the command is finite.
    pub fn is_finite(&self) -> bool {
        match *self {
            JointMode::Velocity { velocity_rad_s, acceleration_rad_s2 } => velocity_rad_s.is_finite() && acceleration_rad_s2.is_none_or(f64::is_finite),
            JointMode::Position { position_rad } => position_rad.is_finite(),
        }
    }
}

/// The joint commands for this tick, thesis order. Written by the controller, read by the
/// backend.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct JointCommand {
    /// One mode per thesis joint.
    pub joints: [JointMode; NUM_JOINTS],
}

impl Default for JointCommand {
    fn default() -> Self {
        Self { joints: [JointMode::HOLD; NUM_JOINTS] }
    }
}

/// Raw texel values of the six pads, as the DSACON32m delivers them (12-bit, 0…4095),
/// matrix order, row-major within a pad (`y·cells_x + x`).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct TactileFrame {
    /// One vector of raw texels per pad.
    pub pads: [Vec<u16>; NUM_PADS],
}

impl Default for TactileFrame {
    fn default() -> Self {
        Self {
            pads: std::array::from_fn(|i| {
                let (x, y) = pad_cells(i);
                vec![0; x * y]
            }),
        }
    }
}

/// Largest raw texel value (12 bit).
pub const TEXEL_MAX_RAW: u16 = 4095;

/// The DSA 9205 pad's measuring range, Pa (data sheet).
pub const DSA_RANGE_PA: f64 = 250_000.0;

/// The raw value a real DSA pad reads at the top of its measuring range (measured on a real
/// SDH by the hand's ROS maintainers: "about 3500").
pub const DSA_OUTPUT_RANGE_COUNTS: f64 = 3500.0;

/// How raw texel values map to physics: texel size and the linear pressure calibration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PadCalibration {
    /// Texel edge length along the finger's width, mm (docs/sdh_protocol.md §2 quotes 3.4 mm).
    pub texel_width_mm: f64,
    /// Texel edge length along the finger, mm.
    pub texel_height_mm: f64,
    /// Pressure of one raw count, Pa (linear calibration, docs/design.md §2).
    pub pressure_pa_per_count: f64,
    /// A pad is in contact when any texel exceeds this raw value (the thesis's "10 mV").
    pub contact_threshold_raw: u16,
}

impl Default for PadCalibration {
    fn default() -> Self {
        Self { texel_width_mm: 3.4, texel_height_mm: 3.4, pressure_pa_per_count: 400.0, contact_threshold_raw: 8 }
    }
}

impl PadCalibration {
    /// The real SDH2's DSA 9205 pads (docs/sdh_protocol.md §2, "Pressure scale"): a 250 kPa
    /// measuring range (the pads' data sheet, as quoted by the SDH's ROS packages) over the
    /// about 3,500 counts a real pad reads at full load, 71.4 Pa per count. The vendor
    /// library's own constants (0.000473 N/mm² at 592.1 counts, fitted with its quadratic
    /// force formula) imply 0.80 Pa per count times the calibration patch's texel count:
    /// 67 Pa per count for a whole 84-texel pad, within 6 % of this. The contact threshold,
    /// 45 counts, is the same 3.2 kPa as the simulated pads' 8 counts of 400 Pa.
    pub const DSA: Self =
        Self { texel_width_mm: 3.4, texel_height_mm: 3.4, pressure_pa_per_count: DSA_RANGE_PA / DSA_OUTPUT_RANGE_COUNTS, contact_threshold_raw: 45 };

    /// This calibration at another pressure per count, its contact threshold kept at the same
    /// pressure (at least one count).
    pub fn with_pa_per_count(self, pressure_pa_per_count: f64) -> Self {
        let threshold_pa = f64::from(self.contact_threshold_raw) * self.pressure_pa_per_count;
        let raw = (threshold_pa / pressure_pa_per_count).round().clamp(1.0, f64::from(TEXEL_MAX_RAW));
        Self { pressure_pa_per_count, contact_threshold_raw: raw as u16, ..self }
    }

    /// Area of one texel, m².
    pub fn texel_area_m2(&self) -> f64 {
        self.texel_width_mm * self.texel_height_mm * 1e-6
    }

    /// Force one raw count on one texel stands for, N.
    pub fn force_per_count_n(&self) -> f64 {
        self.pressure_pa_per_count * self.texel_area_m2()
    }

    /// Total normal force on a pad from its raw texels, N.
    pub fn pad_force_n(&self, texels: &[u16]) -> f64 {
        texels.iter().map(|&v| f64::from(v)).sum::<f64>() * self.force_per_count_n()
    }

    /// True if any texel is above the contact threshold.
    pub fn in_contact(&self, texels: &[u16]) -> bool {
        texels.iter().any(|&v| v > self.contact_threshold_raw)
    }

    /// Quantises a texel force (N) to a raw 12-bit value, saturating like the real sensor.
    pub fn force_to_raw(&self, force_n: f64) -> u16 {
        // NaN and every force at or below zero read nothing.
        if force_n.is_nan() || force_n <= 0.0 {
            return 0;
        }
        let counts = (force_n / self.force_per_count_n()).round();
        counts.min(f64::from(TEXEL_MAX_RAW)) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_index_mapping_matches_spec_table() {
        // docs/design.md §2 / docs/sdh_protocol.md §1, written out by hand on purpose.
        assert_eq!(THESIS_TO_FIRMWARE[joint::BASE], 0);
        assert_eq!(THESIS_TO_FIRMWARE[joint::F2_PROXIMAL], 3); // thumb = firmware finger 1
        assert_eq!(THESIS_TO_FIRMWARE[joint::F2_DISTAL], 4);
        assert_eq!(THESIS_TO_FIRMWARE[joint::F1_PROXIMAL], 1); // F1 = firmware finger 0
        assert_eq!(THESIS_TO_FIRMWARE[joint::F1_DISTAL], 2);
        assert_eq!(THESIS_TO_FIRMWARE[joint::F3_PROXIMAL], 5); // F3 = firmware finger 2
        assert_eq!(THESIS_TO_FIRMWARE[joint::F3_DISTAL], 6);
        for t in 0..NUM_JOINTS {
            assert_eq!(FIRMWARE_TO_THESIS[THESIS_TO_FIRMWARE[t]], t);
        }
    }

    #[test]
    fn degrees_round_trip_through_firmware_order() {
        let pregrasp = [
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::FRAC_PI_2,
            0.0,
            -std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_6,
            -std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_6,
        ];
        let fw = thesis_rad_to_firmware_deg(&pregrasp);
        assert!((fw[0] - 90.0).abs() < 1e-9);
        assert!((fw[3] + 90.0).abs() < 1e-9, "thumb proximal is firmware axis 3");
        assert!((fw[1] + 45.0).abs() < 1e-9 && (fw[2] - 30.0).abs() < 1e-9);
        let back = firmware_deg_to_thesis_rad(&fw);
        for i in 0..NUM_JOINTS {
            assert!((back[i] - pregrasp[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn pad_indices_follow_dsa_matrix_order() {
        assert_eq!(pad_index(Finger::F1, PadPart::Proximal), 0);
        assert_eq!(pad_index(Finger::F1, PadPart::Distal), 1);
        assert_eq!(pad_index(Finger::F3, PadPart::Distal), 5);
        assert_eq!(pad_cells(0), (6, 14));
        assert_eq!(pad_cells(5), (6, 13));
        let frame = TactileFrame::default();
        assert_eq!(frame.pads.iter().map(Vec::len).sum::<usize>(), 486);
    }

    #[test]
    fn raw_quantisation_saturates_at_12_bits() {
        let cal = PadCalibration::default();
        assert_eq!(cal.force_to_raw(-1.0), 0);
        assert_eq!(cal.force_to_raw(f64::NAN), 0);
        assert_eq!(cal.force_to_raw(1e9), TEXEL_MAX_RAW);
        let f = 100.0 * cal.force_per_count_n();
        assert_eq!(cal.force_to_raw(f), 100);
    }

    #[test]
    fn the_dsa_calibration_reads_its_measuring_range_at_its_output_range() {
        let dsa = PadCalibration::DSA;
        // A texel loaded with the full 250 kPa reads the ~3,500 counts of a real pad.
        assert_eq!(dsa.force_to_raw(DSA_RANGE_PA * dsa.texel_area_m2()), 3500);
        // The same physical contact threshold as the simulated pads (3.2 kPa), within 1 %.
        let sim = PadCalibration::default();
        let kpa = |c: &PadCalibration| f64::from(c.contact_threshold_raw) * c.pressure_pa_per_count;
        assert!((kpa(&dsa) / kpa(&sim) - 1.0).abs() < 0.01, "{} vs {} Pa", kpa(&dsa), kpa(&sim));
        // A 30 N grip over a 4 x 4 texel patch stays below saturation.
        assert!(dsa.force_to_raw(30.0 / 16.0) < TEXEL_MAX_RAW);
    }
}
