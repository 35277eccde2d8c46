//! One soft object in a grasp: the contact problem between the pads and the model's surface
//! nodes, solved each tick, and the tissue's yield.

use super::*;

/// An object-frame vector (x length, y width, z up) in the rigid body's frame, whose y axis
/// is the object's length and −x its width (how the simulation lays the object in the hand).
pub(crate) fn to_body(v: [f64; 3]) -> Vector {
    Vector::new(-v[1] as f32, v[0] as f32, v[2] as f32)
}

/// A pad as the contact problem sees it.
pub struct PadContact<'a> {
    /// Pad index (0–5).
    pub index: usize,
    /// Its collider shape and world pose.
    pub shape: &'a dyn Shape,
    /// World pose of the collider.
    pub pose: Pose,
    /// Radius of a ball around `pose`'s origin that holds the whole collider, m.
    pub bound_m: f32,
}

/// One deformable object in one episode: its scaled model, the pads' offsets, the last
/// contact solution and the damage so far.
#[derive(Debug, Clone)]
pub struct SoftFood {
    pub(crate) model: Arc<SoftModel>,
    pub(crate) scale: f64,
    pub(crate) modulus_pa: f64,
    pub(crate) yield_pa: f64,
    pub(crate) bruise_m3: f64,
    /// The deepest indentation a pad is allowed: 30 % of the zone's largest semi-axis, m.
    pub(crate) max_offset_m: f64,
    /// Penetration each pad is allowed into the rigid collider (the indentation), m.
    pub offset_m: [f64; NUM_PADS],
    /// Nodal contact forces of the last solve, N.
    pub(crate) forces: Vec<f64>,
    /// Pad pressing each node (`usize::MAX`: none).
    pub(crate) owner: Vec<usize>,
    /// The mesh's push-back per pad at the last solve, N.
    pub(crate) fem_force: [f64; NUM_PADS],
    /// Stiffness of each pad's active nodes under a uniform extra indentation, N/m.
    pub(crate) pad_stiffness: [f64; NUM_PADS],
    /// Nodal forces summed over this tick's steps, and the steps.
    pub(crate) tick_forces: Vec<f64>,
    pub(crate) tick_steps: u32,
    /// Consecutive ticks each cell has been above yield.
    pub(crate) over_yield: Vec<u8>,
    pub(crate) yielded: Vec<bool>,
    pub(crate) plastic_m3: f64,
    pub(crate) peak_pa: f64,
    // Scratch.
    pub(crate) active: Vec<usize>,
    pub(crate) penetration: Vec<f64>,
}

impl SoftFood {
    /// The object `soft` of shape `base` (scale 1) at size factor `scale`.
    pub fn new(base: &FoodShape, soft: &SoftBody, scale: f64) -> Result<Self, String> {
        let model = SoftModel::shared(base, soft)?;
        let n = model.len();
        let cells = model.cell_volumes.len();
        let max_offset_m = 0.3 * model.nodes.iter().map(|p| p[1].abs().max(p[2].abs())).fold(0.0, f64::max) * scale;
        Ok(Self {
            model,
            scale,
            modulus_pa: soft.young_modulus_kpa * 1e3,
            yield_pa: soft.yield_stress_kpa * 1e3,
            bruise_m3: soft.bruise_volume_mm3 * 1e-9,
            max_offset_m,
            offset_m: [0.0; NUM_PADS],
            forces: vec![0.0; n],
            owner: vec![usize::MAX; n],
            fem_force: [0.0; NUM_PADS],
            pad_stiffness: [0.0; NUM_PADS],
            tick_forces: vec![0.0; n],
            tick_steps: 0,
            over_yield: vec![0; cells],
            yielded: vec![false; cells],
            plastic_m3: 0.0,
            peak_pa: 0.0,
            active: Vec::new(),
            penetration: vec![0.0; n],
        })
    }

    /// The condensed model.
    pub fn model(&self) -> &SoftModel {
        &self.model
    }

    pub(crate) fn c(&self, i: usize, j: usize) -> f64 {
        self.model.compliance[i * self.model.len() + j] / (self.scale * self.modulus_pa)
    }

    /// Solves the contact problem for the pads at their current poses against the object at
    /// `object_pose` (the rigid body's pose; object frame x = length, y = width, z = up).
    pub fn solve(&mut self, object_pose: &Pose, pads: &[PadContact<'_>]) {
        self.tick_steps += 1;
        self.owner.iter_mut().for_each(|o| *o = usize::MAX);
        self.forces.iter_mut().for_each(|f| *f = 0.0);
        self.fem_force = [0.0; NUM_PADS];
        self.pad_stiffness = [0.0; NUM_PADS];
        self.active.clear();
        let set = self.candidate_set(object_pose, pads);
        if set.is_empty() {
            return;
        }
        let solution = self.active_set(&set);
        let Some((active, f, chol)) = solution else {
            // Touching but not pressed: each pad's stiffness is that of its nearest node alone.
            for &i in &set {
                let pad = self.owner[i];
                let k = 1.0 / self.c(i, i);
                if pad < NUM_PADS && k > self.pad_stiffness[pad] {
                    self.pad_stiffness[pad] = k;
                }
            }
            return;
        };
        for (r, &i) in active.iter().enumerate() {
            self.forces[i] = f[r];
            self.tick_forces[i] += f[r];
            self.fem_force[self.owner[i]] += f[r];
        }
        for pad in 0..NUM_PADS {
            let ones = DVector::from_fn(active.len(), |r, _| if self.owner[active[r]] == pad { 1.0 } else { 0.0 });
            if ones.sum() > 0.0 {
                let x = chol.solve(&ones);
                self.pad_stiffness[pad] = ones.dot(&x);
            }
        }
        for &i in &set {
            let pad = self.owner[i];
            if pad < NUM_PADS && self.pad_stiffness[pad] == 0.0 {
                self.pad_stiffness[pad] = 1.0 / self.c(i, i);
            }
        }
        self.active = active;
    }

    /// The nodes in or near a pad, each with its penetration into the deepest one and that
    /// pad as its owner.
    pub(crate) fn candidate_set(&mut self, object_pose: &Pose, pads: &[PadContact<'_>]) -> Vec<usize> {
        let mut set: Vec<usize> = Vec::new();
        for i in 0..self.model.len() {
            let p0 = self.model.nodes[i];
            let n0 = self.model.normals[i];
            let p = object_pose.transform_point(to_body([p0[0] * self.scale, p0[1] * self.scale, p0[2] * self.scale]));
            let normal = object_pose.rotation * to_body(n0);
            let mut best = (f32::NEG_INFINITY, usize::MAX);
            for pad in pads {
                if (p - pad.pose.translation).length() > pad.bound_m + NEAR_M {
                    continue;
                }
                let proj = pad.shape.project_point(&pad.pose, p, false);
                let pen = if proj.is_inside {
                    pad.shape.cast_ray(&pad.pose, &Ray::new(p, -normal), 0.05, false).unwrap_or((proj.point - p).length())
                } else {
                    -(proj.point - p).length()
                };
                if pen > best.0 {
                    best = (pen, pad.index);
                }
            }
            if best.0 > -NEAR_M {
                set.push(i);
                self.penetration[i] = f64::from(best.0);
                self.owner[i] = best.1;
            }
        }
        set
    }

    /// The active-set method on the candidate set: the pressed nodes, their forces and the
    /// factor of their compliance block (`None`: touching but not pressed).
    pub(crate) fn active_set(&self, set: &[usize]) -> Option<ActiveSolution> {
        // Active set: start with the penetrating nodes.
        let mut active: Vec<usize> = set.iter().copied().filter(|&i| self.penetration[i] > 0.0).collect();
        let mut solution: Option<ActiveSolution> = None;
        for _ in 0..4 * set.len() + 8 {
            if active.is_empty() {
                solution = None;
                break;
            }
            let m = active.len();
            let ca = DMatrix::from_fn(m, m, |r, c| self.c(active[r], active[c]));
            let Some(chol) = ca.cholesky() else { break };
            let mut f = chol.solve(&DVector::from_fn(m, |r, _| self.penetration[active[r]]));
            // Drop the most negative force first.
            let (worst, min_f) = f.iter().enumerate().fold((0, f64::INFINITY), |acc, (r, &v)| if v < acc.1 { (r, v) } else { acc });
            if min_f < 0.0 {
                // Kept clipped in case the iterations run out (a cycling active set).
                f.iter_mut().for_each(|v| *v = v.max(0.0));
                solution = Some((active.clone(), f, chol));
                active.remove(worst);
                continue;
            }
            // Add the most violated inactive node.
            let mut violated = (0.0, usize::MAX);
            for &i in set {
                if active.contains(&i) {
                    continue;
                }
                let w: f64 = active.iter().enumerate().map(|(r, &j)| self.c(i, j) * f[r]).sum();
                let v = self.penetration[i] - w;
                if v > violated.0 + 1e-9 {
                    violated = (v, i);
                }
            }
            if violated.1 != usize::MAX {
                active.push(violated.1);
                continue;
            }
            solution = Some((active.clone(), f, chol));
            break;
        }
        solution
    }

    /// Moves each pad's offset toward the indentation at which the mesh pushes back with the
    /// force the solver transmitted, `solver_n[pad]` (N).
    pub fn update_offsets(&mut self, solver_n: &[f64]) {
        for pad in 0..NUM_PADS {
            let target = solver_n.get(pad).copied().unwrap_or(0.0);
            let k = self.pad_stiffness[pad];
            let step = if k > 0.0 { RELAX * (target - self.fem_force[pad]) / k } else { -RELAX * self.offset_m[pad] };
            self.offset_m[pad] = (self.offset_m[pad] + step).clamp(0.0, self.max_offset_m);
        }
    }

    /// The mesh's push-back on pad `pad` at the last solve, N.
    pub fn fem_force_n(&self, pad: usize) -> f64 {
        self.fem_force.get(pad).copied().unwrap_or(0.0)
    }

    /// Evaluates the tissue's stress under this tick's mean nodal forces and accounts the
    /// cells that have been past yield for [`YIELD_TICKS`] ticks in a row (as the pressure
    /// rule, a one-tick spike of the closing impact does not bruise).
    pub fn account_damage(&mut self) {
        let model = &self.model;
        let cells = model.cell_volumes.len();
        let s2 = (self.scale * self.scale) as f32;
        let steps = f64::from(self.tick_steps.max(1));
        self.tick_forces.iter_mut().for_each(|f| *f /= steps);
        self.tick_steps = 0;
        let loaded: Vec<usize> = (0..model.len()).filter(|&i| self.tick_forces[i] > 0.0).collect();
        self.peak_pa = loaded.iter().map(|&i| self.tick_forces[i] / (model.areas[i] * self.scale * self.scale)).fold(0.0, f64::max);
        let yield2 = (self.yield_pa * self.yield_pa) as f32;
        for e in 0..cells {
            if self.yielded[e] {
                continue;
            }
            let mut sigma = [0.0f32; 6];
            for &i in &loaded {
                let f = self.tick_forces[i] as f32 / s2;
                let row = &model.stress[(i * cells + e) * 6..(i * cells + e) * 6 + 6];
                for q in 0..6 {
                    sigma[q] += f * row[q];
                }
            }
            let [sx, sy, sz, txy, tyz, tzx] = sigma;
            let vm2 = 0.5 * ((sx - sy).powi(2) + (sy - sz).powi(2) + (sz - sx).powi(2)) + 3.0 * (txy * txy + tyz * tyz + tzx * tzx);
            if vm2 > yield2 {
                self.over_yield[e] = self.over_yield[e].saturating_add(1);
                if usize::from(self.over_yield[e]) >= YIELD_TICKS {
                    self.yielded[e] = true;
                    self.plastic_m3 += model.cell_volumes[e] * self.scale.powi(3);
                }
            } else {
                self.over_yield[e] = 0;
            }
        }
        self.tick_forces.iter_mut().for_each(|f| *f = 0.0);
    }

    /// Volume of tissue that has yielded this episode, mm³.
    pub fn plastic_volume_mm3(&self) -> f64 {
        self.plastic_m3 * 1e9
    }

    /// Whether the yielded volume passes the type's bruise threshold.
    pub fn bruised(&self) -> bool {
        self.plastic_m3 > self.bruise_m3
    }

    /// Highest nodal contact pressure of the last accounted solve, kPa.
    pub fn peak_pressure_kpa(&self) -> f64 {
        self.peak_pa * 1e-3
    }

    /// Contact pressure (Pa) that pad `pad` puts on the surface at world point `p`,
    /// interpolated from the nodal pressures of the last solve.
    pub fn pressure_at(&self, object_pose: &Pose, pad: usize, p: Vector) -> f64 {
        let local = object_pose.inverse_transform_point(p);
        let s = self.scale;
        // Body frame → object frame (see `to_body`).
        let q = [f64::from(local.y) / s, -f64::from(local.x) / s, f64::from(local.z) / s];
        let Some(weights) = self.model.surface_weights(q) else { return 0.0 };
        weights.iter().filter(|(i, _)| self.owner[*i] == pad).map(|&(i, wt)| wt * self.forces[i] / (self.model.areas[i] * s * s)).sum()
    }
}
