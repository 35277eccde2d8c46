//! Texel sensing: the physical contact normal force between a pad and the object, spread over
//! the pad's texels in the shape of the contact patch.
//!
//! The solver gives the total normal force of a pad–object pair (the contact impulses of every
//! sub-step divided by the sub-step, averaged over the tick). The patch comes from geometry:
//! every texel centre on the pad's sensing face is projected onto the object, and texels
//! within the pad's elastic skin (or inside the object) carry load in proportion to how far
//! the object presses into the skin there. The force is then divided over those texels so that
//! their sum *is* the physical force; a cylinder pressed on a flat pad lights a strip along its
//! axis, a tilted one a wedge. Raw values are quantised to 12 bits like the real DSA sensor.

use liftcell_core::hand::PadCalibration;
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::shape::Shape;

/// Geometry of one pad's sensing face.
#[derive(Debug, Clone, Copy)]
pub struct PadGeometry {
    /// Texels across the finger (local y).
    pub cells_x: usize,
    /// Texels along the finger (local z).
    pub cells_y: usize,
    /// Local x of the sensing face in the pad collider frame (±half thickness).
    pub face_x: f32,
    /// Texel pitch across, m.
    pub pitch_x: f32,
    /// Texel pitch along, m.
    pub pitch_y: f32,
    /// Radius of a curved sensing face (a cylinder across the finger), m; `None` = flat.
    pub curvature_radius: Option<f32>,
    /// The curved face is a spherical cap (it falls back across the finger too).
    pub dome: bool,
}

impl PadGeometry {
    /// Texel centre `(ix, iy)` in the pad collider's frame.
    pub fn texel_centre(&self, ix: usize, iy: usize) -> Vector {
        let y = (ix as f32 + 0.5) * self.pitch_x - 0.5 * self.cells_x as f32 * self.pitch_x;
        let z = (iy as f32 + 0.5) * self.pitch_y - 0.5 * self.cells_y as f32 * self.pitch_y;
        // On a curved face the surface falls back toward the link as |z| grows.
        let d2 = if self.dome { z * z + y * y } else { z * z };
        let sag = self.curvature_radius.map_or(0.0, |r| r - (r * r - d2).max(0.0).sqrt());
        Vector::new(self.face_x - self.face_x.signum() * sag, y, z)
    }
}

/// Per-texel forces (N, row-major `iy·cells_x + ix`) that sum to `force_n`.
///
/// `skin_m` is the distance over which the pad's elastomer spreads load. If no texel centre is
/// within the skin (a contact on the pad's very edge), the whole force goes to the texel
/// nearest the object, so force is never lost.
pub fn texel_forces(pad: &PadGeometry, pad_pose: &Pose, object: &dyn Shape, object_pose: &Pose, force_n: f64, skin_m: f32, out: &mut Vec<f64>) {
    let mut distances = Vec::new();
    if force_n > 0.0 {
        texel_distances(pad, pad_pose, object, object_pose, &mut distances);
    }
    spread_force(pad, &distances, force_n, skin_m, out);
}

/// Signed distance (m, negative inside) from every texel centre to the object's surface,
/// row-major: the expensive part of texel sensing, computed once per pad and tick.
pub fn texel_distances(pad: &PadGeometry, pad_pose: &Pose, object: &dyn Shape, object_pose: &Pose, out: &mut Vec<f32>) {
    out.clear();
    for iy in 0..pad.cells_y {
        for ix in 0..pad.cells_x {
            let p = pad_pose.transform_point(pad.texel_centre(ix, iy));
            let proj = object.project_point(object_pose, p, true);
            out.push(if proj.is_inside { -(proj.point - p).length() } else { (proj.point - p).length() });
        }
    }
}

/// Spreads `force_n` over the texels within `skin_m` of the object (weights `skin − d`),
/// given the [`texel_distances`]; see [`texel_forces`].
pub fn spread_force(pad: &PadGeometry, distances: &[f32], force_n: f64, skin_m: f32, out: &mut Vec<f64>) {
    let n = pad.cells_x * pad.cells_y;
    out.clear();
    out.resize(n, 0.0);
    if force_n.is_nan() || force_n <= 0.0 || distances.len() != n {
        return;
    }
    let mut total = 0.0f64;
    let mut nearest = (f32::INFINITY, 0usize);
    for (i, &d) in distances.iter().enumerate() {
        if d < nearest.0 {
            nearest = (d, i);
        }
        let w = (skin_m - d).max(0.0) as f64;
        out[i] = w;
        total += w;
    }
    if total > 0.0 {
        let k = force_n / total;
        out.iter_mut().for_each(|w| *w *= k);
    } else {
        out[nearest.1] = force_n;
    }
}

/// Quantises per-texel forces to raw 12-bit values so that the counts add up to the pad's
/// total (largest remainder): rounding each texel on its own loses up to half a count per
/// loaded texel, which over a wide, lightly pressed patch is more than 1 % of the force.
pub fn to_raw(forces: &[f64], cal: &PadCalibration, raw: &mut Vec<u16>) {
    raw.clear();
    let per_count = cal.force_per_count_n();
    let max = f64::from(liftcell_core::hand::TEXEL_MAX_RAW);
    let count = |f: f64| if f > 0.0 { (f / per_count).min(max) } else { 0.0 };
    raw.extend(forces.iter().map(|&f| count(f) as u16));
    let target = forces.iter().map(|&f| count(f)).sum::<f64>().round() as usize;
    let floors = raw.iter().map(|&r| usize::from(r)).sum::<usize>();
    let missing = target.saturating_sub(floors);
    if missing == 0 {
        return;
    }
    // The `missing` texels with the largest fractional parts (ties by index) get one more.
    // A pad has at most 84 texels: the sort keys live on the stack.
    let mut keys = [(0.0f64, 0usize); 128];
    let n = forces.len().min(keys.len());
    for (i, k) in keys.iter_mut().enumerate().take(n) {
        let c = count(forces[i]);
        *k = (if c < max { c - c.floor() } else { -1.0 }, i);
    }
    let keys = &mut keys[..n];
    let missing = missing.min(n);
    let by_frac = |a: &(f64, usize), b: &(f64, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
    if missing < n {
        keys.select_nth_unstable_by(missing - 1, by_frac);
    }
    for &(_, i) in keys.iter().take(missing) {
        raw[i] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Rotation;
    use rapier3d::parry::shape::Cylinder;

    const DISTAL: PadGeometry = PadGeometry { cells_x: 6, cells_y: 13, face_x: -0.001, pitch_x: 3.4e-3, pitch_y: 3.4e-3, curvature_radius: None, dome: false };

    /// A cylinder (axis along the pad's local y, i.e. across the finger) pressed `depth` into
    /// the pad face at height `z`.
    fn pressed(depth: f32, z: f32, tilt: f32) -> (Cylinder, Pose) {
        let r = 0.03;
        let rot = Rotation::from_rotation_y(tilt) * Rotation::IDENTITY; // cylinder axis is y already
        (Cylinder::new(0.06, r), Pose::from_parts(Vector::new(-0.001 - r + depth, 0.0, z), rot))
    }

    #[test]
    fn texel_forces_sum_to_the_contact_force() {
        let (cyl, pose) = pressed(0.0003, 0.004, 0.0);
        let mut out = Vec::new();
        for force in [0.2, 1.5, 7.0, 29.0] {
            texel_forces(&DISTAL, &Pose::IDENTITY, &cyl, &pose, force, 1.5e-3, &mut out);
            let sum: f64 = out.iter().sum();
            assert!((sum - force).abs() <= 1e-9 * force, "{sum} vs {force}");
            // Raw values, converted back, stay within 1 % for forces the sensor resolves.
            let cal = PadCalibration::default();
            let mut raw = Vec::new();
            to_raw(&out, &cal, &mut raw);
            let back = cal.pad_force_n(&raw);
            if force >= 1.0 {
                assert!((back - force).abs() <= 0.01 * force, "raw sum {back} vs {force}");
            }
        }
    }

    #[test]
    fn a_cylinder_lights_a_strip_along_its_axis_centred_on_the_contact() {
        let (cyl, pose) = pressed(0.0003, 0.0051, 0.0);
        let mut out = Vec::new();
        texel_forces(&DISTAL, &Pose::IDENTITY, &cyl, &pose, 5.0, 1.5e-3, &mut out);
        let rows: Vec<f64> = (0..13).map(|iy| (0..6).map(|ix| out[iy * 6 + ix]).sum()).collect();
        // Texel row 8 spans z ∈ [0.0051, 0.0085] − … : the loaded rows sit around z = 5.1 mm.
        let peak = rows.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        let centre_row = ((0.0051 + 13.0 * 3.4e-3 / 2.0) / 3.4e-3) as usize;
        assert!((peak as i32 - centre_row as i32).abs() <= 1, "peak row {peak}, contact row {centre_row}");
        // Every column of the loaded row carries the same load: the patch is a strip.
        let row = &out[peak * 6..peak * 6 + 6];
        assert!(row.iter().all(|&v| (v - row[0]).abs() < 1e-9 && v > 0.0));
        // Far rows carry nothing.
        assert_eq!(rows[0], 0.0);
        assert_eq!(rows[12], 0.0);
    }

    #[test]
    fn a_deeper_press_widens_the_patch() {
        let (cyl, shallow) = pressed(0.0001, 0.0, 0.0);
        let (_, deep) = pressed(0.002, 0.0, 0.0);
        let mut a = Vec::new();
        let mut b = Vec::new();
        texel_forces(&DISTAL, &Pose::IDENTITY, &cyl, &shallow, 5.0, 1.5e-3, &mut a);
        texel_forces(&DISTAL, &Pose::IDENTITY, &cyl, &deep, 5.0, 1.5e-3, &mut b);
        let count = |v: &[f64]| v.iter().filter(|&&x| x > 0.0).count();
        assert!(count(&b) > count(&a), "{} vs {}", count(&b), count(&a));
    }

    #[test]
    fn a_contact_outside_every_texel_still_keeps_its_force() {
        let (cyl, _) = pressed(0.0, 0.0, 0.0);
        let far = Pose::from_parts(Vector::new(-0.05, 0.0, 0.0), Rotation::IDENTITY);
        let mut out = Vec::new();
        texel_forces(&DISTAL, &Pose::IDENTITY, &cyl, &far, 2.0, 1.5e-3, &mut out);
        assert_eq!(out.iter().sum::<f64>(), 2.0);
        assert_eq!(out.iter().filter(|&&x| x > 0.0).count(), 1);
    }
}
