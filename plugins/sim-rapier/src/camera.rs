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

/// A lying cylinder on the support: centre, unit axis, radius and half length (m).
#[derive(Debug, Clone, Copy)]
pub struct LyingCylinder {
    /// Centre, m (world).
    pub centre: V3,
    /// Unit axis direction (horizontal).
    pub axis: V3,
    /// Radius, m.
    pub radius: f64,
    /// Half length, m.
    pub half_length: f64,
}

impl LyingCylinder {
    /// The food object lying on the support plane `z = 0` at `(x, y)` with yaw `yaw`.
    pub fn on_support(shape: &FoodShape, x: f64, y: f64, yaw: f64) -> Self {
        let FoodShape::Cylinder { radius_m, length_m } = *shape;
        Self { centre: [x, y, radius_m], axis: [yaw.cos(), yaw.sin(), 0.0], radius: radius_m, half_length: 0.5 * length_m }
    }

    /// Smallest ray parameter `t > 0` where `o + t·d` meets the (capped) cylinder.
    fn intersect(&self, o: V3, d: V3) -> Option<f64> {
        let oc = sub(o, self.centre);
        let (da, oa) = (dot(d, self.axis), dot(oc, self.axis));
        let dp = sub(d, [self.axis[0] * da, self.axis[1] * da, self.axis[2] * da]);
        let op = sub(oc, [self.axis[0] * oa, self.axis[1] * oa, self.axis[2] * oa]);
        let (a, b, c) = (dot(dp, dp), 2.0 * dot(dp, op), dot(op, op) - self.radius * self.radius);
        let mut best = f64::INFINITY;
        let disc = b * b - 4.0 * a * c;
        if a > 1e-12 && disc >= 0.0 {
            let t = (-b - disc.sqrt()) / (2.0 * a);
            if t > 0.0 && (oa + t * da).abs() <= self.half_length {
                best = t;
            }
        }
        // End caps.
        if da.abs() > 1e-12 {
            for s in [-1.0, 1.0] {
                let t = (s * self.half_length - oa) / da;
                if t > 0.0 && t < best {
                    let p = sub([oc[0] + t * d[0], oc[1] + t * d[1], oc[2] + t * d[2]], [self.axis[0] * s * self.half_length, self.axis[1] * s * self.half_length, self.axis[2] * s * self.half_length]);
                    if dot(p, p) <= self.radius * self.radius {
                        best = t;
                    }
                }
            }
        }
        best.is_finite().then_some(best)
    }
}

/// A standard-normal draw from one 64-bit word: the sum of four 16-bit uniforms
/// (Irwin–Hall), centred and scaled to unit variance. Close enough to Gaussian for sensor
/// noise, and several times cheaper per pixel than an exact sampler.
fn unit_normal(rng: &mut impl Rng) -> f64 {
    let x = rng.next_u64();
    let sum = (x & 0xFFFF) + ((x >> 16) & 0xFFFF) + ((x >> 32) & 0xFFFF) + (x >> 48);
    // Four U(0, 1): mean 2, variance 4/12.
    (sum as f64 / 65536.0 - 2.0) * 3f64.sqrt()
}

/// A pinhole depth camera at a pose.
///
/// ```
/// use liftcell_core::food::FoodShape;
/// use liftcell_core::scene::{CameraConfig, CameraModel};
/// use liftcell_sim_rapier::camera::{DepthCamera, LyingCylinder};
/// let cam = DepthCamera::new(&CameraConfig {
///     model: CameraModel::RealSenseD435,
///     position_m: vec![0.0, 0.0, 0.5],
///     look_at_m: vec![0.0, 0.0, 0.0],
///     vision: Default::default(),
/// });
/// let lettuce = LyingCylinder::on_support(&FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 }, 0.0, 0.0, 0.0);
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
        let mut cam = Self { spec: config.model.spec(), origin, axes: [x, y, z], plane: Vec::new() };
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

    /// Noise-free z-depths (m) of the support plane `z = 0` and, if given, the object.
    pub fn render_exact(&self, object: Option<&LyingCylinder>) -> Vec<f64> {
        let (w, h) = (self.spec.width, self.spec.height);
        let mut depth = self.plane.clone();
        if let Some(c) = object {
            // Only the object's projected bounding box can change.
            let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            let r = c.radius;
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let p = [
                            c.centre[0] + sx * (c.half_length * c.axis[0].abs() + r),
                            c.centre[1] + sy * (c.half_length * c.axis[1].abs() + r),
                            c.centre[2] + sz * r,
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
            if u1 >= 0.0 && v1 >= 0.0 && u0 < w as f64 && v0 < h as f64 {
                for v in clamp(v0.floor() - 1.0, h)..=clamp(v1.ceil() + 1.0, h) {
                    for u in clamp(u0.floor() - 1.0, w)..=clamp(u1.ceil() + 1.0, w) {
                        if let Some(t) = c.intersect(self.origin, self.ray(u as f64, v as f64)) {
                            let i = v * w + u;
                            depth[i] = depth[i].min(t);
                        }
                    }
                }
            }
        }
        depth
    }

    /// A noisy 16-bit frame (mm) as the sensor would deliver it.
    pub fn render(&self, object: Option<&LyingCylinder>, rng: &mut impl Rng) -> DepthImage {
        let exact = self.render_exact(object);
        let (w, h) = (self.spec.width, self.spec.height);
        let s = &self.spec;
        let mut out = DepthImage::filled(w, h, 0);
        for i in 0..w * h {
            let z = exact[i];
            if !(z >= s.min_range_m && z <= s.max_range_m) {
                continue;
            }
            let mm = ((z + unit_normal(rng) * s.noise_at_1m_m * z * z) * 1000.0).round();
            out.data[i] = mm.clamp(1.0, f64::from(u16::MAX)) as u16;
        }
        // Depth edges: a stereo sensor loses the background pixels its second view cannot see
        // past a foreground edge (the occlusion shadow along the baseline, here the image x
        // axis): a pixel more than 20 mm behind its horizontal neighbour may read nothing.
        for v in 0..h {
            for u in 1..w - 1 {
                let z = exact[v * w + u];
                let behind = exact[v * w + u - 1] < z - 0.02 || exact[v * w + u + 1] < z - 0.02;
                if behind && rng.random::<f64>() < s.edge_dropout {
                    out.data[v * w + u] = 0;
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
        DepthCamera::new(&CameraConfig { model, position_m: vec![0.0, 0.0, height], look_at_m: vec![0.0, 0.0, 0.0], vision: Default::default() })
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
        let cyl = LyingCylinder::on_support(&FoodShape::Cylinder { radius_m: 0.03, length_m: 0.14 }, 0.0, 0.0, 0.3);
        let d = c.render_exact(Some(&cyl));
        let centre = d[240 * 640 + 320];
        assert!((centre - 0.54).abs() < 1e-6, "top of the cylinder at {centre}");
        // The silhouette is the 140 × 60 mm outline seen at about the axis depth (0.57 m).
        let covered = d.iter().filter(|&&z| z < 0.6 - 1e-6).count() as f64;
        let expected = (385.0 * 0.14 / 0.57) * (385.0 * 0.06 / 0.57);
        assert!((covered - expected).abs() < 0.1 * expected, "{covered} px vs {expected}");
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
