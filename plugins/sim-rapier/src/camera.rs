//! The simulated RGB-D camera: depth frames of the object's support, with and without the
//! object, rendered analytically.
//!
//! A naive ray per pixel through the physics query pipeline costs 46–76 ms a frame here
//! (ENGINE_NOTES). The scene a camera sees before the grasp is a plane and one primitive, so
//! each pixel's z-depth is computed in closed form: the plane for every pixel, the object only
//! inside its projected bounding box. Noise follows the sensor model: Gaussian with a standard
//! deviation growing with z², quantised to 1 mm, readings outside the usable range dropped,
//! and pixels on depth edges dropped at random. One draw of the roll-out's generator keys a
//! frame; each pixel's noise is a hash of that key and the pixel's index (counter-based), so
//! the same seed gives the same frames and a frame's pixels can be computed in any order.

use liftcell_core::food::FoodShape;
use liftcell_core::scene::{CameraConfig, CameraSpec};
use liftcell_core::vision::{DepthImage, Intrinsics};
use rand::Rng;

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

    /// The corners of the object's bounding box (world), corner `i` at `±` half extent along
    /// the frame's axes by bits 0, 1 and 2 of `i` (set: `+`).
    fn corners(&self) -> [V3; 8] {
        let [hl, hw, hh] = self.half_extents();
        let f = self.frame();
        std::array::from_fn(|i| {
            let s = |bit: usize| if i & (1 << bit) != 0 { 1.0 } else { -1.0 };
            let (sx, sy, sz) = (s(0), s(1), s(2));
            [
                self.centre[0] + sx * hl * f[0][0] + sy * hw * f[1][0] + sz * hh * f[2][0],
                self.centre[1] + sx * hl * f[0][1] + sy * hw * f[1][1] + sz * hh * f[2][1],
                self.centre[2] + sx * hl * f[0][2] + sy * hw * f[1][2] + sz * hh * f[2][2],
            ]
        })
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
    #[inline(always)]
    fn intersect(&self, (o, f): (V3, [V3; 3]), d: V3) -> Option<f64> {
        let d = [dot(d, f[0]), dot(d, f[1]), dot(d, f[2])];
        // The caps of a cylinder and the ends of a capsule lie inside the infinite cylinder about
        // the length axis. So a ray that misses that cylinder misses the object, and one that
        // enters it through the object's side has met the object there first: the caps and
        // ends are only looked at when the side is not hit.
        let t = match self.shape {
            FoodShape::Cylinder { radius_m, .. } | FoodShape::Capsule { radius_m, .. } if misses_infinite_cylinder(o, d, radius_m) => None,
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
                side.or_else(|| caps.reduce(f64::min))
            }
            FoodShape::Capsule { radius_m, length_m } => {
                let h = (0.5 * length_m - radius_m).max(0.0);
                let side = side_hit(o, d, radius_m, h);
                let ends = [-h, h].into_iter().filter_map(|x| sphere_hit(sub(o, [x, 0.0, 0.0]), d, radius_m));
                side.or_else(|| ends.reduce(f64::min))
            }
            FoodShape::Ellipsoid { .. } => {
                let [a, b, c] = self.half_extents();
                sphere_hit([o[0] / a, o[1] / b, o[2] / c], [d[0] / a, d[1] / b, d[2] / c], 1.0)
            }
        };
        t.filter(|t| t.is_finite())
    }
}

/// Whether the line along `d` through `o` passes farther than `r` from the x axis (never for a
/// line parallel to it).
fn misses_infinite_cylinder(o: V3, d: V3, r: f64) -> bool {
    let (a, _, disc) = axis_distance_quadratic(o, d, r);
    a > 1e-12 && disc < 0.0
}

/// The quadratic in `t` whose roots are where the line `o + t·d` is `r` from the x axis: its
/// leading and middle coefficients and its discriminant.
fn axis_distance_quadratic(o: V3, d: V3, r: f64) -> (f64, f64, f64) {
    let (a, b, c) = (d[1] * d[1] + d[2] * d[2], 2.0 * (o[1] * d[1] + o[2] * d[2]), o[1] * o[1] + o[2] * o[2] - r * r);
    (a, b, b * b - 4.0 * a * c)
}

/// The side of a cylinder of radius `r` along x, `|x| ≤ half_length`: the entry `t > 0`.
fn side_hit(o: V3, d: V3, r: f64, half_length: f64) -> Option<f64> {
    let (a, b, disc) = axis_distance_quadratic(o, d, r);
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

/// One 32-bit word of a frame's noise: the pixel's index, hashed with the frame's two keys.
///
/// The noise is counter-based: each pixel's draw depends on the frame's key and the pixel's
/// index only, not on the draws before it, so a frame is computed in any order (rows in
/// parallel, eight pixels per instruction) and the same key always gives the same frame. The
/// mixer is Chris Wellons's `lowbias32` (hash-prospector), applied twice with a key between
/// the rounds; two rounds keep the frames of nearby keys unrelated.
#[inline]
fn pixel_word(i: u32, [k0, k1]: [u32; 2]) -> u32 {
    #[inline]
    fn lowbias32(mut x: u32) -> u32 {
        x ^= x >> 16;
        x = x.wrapping_mul(0x7feb_352d);
        x ^= x >> 15;
        x = x.wrapping_mul(0x846c_a68b);
        x ^ (x >> 16)
    }
    lowbias32(lowbias32(i ^ k0).wrapping_add(k1))
}

/// A standard-normal draw from one 32-bit word: the sum of its four bytes as uniforms
/// (Irwin–Hall), centred and scaled to unit variance. Close enough to Gaussian for sensor
/// noise that is quantised to 1 mm, and a handful of integer operations per pixel.
#[inline]
fn unit_normal(x: u32) -> f32 {
    // Bytes pairwise, then the two 16-bit halves: the sum of the four, in 0..=1020.
    let pairs = (x & 0x00FF_00FF) + ((x >> 8) & 0x00FF_00FF);
    let sum = (pairs & 0xFFFF) + (pairs >> 16);
    // Four uniform bytes: mean 510, variance 4 · (256² − 1) / 12.
    const SD: f32 = 147.800_54;
    (sum as f32 - 510.0) * (1.0 / SD)
}

/// The sensor's reading (mm) of a true z-depth `z` (m), with the noise of word `x`, rounded to
/// the nearest millimetre; 0 (no reading) outside the usable range `[min, max]`.
#[inline]
fn reading_mm(z: f32, x: u32, noise_at_1m_m: f32, [min, max]: [f32; 2]) -> u16 {
    let mm = ((z + unit_normal(x) * noise_at_1m_m * z * z) * 1000.0).clamp(1.0, 65535.0);
    // Adding 2²³ leaves the nearest integer in the low mantissa bits: a rounding that
    // vectorises (a float-to-integer `as` does not, for its NaN and range checks).
    let nearest = ((mm + 8_388_608.0).to_bits() & 0xFFFF) as u16;
    if z >= min && z <= max { nearest } else { 0 }
}

/// A row's readings: `out[u]` is the reading of `z[u]`, the pixel `first + u`.
#[inline(always)]
fn noisy_row_portable(out: &mut [u16], z: &[f32], first: u32, keys: [u32; 2], noise_at_1m_m: f32, range: [f32; 2]) {
    for ((o, &z), i) in out.iter_mut().zip(z).zip(first..) {
        *o = reading_mm(z, pixel_word(i, keys), noise_at_1m_m, range);
    }
}

/// [`noisy_row_portable`] compiled for AVX2 (eight pixels per instruction, and a native
/// 32-bit multiply); the same operations, so the same readings bit for bit (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn noisy_row_avx2(out: &mut [u16], z: &[f32], first: u32, keys: [u32; 2], noise_at_1m_m: f32, range: [f32; 2]) {
    noisy_row_portable(out, z, first, keys, noise_at_1m_m, range);
}

/// A row's readings, on AVX2 where the processor has it.
fn noisy_row(out: &mut [u16], z: &[f32], first: u32, keys: [u32; 2], noise_at_1m_m: f32, range: [f32; 2]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, the one feature `noisy_row_avx2` is compiled for.
        #[allow(unsafe_code)]
        unsafe {
            noisy_row_avx2(out, z, first, keys, noise_at_1m_m, range)
        };
        return;
    }
    noisy_row_portable(out, z, first, keys, noise_at_1m_m, range);
}

/// A frame's noise keys, from one draw of the caller's generator: two for the pixels' depth
/// noise, two for the edge dropout.
#[derive(Debug, Clone, Copy)]
struct FrameKeys {
    depth: [u32; 2],
    dropout: [u32; 2],
}

impl FrameKeys {
    fn new(draw: u64) -> Self {
        // SplitMix64's finaliser spreads the one draw over the four keys.
        let mix = |mut z: u64| {
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        };
        let (a, b) = (mix(draw), mix(draw.wrapping_add(0x9e37_79b9_7f4a_7c15)));
        Self { depth: [a as u32, (a >> 32) as u32], dropout: [b as u32, (b >> 32) as u32] }
    }

    /// Whether edge pixel `i` reads nothing, with probability `p`.
    fn drops(&self, i: u32, p: f64) -> bool {
        f64::from(pixel_word(i, self.dropout)) < p * 4_294_967_296.0
    }
}

/// Pixels added on each side of a row's span of rays that can meet the object
/// ([`DepthCamera::row_span`]): far more than the span's rounding.
const SPAN_MARGIN_PX: f64 = 2.0;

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
    /// The support plane's z-depth per pixel (`f32`, what the noise is added to): it never
    /// changes, so it is computed once.
    plane: Vec<f32>,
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
        let plane = cam.plane_exact();
        cam.plane_edges =
            (0..h).flat_map(|v| (1..w - 1).map(move |u| v * w + u)).filter(|&i| plane[i - 1] < plane[i] - 0.02 || plane[i + 1] < plane[i] - 0.02).collect();
        cam.plane = plane.iter().map(|&z| z as f32).collect();
        cam
    }

    /// The support plane's exact z-depth per pixel (infinite where a ray misses it).
    fn plane_exact(&self) -> Vec<f64> {
        let (w, h) = (self.spec.width, self.spec.height);
        // Sized up front: collected from a `flat_map`, the vector would grow by doubling.
        let mut plane = Vec::with_capacity(w * h);
        plane.extend((0..h).flat_map(|v| (0..w).map(move |u| self.plane_depth(self.ray(u as f64, v as f64)))));
        plane
    }

    /// The z-depth at which the ray along `d` meets the support plane `z = 0`.
    fn plane_depth(&self, d: V3) -> f64 {
        if d[2] < -1e-12 { -self.origin[2] / d[2] } else { f64::INFINITY }
    }

    /// Intrinsics of the frames.
    pub fn intrinsics(&self) -> Intrinsics {
        self.spec.intrinsics
    }

    fn ray(&self, u: f64, v: f64) -> V3 {
        let k = &self.spec.intrinsics;
        self.ray_at((u - k.cx) / k.fx, (v - k.cy) / k.fy)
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
        for p in c.corners() {
            if let Some([pu, pv]) = self.project(p) {
                u0 = u0.min(pu);
                v0 = v0.min(pv);
                u1 = u1.max(pu);
                v1 = v1.max(pv);
            }
        }
        let clamp = |x: f64, n: usize| (x.max(0.0) as usize).min(n - 1);
        (u1 >= 0.0 && v1 >= 0.0 && u0 < w as f64 && v0 < h as f64)
            .then(|| (clamp(u0.floor() - 1.0, w), clamp(v0.floor() - 1.0, h), clamp(u1.ceil() + 1.0, w), clamp(v1.ceil() + 1.0, h)))
    }

    /// Every ray inside `bx` (row-major): `each(d, t)` with its direction and where it meets
    /// the object (`None`: it does not).
    fn cast_box(&self, c: &LyingObject, (u0, v0, u1, v1): (usize, usize, usize, usize), mut each: impl FnMut(V3, Option<f64>)) {
        let rays = c.rays_from(self.origin);
        let k = &self.spec.intrinsics;
        // `ray`'s arithmetic, its two image coordinates computed once per column and row.
        let columns = self.columns(u0, u1);
        for v in v0..=v1 {
            let b = (v as f64 - k.cy) / k.fy;
            for &a in &columns {
                let d = self.ray_at(a, b);
                each(d, c.intersect(rays, d));
            }
        }
    }

    /// The ray through image coordinates `a = (u − cx)/fx`, `b = (v − cy)/fy` (world): the
    /// camera-frame direction `(a, b, 1)`, whose parameter `t` is the z-depth.
    #[inline(always)]
    fn ray_at(&self, a: f64, b: f64) -> V3 {
        let [x, y, z] = self.axes;
        [x[0] * a + y[0] * b + z[0], x[1] * a + y[1] * b + z[1], x[2] * a + y[2] * b + z[2]]
    }

    /// The image coordinate `a` of each column `u0..=u1`.
    fn columns(&self, u0: usize, u1: usize) -> Vec<f64> {
        let k = &self.spec.intrinsics;
        (u0..=u1).map(|u| (u as f64 - k.cx) / k.fx).collect()
    }

    /// The image coordinates `a` of row `b`'s rays that can meet the object: those rays lie in
    /// one plane through the camera, and a ray meets the object only where it crosses the
    /// plane's cut through the object's bounding box, a convex polygon whose corners lie on
    /// the box's edges. The least and greatest `a` of those corners (`None`: the plane misses
    /// the box).
    fn row_span(&self, corners: &[V3; 8], b: f64) -> Option<(f64, f64)> {
        let [x, _, z] = self.axes;
        let normal = cross(x, self.ray_at(0.0, b));
        let side: [f64; 8] = std::array::from_fn(|i| dot(sub(corners[i], self.origin), normal));
        let mut span: Option<(f64, f64)> = None;
        let mut take = |p: V3| {
            let q = sub(p, self.origin);
            let depth = dot(q, z);
            if depth > 1e-9 {
                let a = dot(q, x) / depth;
                span = Some(span.map_or((a, a), |(lo, hi)| (lo.min(a), hi.max(a))));
            }
        };
        for i in 0..8 {
            if side[i] == 0.0 {
                take(corners[i]);
            }
            for bit in [1, 2, 4] {
                let j = i | bit;
                if j != i && (side[i] < 0.0) != (side[j] < 0.0) && side[i] != 0.0 && side[j] != 0.0 {
                    let t = side[i] / (side[i] - side[j]);
                    take([
                        corners[i][0] + t * (corners[j][0] - corners[i][0]),
                        corners[i][1] + t * (corners[j][1] - corners[i][1]),
                        corners[i][2] + t * (corners[j][2] - corners[i][2]),
                    ]);
                }
            }
        }
        span
    }

    /// Exact z-depths inside `bx` (row-major, the box's own width): the plane, with the object
    /// in front of it where a ray meets it.
    fn render_box(&self, c: &LyingObject, bx: (usize, usize, usize, usize)) -> Vec<f64> {
        let mut out = Vec::with_capacity((bx.2 - bx.0 + 1) * (bx.3 - bx.1 + 1));
        self.cast_box(c, bx, |d, t| {
            let plane = self.plane_depth(d);
            out.push(t.map_or(plane, |t| plane.min(t)));
        });
        out
    }

    /// The object's z-depths inside `bx` in `f32` (infinite where a ray misses it): over the
    /// cached plane, `plane.min(t)` is [`DepthCamera::render_box`]'s depth rounded to `f32`
    /// (rounding is monotone, and the cache holds the same rays' plane depths rounded), without
    /// the plane's division per pixel.
    ///
    /// Only the rays of each row's [`DepthCamera::row_span`] are cast, widened by
    /// [`SPAN_MARGIN_PX`] for rounding: the others cannot meet the object (about half the
    /// box, for a head lying at an angle).
    fn object_depths(&self, c: &LyingObject, (u0, v0, u1, v1): (usize, usize, usize, usize)) -> Vec<f32> {
        let bw = u1 - u0 + 1;
        let mut out = vec![f32::INFINITY; bw * (v1 - v0 + 1)];
        let rays = c.rays_from(self.origin);
        let corners = c.corners();
        let k = &self.spec.intrinsics;
        let columns = self.columns(u0, u1);
        for (v, row) in (v0..=v1).zip(out.chunks_exact_mut(bw)) {
            let b = (v as f64 - k.cy) / k.fy;
            let Some((lo, hi)) = self.row_span(&corners, b) else { continue };
            // The span's columns `first..end` in the box (all of them for a degenerate cut).
            let (first, end) = ((k.cx + k.fx * lo).floor() - SPAN_MARGIN_PX - u0 as f64, (k.cx + k.fx * hi).ceil() + SPAN_MARGIN_PX + 1.0 - u0 as f64);
            let (first, end) = if first.is_finite() && end.is_finite() {
                let first = first.clamp(0.0, bw as f64) as usize;
                (first, (end.clamp(0.0, bw as f64) as usize).max(first))
            } else {
                (0, bw)
            };
            for (o, &a) in row[first..end].iter_mut().zip(&columns[first..end]) {
                *o = c.intersect(rays, self.ray_at(a, b)).map_or(f32::INFINITY, |t| t as f32);
            }
        }
        out
    }

    /// Noise-free z-depths (m) of the support plane `z = 0` and, if given, the object.
    pub fn render_exact(&self, object: Option<&LyingObject>) -> Vec<f64> {
        let w = self.spec.width;
        let mut depth = self.plane_exact();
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
    /// costs one pass of noise over the image plus the object's pixels. The noise is
    /// counter-based (`pixel_word`): one draw of the caller's generator keys the whole frame.
    pub fn render(&self, object: Option<&LyingObject>, rng: &mut impl Rng) -> DepthImage {
        let keys = FrameKeys::new(rng.next_u64());
        let (w, h) = (self.spec.width, self.spec.height);
        let s = &self.spec;
        let boxed = object.and_then(|c| self.object_box(c).map(|b| (self.object_depths(c, b), b)));
        let mut out = DepthImage::filled(w, h, 0);
        let (noise, range) = (s.noise_at_1m_m as f32, [s.min_range_m as f32, s.max_range_m as f32]);
        let mut z_row = vec![0.0f32; w];
        let mut plane_edges = self.plane_edges.iter().copied().peekable();
        for v in 0..h {
            let row = v * w;
            // The row's exact depths: the plane, and the object's box over it (a copy only
            // for the box's rows).
            let plane = &self.plane[row..row + w];
            let box_columns = boxed.as_ref().filter(|(_, (_, v0, _, v1))| (*v0..=*v1).contains(&v)).map(|(local, (u0, v0, u1, _))| {
                let (u0, v0, u1) = (*u0, *v0, *u1);
                let bw = u1 - u0 + 1;
                z_row.copy_from_slice(plane);
                for (z, &t) in z_row[u0..=u1].iter_mut().zip(&local[(v - v0) * bw..(v - v0 + 1) * bw]) {
                    *z = z.min(t);
                }
                (u0.max(1), u1.min(w - 2))
            });
            let z_row: &[f32] = if box_columns.is_some() { &z_row } else { plane };
            let out_row = &mut out.data[row..row + w];
            noisy_row(out_row, z_row, row as u32, keys.depth, noise, range);
            // Depth edges: a stereo sensor loses the background pixels its second view cannot
            // see past a foreground edge (the occlusion shadow along the baseline, here the image
            // x axis): a pixel more than 20 mm behind its horizontal neighbour may read nothing.
            // Edges lie where the plane itself jumps (precomputed) or inside the object's box.
            let is_edge = |u: usize| z_row[u - 1] < z_row[u] - 0.02 || z_row[u + 1] < z_row[u] - 0.02;
            let mut drop_if_edge = |u: usize| {
                if is_edge(u) && keys.drops((row + u) as u32, s.edge_dropout) {
                    out_row[u] = 0;
                }
            };
            while let Some(i) = plane_edges.next_if(|&i| i < row + w) {
                let u = i - row;
                if box_columns.is_none_or(|(c0, c1)| u < c0 || u > c1) {
                    drop_if_edge(u);
                }
            }
            if let Some((c0, c1)) = box_columns {
                (c0..=c1).for_each(&mut drop_if_edge);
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

    /// Pearson's correlation of two equally long samples.
    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let (va, vb): (f64, f64) = (a.iter().map(|x| (x - ma).powi(2)).sum(), b.iter().map(|y| (y - mb).powi(2)).sum());
        cov / (va * vb).sqrt()
    }

    #[test]
    fn the_noise_has_the_sensor_models_spread_and_no_pattern() {
        // The D435 at 0.6 m: σ = 4.2 mm · 0.6² = 1.512 mm, plus the 1 mm quantisation's 1/12 mm².
        let c = camera(CameraModel::RealSenseD435, 0.6);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2019);
        let frames: Vec<Vec<f64>> = (0..3).map(|_| c.render(None, &mut rng).data.iter().map(|&v| f64::from(v) - 600.0).collect()).collect();
        let expected_sd = (1.512f64.powi(2) + 1.0 / 12.0).sqrt();
        for f in &frames {
            let n = f.len() as f64;
            let mean = f.iter().sum::<f64>() / n;
            let sd = (f.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
            assert!(mean.abs() < 0.02, "mean deviation {mean} mm");
            assert!((sd / expected_sd - 1.0).abs() < 0.02, "sd {sd} mm against {expected_sd}");
            // Gaussian-like: a reading within 1 mm of the truth is noise under 1.5 mm, which a
            // normal of σ = 1.512 mm draws 67.9 % of the time.
            let within = f.iter().filter(|d| d.abs() <= 1.0).count() as f64 / n;
            assert!((within - 0.679).abs() < 0.02, "{within} within 1 mm");
            // No pattern between neighbours, along a row or down a column (σ of r ≈ 0.002 here).
            let r_u = correlation(&f[..f.len() - 1], &f[1..]);
            let r_v = correlation(&f[..f.len() - 640], &f[640..]);
            assert!(r_u.abs() < 0.01 && r_v.abs() < 0.01, "neighbour correlation {r_u}, {r_v}");
        }
        // Successive frames are unrelated, pixel by pixel.
        for (a, b) in [(0, 1), (1, 2), (0, 2)] {
            let r = correlation(&frames[a], &frames[b]);
            assert!(r.abs() < 0.01, "frames {a} and {b}: r = {r}");
        }
    }

    #[test]
    fn the_object_s_depth_edges_drop_out_at_the_model_s_rate() {
        let c = camera(CameraModel::RealSenseD435, 0.5);
        let cyl = LyingObject::on_support(&FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 }, 0.0, 0.0, 0.4);
        let exact = c.render_exact(Some(&cyl));
        let edges: Vec<usize> =
            (0..480 * 640).filter(|&i| i % 640 != 0 && i % 640 != 639 && (exact[i - 1] < exact[i] - 0.02 || exact[i + 1] < exact[i] - 0.02)).collect();
        assert!(edges.len() > 100, "{} edge pixels", edges.len());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut dropped, mut elsewhere) = (0, 0);
        for _ in 0..10 {
            let frame = c.render(Some(&cyl), &mut rng);
            dropped += edges.iter().filter(|&&i| frame.data[i] == 0).count();
            elsewhere += frame.data.iter().filter(|&&v| v == 0).count();
        }
        let rate = dropped as f64 / (10 * edges.len()) as f64;
        // D435: half the edge pixels, and no pixel off an edge.
        assert!((rate - 0.5).abs() < 0.05, "edge dropout {rate}");
        assert_eq!(elsewhere, dropped);
    }

    #[test]
    fn the_avx2_rows_are_the_portable_rows() {
        // Depths in and out of the D435's range, far beyond it, and a ray that misses the plane.
        let mut z: Vec<f32> = (0..640 * 8).map(|i| 0.25 + i as f32 * 0.002).collect();
        z.extend([f32::INFINITY, 0.0, 0.3, 10.0, 65.0, 70.0]);
        let mut portable = vec![0u16; z.len()];
        noisy_row_portable(&mut portable, &z, 300_000, [0x1234_5678, 0x9abc_def0], 0.0042, [0.3, 10.0]);
        assert!(portable.contains(&0) && portable.iter().any(|&v| v > 9000));
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut avx2 = vec![0u16; z.len()];
            // SAFETY: the processor has AVX2.
            #[allow(unsafe_code)]
            unsafe {
                noisy_row_avx2(&mut avx2, &z, 300_000, [0x1234_5678, 0x9abc_def0], 0.0042, [0.3, 10.0])
            };
            assert_eq!(avx2, portable);
        }
    }

    #[test]
    fn the_object_over_the_cached_plane_is_the_exact_depth_in_f32() {
        // Three shapes at poses half out of view, tilted cameras: what `render` starts from
        // is `render_exact` rounded to f32, pixel for pixel.
        for (model, height) in [(CameraModel::RealSenseD435, 0.5), (CameraModel::RealSenseD435, 0.35), (CameraModel::AsusXtion, 0.9)] {
            let cam =
                DepthCamera::new(&CameraConfig { model, position_m: vec![0.05, -0.02, height], look_at_m: vec![0.0, 0.01, 0.0], source: Default::default() });
            let shapes = [
                FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 },
                FoodShape::Capsule { radius_m: 0.02, length_m: 0.2 },
                FoodShape::Ellipsoid { length_m: 0.1, width_m: 0.08, height_m: 0.06 },
            ];
            for (i, shape) in shapes.iter().enumerate() {
                for (x, yaw) in [(0.0, 0.3), (0.2, -1.1), (-0.31, 2.0)] {
                    let obj = LyingObject::on_support(shape, x, 0.01 * i as f64, yaw);
                    let Some(bx) = cam.object_box(&obj) else { continue };
                    let (u0, v0, u1, v1) = bx;
                    let bw = u1 - u0 + 1;
                    // Ray by ray, as `ray` and `intersect` compute each on its own.
                    let exact: Vec<f64> = (v0..=v1)
                        .flat_map(|v| (u0..=u1).map(move |u| (u, v)))
                        .map(|(u, v)| {
                            let d = cam.ray(u as f64, v as f64);
                            let plane = cam.plane_depth(d);
                            obj.intersect(obj.rays_from(cam.origin), d).map_or(plane, |t| plane.min(t))
                        })
                        .collect();
                    assert_eq!(exact, cam.render_box(&obj, bx));
                    for (j, (&t, &e)) in cam.object_depths(&obj, bx).iter().zip(&exact).enumerate() {
                        let plane = cam.plane[(v0 + j / bw) * cam.spec.width + u0 + j % bw];
                        assert_eq!(plane.min(t).to_bits(), (e as f32).to_bits(), "{model:?} {shape:?} at x {x}, pixel {j} of the box");
                    }
                }
            }
        }
    }
}
