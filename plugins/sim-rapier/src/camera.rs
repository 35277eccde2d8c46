//! The simulated RGB-D camera: depth frames of the object's support, with and without the
//! object, rendered analytically.
//!
//! A naive ray per pixel through the physics query pipeline costs 46–76 ms a frame here
//! (ENGINE_NOTES). The scene a camera sees before the grasp is a plane and one primitive, so
//! each pixel's z-depth is computed in closed form: the plane for every pixel, the object only
//! inside its projected bounding box. Noise follows the sensor model: Gaussian with a standard
//! deviation growing with z², quantised to 1 mm, readings outside the usable range dropped,
//! and pixels on depth edges dropped at random — all drawn from the roll-out's generator.

use liftcell_core::food::FoodShape;
use liftcell_core::scene::{CameraConfig, CameraSpec};
use liftcell_core::vision::{DepthImage, Intrinsics};
use rand::{Rng, SeedableRng};

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// A food object lying on the support: centre, unit length axis (horizontal) and shape.
#[derive(Debug, Clone, Copy)]
pub struct LyingObject {
    /// Centre, m (world).
    pub centre: V3,
    /// Unit direction of the object's length (horizontal).
    pub axis: V3,
    /// The object's shape (scaled).
    pub shape: FoodShape,
}

impl LyingObject {
    /// The food object lying on the support plane `z = 0` at `(x, y)` with yaw `yaw`.
    pub fn on_support(shape: &FoodShape, x: f64, y: f64, yaw: f64) -> Self {
        let [_, _, height] = shape.extents_m();
        Self { centre: [x, y, 0.5 * height], axis: [yaw.cos(), yaw.sin(), 0.0], shape: *shape }
    }

    /// The object's frame: length axis, the horizontal across it, up.
    fn frame(&self) -> [V3; 3] {
        [self.axis, cross([0.0, 0.0, 1.0], self.axis), [0.0, 0.0, 1.0]]
    }

    /// Half extents along the object's frame, m.
    fn half_extents(&self) -> V3 {
        let [l, w, h] = self.shape.extents_m();
        [0.5 * l, 0.5 * w, 0.5 * h]
    }

    /// The rays from `o` in the object's frame (x along the length): the origin there, and
    /// what turns a direction into it. A frame's rays share both.
    fn rays_from(&self, o: V3) -> (V3, [V3; 3]) {
        let f = self.frame();
        let oc = sub(o, self.centre);
        ([dot(oc, f[0]), dot(oc, f[1]), dot(oc, f[2])], f)
    }

    /// Smallest ray parameter `t > 0` where the ray along `d` from the origin of `rays`
    /// ([`LyingObject::rays_from`]) meets the object.
    fn intersect(&self, (o, f): (V3, [V3; 3]), d: V3) -> Option<f64> {
        let d = [dot(d, f[0]), dot(d, f[1]), dot(d, f[2])];
        let t = match self.shape {
            FoodShape::Cylinder { radius_m, length_m } => {
                let side = side_hit(o, d, radius_m, 0.5 * length_m);
                let caps = [-1.0, 1.0].into_iter().filter_map(|s| {
                    if d[0].abs() < 1e-12 {
                        return None;
                    }
                    let t = (s * 0.5 * length_m - o[0]) / d[0];
                    let (y, z) = (o[1] + t * d[1], o[2] + t * d[2]);
                    (t > 0.0 && y * y + z * z <= radius_m * radius_m).then_some(t)
                });
                side.into_iter().chain(caps).reduce(f64::min)
            }
            FoodShape::Capsule { radius_m, length_m } => {
                let h = (0.5 * length_m - radius_m).max(0.0);
                let side = side_hit(o, d, radius_m, h);
                let ends = [-h, h].into_iter().filter_map(|x| sphere_hit(sub(o, [x, 0.0, 0.0]), d, radius_m));
                side.into_iter().chain(ends).reduce(f64::min)
            }
            FoodShape::Ellipsoid { .. } => {
                let [a, b, c] = self.half_extents();
                sphere_hit([o[0] / a, o[1] / b, o[2] / c], [d[0] / a, d[1] / b, d[2] / c], 1.0)
            }
        };
        t.filter(|t| t.is_finite())
    }
}

/// The side of a cylinder of radius `r` along x, `|x| ≤ half_length`: the entry `t > 0`.
fn side_hit(o: V3, d: V3, r: f64, half_length: f64) -> Option<f64> {
    let (a, b, c) = (d[1] * d[1] + d[2] * d[2], 2.0 * (o[1] * d[1] + o[2] * d[2]), o[1] * o[1] + o[2] * o[2] - r * r);
    let disc = b * b - 4.0 * a * c;
    if a <= 1e-12 || disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / (2.0 * a);
    (t > 0.0 && (o[0] + t * d[0]).abs() <= half_length).then_some(t)
}

/// A sphere of radius `r` at the origin: the entry `t > 0`.
fn sphere_hit(o: V3, d: V3, r: f64) -> Option<f64> {
    let (a, b, c) = (dot(d, d), 2.0 * dot(o, d), dot(o, o) - r * r);
    let disc = b * b - 4.0 * a * c;
    if a <= 1e-12 || disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / (2.0 * a);
    (t > 0.0).then_some(t)
}

/// A standard-normal draw from one 64-bit word: the sum of four 16-bit uniforms
/// (Irwin–Hall), centred and scaled to unit variance. Close enough to Gaussian for sensor
/// noise, and several times cheaper per pixel than an exact sampler.
#[inline]
fn unit_normal(x: u64) -> f64 {
    let sum = (x & 0xFFFF) + ((x >> 16) & 0xFFFF) + ((x >> 32) & 0xFFFF) + (x >> 48);
    // Four U(0, 1): mean 2, variance 4/12. The sum is below 2¹⁸, so it converts exactly
    // through a 32-bit integer (which vectorises; a 64-bit one does not before AVX-512).
    (f64::from(sum as u32) / 65536.0 - 2.0) * 3f64.sqrt()
}

/// The sensor's reading (mm) of a true z-depth `z` in range, with the noise of draw `x`.
#[inline]
fn noisy_mm(z: f64, x: u64, noise_at_1m_m: f64) -> u16 {
    // Depths are positive: adding ½ and truncating rounds (`f64::round` is a libm call, a
    // tenth of the frame's cost).
    let mm = ((z + unit_normal(x) * noise_at_1m_m * z * z) * 1000.0 + 0.5).max(1.0).min(f64::from(u16::MAX));
    truncate_to_u16(mm)
}

/// `y as u16` for `y` in [0, 65535], in arithmetic that vectorises (the saturating
/// conversion Rust's `as` promises does not): adding 2⁵² leaves the nearest integer in the
/// low mantissa bits; one step down where that rounded up makes it the truncation.
#[inline]
fn truncate_to_u16(y: f64) -> u16 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let nearest = (y + TWO_52) - TWO_52;
    let truncated = if nearest > y { nearest - 1.0 } else { nearest };
    (truncated + TWO_52).to_bits() as u16
}

/// The frame's noise generator: PCG's 128-bit multiplicative generator with the XSL RR
/// output, the same stream as `rand_pcg::Pcg64Mcg` from the same seed (tested), with a
/// block fill that steps four states at once. One generator's states form a chain of
/// dependent 128-bit multiplications; four interleaved chains (each stepping by the
/// multiplier's fourth power) keep the multiplier busy and give the draws in the same order.
#[derive(Debug, Clone)]
struct NoiseRng {
    state: u128,
}

impl NoiseRng {
    const MULTIPLIER: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

    #[inline]
    fn output(state: u128) -> u64 {
        let rot = (state >> 122) as u32;
        (((state >> 64) as u64) ^ (state as u64)).rotate_right(rot)
    }

    /// The next `out.len()` draws, as `next_u64` would give them one by one.
    fn fill_u64(&mut self, out: &mut [u64]) {
        const M: u128 = NoiseRng::MULTIPLIER;
        const M2: u128 = M.wrapping_mul(M);
        const M3: u128 = M2.wrapping_mul(M);
        const M4: u128 = M3.wrapping_mul(M);
        let mut chunks = out.chunks_exact_mut(4);
        for chunk in &mut chunks {
            let s = self.state;
            let states = [s.wrapping_mul(M), s.wrapping_mul(M2), s.wrapping_mul(M3), s.wrapping_mul(M4)];
            for (o, &x) in chunk.iter_mut().zip(&states) {
                *o = Self::output(x);
            }
            self.state = states[3];
        }
        for o in chunks.into_remainder() {
            *o = rand::RngCore::next_u64(self);
        }
    }
}

impl rand::RngCore for NoiseRng {
    fn next_u32(&mut self) -> u32 {
        self.next_u64() as u32
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_mul(Self::MULTIPLIER);
        Self::output(self.state)
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dest)
    }
}

impl SeedableRng for NoiseRng {
    type Seed = [u8; 16];

    /// As `rand_pcg::Pcg64Mcg`: the seed's bytes as a little-endian state, made odd.
    fn from_seed(seed: [u8; 16]) -> Self {
        Self { state: u128::from_le_bytes(seed) | 1 }
    }
}

/// A pinhole depth camera at a pose.
///
/// ```
/// use liftcell_core::food::FoodShape;
/// use liftcell_core::scene::{CameraConfig, CameraModel};
/// use liftcell_sim_rapier::camera::{DepthCamera, LyingObject};
/// let cam = DepthCamera::new(&CameraConfig {
///     model: CameraModel::RealSenseD435,
///     position_m: vec![0.0, 0.0, 0.5],
///     look_at_m: vec![0.0, 0.0, 0.0],
///     source: Default::default(),
/// });
/// let lettuce = LyingObject::on_support(&FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 }, 0.0, 0.0, 0.0);
/// let depth = cam.render_exact(Some(&lettuce));
/// // The principal point looks at the top of the lettuce: 0.5 m − 70 mm.
/// assert!((depth[240 * 640 + 320] - 0.43).abs() < 1e-6);
/// ```
#[derive(Debug, Clone)]
pub struct DepthCamera {
    spec: CameraSpec,
    origin: V3,
    /// Camera axes in the world: x right, y down, z along the optical axis.
    axes: [V3; 3],
    /// The support plane's exact z-depth per pixel: it never changes, so it is computed once.
    plane: Vec<f64>,
    /// Plane pixels more than 20 mm behind a horizontal neighbour (the horizon, if in view).
    plane_edges: Vec<usize>,
}

impl DepthCamera {
    /// The camera of a scene.
    pub fn new(config: &CameraConfig) -> Self {
        let p = |v: &[f64]| [v[0], v[1], v[2]];
        let origin = p(&config.position_m);
        let z = norm(sub(p(&config.look_at_m), origin));
        let hint = if dot(z, [0.0, 1.0, 0.0]).abs() < 0.99 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
        let x = norm(cross(z, hint));
        let y = cross(z, x);
        let mut cam = Self { spec: config.model.spec(), origin, axes: [x, y, z], plane: Vec::new(), plane_edges: Vec::new() };
        let (w, h) = (cam.spec.width, cam.spec.height);
        let mut plane = vec![f64::INFINITY; w * h];
        for v in 0..h {
            for u in 0..w {
                let d = cam.ray(u as f64, v as f64);
                if d[2] < -1e-12 {
                    plane[v * w + u] = -cam.origin[2] / d[2];
                }
            }
        }
        cam.plane_edges =
            (0..h).flat_map(|v| (1..w - 1).map(move |u| v * w + u)).filter(|&i| plane[i - 1] < plane[i] - 0.02 || plane[i + 1] < plane[i] - 0.02).collect();
        cam.plane = plane;
        cam
    }

    /// Intrinsics of the frames.
    pub fn intrinsics(&self) -> Intrinsics {
        self.spec.intrinsics
    }

    fn ray(&self, u: f64, v: f64) -> V3 {
        let k = &self.spec.intrinsics;
        let (a, b) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let [x, y, z] = self.axes;
        // Camera-frame direction (a, b, 1): its parameter t is the z-depth.
        [x[0] * a + y[0] * b + z[0], x[1] * a + y[1] * b + z[1], x[2] * a + y[2] * b + z[2]]
    }

    /// Pixel of a world point (`None` behind the camera).
    fn project(&self, p: V3) -> Option<[f64; 2]> {
        let q = sub(p, self.origin);
        let (x, y, z) = (dot(q, self.axes[0]), dot(q, self.axes[1]), dot(q, self.axes[2]));
        let k = &self.spec.intrinsics;
        (z > 1e-6).then(|| [k.cx + k.fx * x / z, k.cy + k.fy * y / z])
    }

    /// The pixel box `(u0, v0, u1, v1)` (inclusive, one pixel of margin) that can show `c`.
    fn object_box(&self, c: &LyingObject) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (self.spec.width, self.spec.height);
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let [hl, hw, hh] = c.half_extents();
        let f = c.frame();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let p = [
                        c.centre[0] + sx * hl * f[0][0] + sy * hw * f[1][0] + sz * hh * f[2][0],
                        c.centre[1] + sx * hl * f[0][1] + sy * hw * f[1][1] + sz * hh * f[2][1],
                        c.centre[2] + sx * hl * f[0][2] + sy * hw * f[1][2] + sz * hh * f[2][2],
                    ];
                    if let Some([pu, pv]) = self.project(p) {
                        u0 = u0.min(pu);
                        v0 = v0.min(pv);
                        u1 = u1.max(pu);
                        v1 = v1.max(pv);
                    }
                }
            }
        }
        let clamp = |x: f64, n: usize| (x.max(0.0) as usize).min(n - 1);
        (u1 >= 0.0 && v1 >= 0.0 && u0 < w as f64 && v0 < h as f64)
            .then(|| (clamp(u0.floor() - 1.0, w), clamp(v0.floor() - 1.0, h), clamp(u1.ceil() + 1.0, w), clamp(v1.ceil() + 1.0, h)))
    }

    /// Exact z-depths inside `bx` (row-major, the box's own width): the plane, with the object
    /// in front of it where a ray meets it.
    fn render_box(&self, c: &LyingObject, (u0, v0, u1, v1): (usize, usize, usize, usize)) -> Vec<f64> {
        let (w, bw) = (self.spec.width, u1 - u0 + 1);
        let mut out = Vec::with_capacity(bw * (v1 - v0 + 1));
        let rays = c.rays_from(self.origin);
        let k = &self.spec.intrinsics;
        // `ray`'s arithmetic, its two image coordinates computed once per column and row.
        let columns: Vec<f64> = (u0..=u1).map(|u| (u as f64 - k.cx) / k.fx).collect();
        let [x, y, z] = self.axes;
        for v in v0..=v1 {
            let b = (v as f64 - k.cy) / k.fy;
            for (u, &a) in (u0..=u1).zip(&columns) {
                let plane = self.plane[v * w + u];
                let d = [x[0] * a + y[0] * b + z[0], x[1] * a + y[1] * b + z[1], x[2] * a + y[2] * b + z[2]];
                out.push(c.intersect(rays, d).map_or(plane, |t| plane.min(t)));
            }
        }
        out
    }

    /// Noise-free z-depths (m) of the support plane `z = 0` and, if given, the object.
    pub fn render_exact(&self, object: Option<&LyingObject>) -> Vec<f64> {
        let w = self.spec.width;
        let mut depth = self.plane.clone();
        if let Some((c, bx)) = object.and_then(|c| self.object_box(c).map(|b| (c, b))) {
            let local = self.render_box(c, bx);
            let (u0, v0, u1, v1) = bx;
            let bw = u1 - u0 + 1;
            for v in v0..=v1 {
                depth[v * w + u0..=v * w + u1].copy_from_slice(&local[(v - v0) * bw..(v - v0 + 1) * bw]);
            }
        }
        depth
    }

    /// A noisy 16-bit frame (mm) as the sensor would deliver it.
    ///
    /// Only the object's box is ray-cast; the rest of the frame is the cached plane, so a frame
    /// costs one pass of noise over the image plus the object's pixels.
    pub fn render(&self, object: Option<&LyingObject>, rng: &mut impl Rng) -> DepthImage {
        // The frame's pixel noise comes from a fast generator seeded by one draw of the
        // caller's: ChaCha8 per pixel was two thirds of a frame's cost. Still seeded, still
        // reproducible.
        let rng = &mut NoiseRng::seed_from_u64(rng.next_u64());
        let (w, h) = (self.spec.width, self.spec.height);
        let s = &self.spec;
        let boxed = object.and_then(|c| self.object_box(c).map(|b| (self.render_box(c, b), b)));
        let (bu0, bv0, bu1, bv1) = boxed.as_ref().map_or((1, usize::MAX, 0, 0), |(_, b)| *b);
        let exact = |u: usize, v: usize| -> f64 {
            match &boxed {
                Some((local, _)) if (bu0..=bu1).contains(&u) && (bv0..=bv1).contains(&v) => local[(v - bv0) * (bu1 - bu0 + 1) + (u - bu0)],
                _ => self.plane[v * w + u],
            }
        };
        let mut out = DepthImage::filled(w, h, 0);
        let bw = bu1.wrapping_sub(bu0).wrapping_add(1);
        // A row at a time: its exact depths, then one noise draw per pixel in range, in
        // pixel order (the same stream as one draw per pixel as it is reached).
        let (mut z_row, mut draws) = (vec![0.0f64; w], vec![0u64; w]);
        let (cu0, cu1) = (bu0.max(1), bu1.min(w - 2));
        let mut box_edges = Vec::new();
        let noise = s.noise_at_1m_m;
        let in_range = |z: f64| z >= s.min_range_m && z <= s.max_range_m;
        for v in 0..h {
            let row = v * w;
            z_row.copy_from_slice(&self.plane[row..row + w]);
            if let Some((l, _)) = boxed.as_ref().filter(|_| (bv0..=bv1).contains(&v)) {
                z_row[bu0..=bu1].copy_from_slice(&l[(v - bv0) * bw..(v - bv0 + 1) * bw]);
            }
            if (bv0..=bv1).contains(&v) && cu0 <= cu1 {
                // The box's depth edges (`is_edge` below), from the row's exact depths.
                box_edges.extend((cu0..=cu1).filter(|&u| z_row[u - 1] < z_row[u] - 0.02 || z_row[u + 1] < z_row[u] - 0.02).map(|u| row + u));
            }
            let n = z_row.iter().filter(|&&z| in_range(z)).count();
            rng.fill_u64(&mut draws[..n]);
            let out_row = &mut out.data[row..row + w];
            if n == w {
                for ((o, &z), &x) in out_row.iter_mut().zip(&z_row).zip(&draws) {
                    *o = noisy_mm(z, x, noise);
                }
            } else {
                let mut next = draws[..n].iter();
                for (o, &z) in out_row.iter_mut().zip(&z_row) {
                    if in_range(z) {
                        *o = noisy_mm(z, *next.next().expect("one draw per pixel in range"), noise);
                    }
                }
            }
        }
        // Depth edges: a stereo sensor loses the background pixels its second view cannot see
        // past a foreground edge (the occlusion shadow along the baseline, here the image x
        // axis): a pixel more than 20 mm behind its horizontal neighbour may read nothing.
        // Edges lie where the plane itself jumps (precomputed) or inside the object's box (found
        // with the noise above).
        let is_edge = |u: usize, v: usize| {
            let z = exact(u, v);
            exact(u - 1, v) < z - 0.02 || exact(u + 1, v) < z - 0.02
        };
        let mut edges = self.plane_edges.iter().copied().peekable();
        let mut box_edges = box_edges.into_iter().peekable();
        for v in 0..h {
            let row = v * w;
            let boxed_row = (bv0..=bv1).contains(&v) && cu0 <= cu1;
            // The plane's own edges left of the box, the box, then the plane's edges right of it.
            while let Some(i) = edges.next_if(|&i| i < row + w && (!boxed_row || i - row < cu0)) {
                if is_edge(i - row, v) && rng.random::<f64>() < s.edge_dropout {
                    out.data[i] = 0;
                }
            }
            if boxed_row {
                while let Some(i) = box_edges.next_if(|&i| i < row + w) {
                    if rng.random::<f64>() < s.edge_dropout {
                        out.data[i] = 0;
                    }
                }
                while edges.next_if(|&i| i < row + w && i - row <= cu1).is_some() {}
                while let Some(i) = edges.next_if(|&i| i < row + w) {
                    if is_edge(i - row, v) && rng.random::<f64>() < s.edge_dropout {
                        out.data[i] = 0;
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use liftcell_core::scene::CameraModel;
    use rand::SeedableRng;

    fn camera(model: CameraModel, height: f64) -> DepthCamera {
        DepthCamera::new(&CameraConfig { model, position_m: vec![0.0, 0.0, height], look_at_m: vec![0.0, 0.0, 0.0], source: Default::default() })
    }

    #[test]
    fn the_support_plane_is_at_the_camera_height() {
        let c = camera(CameraModel::RealSenseD435, 0.6);
        let d = c.render_exact(None);
        assert!(d.iter().all(|&z| (z - 0.6).abs() < 1e-9));
    }

    #[test]
    fn a_lying_cylinder_rises_by_its_diameter_at_its_top() {
        let c = camera(CameraModel::RealSenseD435, 0.6);
        let cyl = LyingObject::on_support(&FoodShape::Cylinder { radius_m: 0.03, length_m: 0.14 }, 0.0, 0.0, 0.3);
        let d = c.render_exact(Some(&cyl));
        let centre = d[240 * 640 + 320];
        assert!((centre - 0.54).abs() < 1e-6, "top of the cylinder at {centre}");
        // The silhouette is the 140 × 60 mm outline seen at about the axis depth (0.57 m).
        let covered = d.iter().filter(|&&z| z < 0.6 - 1e-6).count() as f64;
        let expected = (385.0 * 0.14 / 0.57) * (385.0 * 0.06 / 0.57);
        assert!((covered - expected).abs() < 0.1 * expected, "{covered} px vs {expected}");
    }

    #[test]
    fn capsules_and_ellipsoids_show_their_outline_and_height() {
        let c = camera(CameraModel::RealSenseD435, 0.6);
        let covered = |shape: FoodShape| {
            let d = c.render_exact(Some(&LyingObject::on_support(&shape, 0.0, 0.0, 0.0)));
            (d.iter().filter(|&&z| z < 0.6 - 1e-6).count() as f64, d[240 * 640 + 320])
        };
        let (cyl, _) = covered(FoodShape::Cylinder { radius_m: 0.03, length_m: 0.14 });
        let (cap, top) = covered(FoodShape::Capsule { radius_m: 0.03, length_m: 0.14 });
        assert!((top - 0.54).abs() < 1e-6, "capsule top at {top}");
        // The rounded ends lose about 9 % of the outline (two r × 2r corners become half discs;
        // the cylinder also shows some of its flat ends in perspective).
        assert!(cap < cyl && cap > 0.85 * cyl, "{cap} vs {cyl}");
        let (ell, top) = covered(FoodShape::Ellipsoid { length_m: 0.14, width_m: 0.06, height_m: 0.05 });
        assert!((top - 0.55).abs() < 1e-6, "ellipsoid top at {top}");
        // An ellipse covers π/4 of its bounding rectangle (seen from about its centre depth).
        let expected = std::f64::consts::FRAC_PI_4 * (385.0 * 0.14 / 0.575) * (385.0 * 0.06 / 0.575);
        assert!((ell - expected).abs() < 0.08 * expected, "{ell} vs {expected}");
    }

    #[test]
    fn the_vectorised_truncation_is_as_u16() {
        let mut ys: Vec<f64> = (0..=65535).flat_map(|i| [f64::from(i), f64::from(i) + 0.5, f64::from(i) + 0.999_999]).collect();
        ys.extend([0.0, 1e-300, 0.499_999_999_999, 65_534.999_999_999_99, 65535.0, 1.0 - f64::EPSILON]);
        ys.extend((1..2000).map(|i| f64::from(i).next_up()).chain((1..2000).map(|i| f64::from(i).next_down())));
        for y in ys.into_iter().filter(|y| *y <= 65535.0) {
            assert_eq!(truncate_to_u16(y), y as u16, "{y}");
        }
    }

    #[test]
    fn the_noise_generator_is_pcg64mcg_one_draw_or_a_block_at_a_time() {
        use rand::RngCore;
        for seed in [0, 1, 2019, u64::MAX] {
            let mut reference = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let mut ours = NoiseRng::seed_from_u64(seed);
            let mut block = vec![0u64; 643];
            for n in [0, 1, 3, 4, 5, 640, 643, 2] {
                ours.fill_u64(&mut block[..n]);
                let expected: Vec<u64> = (0..n).map(|_| reference.next_u64()).collect();
                assert_eq!(block[..n], expected[..], "seed {seed}, a block of {n}");
                assert_eq!(ours.next_u64(), reference.next_u64());
                assert_eq!(ours.random::<f64>(), reference.random::<f64>());
            }
        }
    }

    #[test]
    fn noise_is_seeded_quantised_and_ranged() {
        let c = camera(CameraModel::AsusXtion, 0.6); // closer than the Xtion's 0.8 m range
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert!(c.render(None, &mut rng).data.iter().all(|&v| v == 0));
        let c = camera(CameraModel::RealSenseD435, 0.6);
        let a = c.render(None, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5));
        let b = c.render(None, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5));
        assert_eq!(a, b);
        let mean = a.data.iter().map(|&v| f64::from(v)).sum::<f64>() / a.data.len() as f64;
        assert!((mean - 600.0).abs() < 0.1);
        assert!(a.data.iter().any(|&v| v != 600), "noisy");
    }
}
