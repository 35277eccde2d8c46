//! Deformable food: a coarse linear finite-element body under the pads, coupled to the rigid
//! solver through the pad contacts.
//!
//! # Model
//! The food's shape (scale 1) is meshed with hexahedral cells of about `cell_mm`: a structured
//! `nx × n × n` grid whose cross-sections are mapped from a square onto the shape's elliptical
//! section (the elliptical-grid square-to-disc map, so no cell degenerates on the axis), ends
//! of capsules and ellipsoids blunted at 35 % of the widest section. Linear isotropic
//! elasticity (Young's modulus `E`, Poisson's ratio `ν`), trilinear cells with 2 × 2 × 2 Gauss
//! points, assembled sparse and factorised once per shape (`nalgebra-sparse` Cholesky).
//!
//! The body moves as the rapier rigid body (mass, inertia, friction); the mesh carries the
//! deformation relative to it. Loads are balanced by inertia relief (the unbalanced part of a
//! pad load accelerates the body, it does not deform it) and displacements are taken
//! mass-orthogonal to the rigid motions, which makes the surface compliance symmetric and
//! independent of where the body is held. What the cell needs of it is condensed once:
//! * the normal compliance `C` between the lateral surface nodes of the grasp zone
//!   (|x| ≤ 45 mm at scale 1): inward displacement at node `j` per unit inward force at `i`;
//! * the stress at the centre of every cell of the zone per unit force at each node.
//!
//! Both scale exactly: at size factor `s` and modulus `E`, `C = C₁ / (s·E)` and stresses
//! `σ = σ₁ / s²` for the same forces, so one factorisation serves every object of a type.
//!
//! # Contact
//! Each physics step the surface nodes that lie inside a pad collider (or within 2 mm of one)
//! form a frictionless contact problem against the rigid pads: find nodal forces `f ≥ 0` with
//! `C f ≥ p` (each node pushed at least its penetration `p` inward) and complementarity, solved
//! by an active-set method with a dense Cholesky of the (small) active block. The rapier
//! solver keeps friction and the rigid motion: a hook lets each pad sink into the rigid
//! collider by an offset `δ`, and after each step `δ` moves toward the indentation at which the
//! mesh pushes back with the force the solver transmitted (a relaxed Newton step on the active
//! set's stiffness). In a hold the two agree; the texels take the mesh's pressure distribution
//! scaled to the solver's force, so they sum to the physical contact force.
//!
//! # Damage
//! After each tick the cells' von Mises stress is evaluated from the nodal forces. A cell whose
//! stress passes the tissue's yield stress has yielded (an elastic predictor: the yielded
//! tissue is counted, not redistributed); the episode's plastic volume is the volume of cells
//! that ever yielded, and the object is bruised when it exceeds the type's `bruise_volume_mm3`.

use liftcell_core::food::{FoodShape, SoftBody};
use liftcell_core::hand::NUM_PADS;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};
use nalgebra_sparse::factorization::CscCholesky;
use nalgebra_sparse::{CooMatrix, CscMatrix};
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query::Ray;
use rapier3d::parry::shape::Shape;
use std::sync::{Arc, Mutex, OnceLock};

/// Half-length of the grasp zone (candidate contact nodes) at scale 1, m: the pinch closes on
/// the object's middle, and the pads are 20 mm wide.
const ZONE_HALF_M: f64 = 0.045;
/// Nodes this close outside a pad join the contact problem (they may bulge into it), m.
const NEAR_M: f32 = 0.002;
/// Ticks in a row a cell's stress must pass yield to count as yielded (0.1 s at 30 Hz).
pub const YIELD_TICKS: usize = 3;
/// Relaxation of the offset update.
const RELAX: f64 = 0.5;

/// The condensed finite-element model of one food shape at scale 1 and `E` = 1 Pa.
#[derive(Debug)]
pub struct SoftModel {
    /// Candidate contact nodes (lateral surface of the grasp zone), object frame, m.
    pub nodes: Vec<[f64; 3]>,
    /// Their outward unit normals.
    pub normals: Vec<[f64; 3]>,
    /// Their tributary surface areas, m².
    pub areas: Vec<f64>,
    /// `n × n` row-major normal compliance, m/N at `E` = 1 Pa.
    pub compliance: Vec<f64>,
    /// Volume of each cell of the zone, m³.
    pub cell_volumes: Vec<f64>,
    /// `stress[(i·cells + e)·6 + c]`: Voigt stress component `c` at the centre of cell `e`
    /// per unit inward force at node `i`, Pa/N.
    pub stress: Vec<f32>,
    /// Number of finite-element nodes and cells of the whole mesh.
    pub mesh_nodes: usize,
    /// Cells of the whole mesh.
    pub mesh_cells: usize,
    /// x of each node column of the zone, m (increasing).
    columns_x: Vec<f64>,
    /// Semi-axes (y, z) of the section at each column, m.
    columns_ab: Vec<(f64, f64)>,
    /// Angle of each ring position in the section (increasing, in (−π, π]).
    ring_angle: Vec<f64>,
    /// Candidate index of (column, ring position).
    grid: Vec<usize>,
}

type CacheKey = (u64, u64, u64, u64, u64, u8);
type Cache = Mutex<Vec<(CacheKey, Arc<SoftModel>)>>;
/// An active set, its forces and the factor of its compliance block.
type ActiveSolution = (Vec<usize>, DVector<f64>, nalgebra::Cholesky<f64, nalgebra::Dyn>);

/// Corners of the trilinear cell in natural coordinates, in the cell's node order.
const CORNERS: [[f64; 3]; 8] = [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., 1., 1.], [-1., 1., 1.]];

/// The structured hexahedral mesh of a shape: `nx × n × n` cells, cross-sections mapped from
/// the square onto the (blunted) elliptical section.
struct Mesh<'a> {
    shape: &'a FoodShape,
    length: f64,
    a_max: f64,
    b_max: f64,
    /// The requested cell size, m.
    cell_m: f64,
    nx: usize,
    n: usize,
    /// x of each node column, m.
    xs: Vec<f64>,
    /// Node positions, object frame, m.
    pos: Vec<[f64; 3]>,
}

impl<'a> Mesh<'a> {
    fn new(shape: &'a FoodShape, cell_m: f64) -> Self {
        let [length, width, height] = shape.extents_m();
        let even = |v: f64| {
            let n = (v.ceil() as usize).max(4);
            n + n % 2
        };
        let nx = even(length / cell_m);
        let n = even(width.max(height) / cell_m);
        let xs: Vec<f64> = (0..=nx).map(|i| -0.5 * length + length * i as f64 / nx as f64).collect();
        let mut mesh = Self { shape, length, a_max: 0.5 * width, b_max: 0.5 * height, cell_m, nx, n, xs, pos: Vec::new() };
        let uv = |j: usize| -1.0 + 2.0 * j as f64 / n as f64;
        let mut pos = vec![[0.0f64; 3]; mesh.node_count()];
        for (i, &x) in mesh.xs.iter().enumerate() {
            let (a, b) = mesh.semi(x);
            for j in 0..=n {
                for k in 0..=n {
                    let (u, v) = (uv(j), uv(k));
                    pos[mesh.id(i, j, k)] = [x, a * u * (1.0 - 0.5 * v * v).sqrt(), b * v * (1.0 - 0.5 * u * u).sqrt()];
                }
            }
        }
        mesh.pos = pos;
        mesh
    }

    fn node_count(&self) -> usize {
        (self.nx + 1) * (self.n + 1) * (self.n + 1)
    }

    /// The node of column `i`, grid position `(j, k)`.
    fn id(&self, i: usize, j: usize, k: usize) -> usize {
        (i * (self.n + 1) + j) * (self.n + 1) + k
    }

    /// Semi-axes of the section at `x`, the ends blunted at 35 % of the widest section.
    fn semi(&self, x: f64) -> (f64, f64) {
        let (w, h) = self.shape.section_at(x.clamp(-0.5 * self.length, 0.5 * self.length));
        ((0.5 * w).max(0.35 * self.a_max), (0.5 * h).max(0.35 * self.b_max))
    }

    /// The eight nodes of cell `(i, j, k)`, in [`CORNERS`] order.
    fn cell_nodes(&self, i: usize, j: usize, k: usize) -> [usize; 8] {
        let id = |i, j, k| self.id(i, j, k);
        [id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k), id(i, j, k + 1), id(i + 1, j, k + 1), id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1)]
    }

    /// Strain-displacement matrix and Jacobian determinant of a cell at natural point `g`.
    fn b_at(&self, nodes: &[usize; 8], g: [f64; 3]) -> Result<(nalgebra::SMatrix<f64, 6, 24>, f64), String> {
        let mut dn = [[0.0f64; 3]; 8];
        for (c, s) in CORNERS.iter().enumerate() {
            let f = [1.0 + s[0] * g[0], 1.0 + s[1] * g[1], 1.0 + s[2] * g[2]];
            dn[c] = [0.125 * s[0] * f[1] * f[2], 0.125 * s[1] * f[0] * f[2], 0.125 * s[2] * f[0] * f[1]];
        }
        let mut jac = Matrix3::<f64>::zeros();
        for c in 0..8 {
            let p = self.pos[nodes[c]];
            for r in 0..3 {
                for q in 0..3 {
                    jac[(r, q)] += dn[c][r] * p[q];
                }
            }
        }
        let det = jac.determinant();
        let inv = jac.try_inverse().filter(|_| det > 0.0).ok_or_else(|| format!("a cell of the soft-body mesh is inverted (det J = {det:e})"))?;
        let mut b = nalgebra::SMatrix::<f64, 6, 24>::zeros();
        for (c, d) in dn.iter().enumerate().take(8) {
            let g = inv * Vector3::new(d[0], d[1], d[2]);
            let col = 3 * c;
            b[(0, col)] = g.x;
            b[(1, col + 1)] = g.y;
            b[(2, col + 2)] = g.z;
            b[(3, col)] = g.y;
            b[(3, col + 1)] = g.x;
            b[(4, col + 1)] = g.z;
            b[(4, col + 2)] = g.y;
            b[(5, col)] = g.z;
            b[(5, col + 2)] = g.x;
        }
        Ok((b, det))
    }
}

/// Isotropic elasticity at E = 1, Voigt order xx, yy, zz, xy, yz, zx.
fn elasticity(nu: f64) -> Matrix6<f64> {
    let lam = nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = 0.5 / (1.0 + nu);
    let mut d = Matrix6::<f64>::zeros();
    for r in 0..3 {
        for c in 0..3 {
            d[(r, c)] = lam;
        }
        d[(r, r)] += 2.0 * mu;
        d[(r + 3, r + 3)] = mu;
    }
    d
}

/// The assembled and factorised stiffness, the lumped nodal masses (unit density), the cells
/// of the grasp zone with their volumes, and the supported degrees of freedom.
struct Assembled {
    chol: CscCholesky<f64>,
    mass: Vec<f64>,
    zone_cells: Vec<([usize; 8], f64)>,
    fixed: [usize; 6],
}

impl Assembled {
    fn of(mesh: &Mesh, d: &Matrix6<f64>) -> Result<Self, String> {
        let (nx, n, cell_m) = (mesh.nx, mesh.n, mesh.cell_m);
        // Statically determinate support (3-2-1) at the centre: with balanced loads it
        // carries nothing, it only removes the rigid motions from the factorisation.
        let (ci, cj) = (nx / 2, n / 2);
        let id = |i, j, k| mesh.id(i, j, k);
        let fixed = [
            3 * id(ci, cj, cj),
            3 * id(ci, cj, cj) + 1,
            3 * id(ci, cj, cj) + 2,
            3 * id(ci + 1, cj, cj) + 1,
            3 * id(ci + 1, cj, cj) + 2,
            3 * id(ci, cj + 1, cj) + 2,
        ];
        let node_count = mesh.node_count();
        let ndof = 3 * node_count;
        let mut is_fixed = vec![false; ndof];
        fixed.iter().for_each(|&f| is_fixed[f] = true);
        let gauss = 1.0 / 3f64.sqrt();
        let mut coo = CooMatrix::new(ndof, ndof);
        let mut mass = vec![0.0f64; node_count];
        let xs = &mesh.xs;
        let zone_cell = |i: usize| 0.5 * (xs[i] + xs[i + 1]).abs() <= ZONE_HALF_M + cell_m;
        let mut zone_cells: Vec<([usize; 8], f64)> = Vec::new();
        for i in 0..nx {
            for j in 0..n {
                for k in 0..n {
                    let nodes = mesh.cell_nodes(i, j, k);
                    let mut ke = nalgebra::SMatrix::<f64, 24, 24>::zeros();
                    let mut volume = 0.0;
                    for g in CORNERS {
                        let (b, det) = mesh.b_at(&nodes, [g[0] * gauss, g[1] * gauss, g[2] * gauss])?;
                        ke += b.transpose() * d * b * det;
                        volume += det;
                    }
                    for &m in &nodes {
                        mass[m] += volume / 8.0;
                    }
                    if zone_cell(i) {
                        zone_cells.push((nodes, volume));
                    }
                    for (a, &na) in nodes.iter().enumerate() {
                        for (b, &nb) in nodes.iter().enumerate() {
                            for r in 0..3 {
                                for c in 0..3 {
                                    let (gr, gc) = (3 * na + r, 3 * nb + c);
                                    if !is_fixed[gr] && !is_fixed[gc] {
                                        coo.push(gr, gc, ke[(3 * a + r, 3 * b + c)]);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        fixed.iter().for_each(|&f| coo.push(f, f, 1.0));
        let k = CscMatrix::from(&coo);
        let chol = CscCholesky::factor(&k).map_err(|e| format!("soft-body stiffness is not positive definite: {e:?}"))?;
        Ok(Self { chol, mass, zone_cells, fixed })
    }
}

/// The rigid motions about the centre of mass, and the inverse of their mass matrix.
struct RigidModes {
    com: [f64; 3],
    g_inv: Matrix6<f64>,
}

impl RigidModes {
    fn of(mesh: &Mesh, mass: &[f64]) -> Result<Self, String> {
        let total: f64 = mass.iter().sum();
        let mut com = [0.0f64; 3];
        for (m, p) in mass.iter().zip(&mesh.pos) {
            (0..3).for_each(|q| com[q] += m * p[q] / total);
        }
        let mut modes = Self { com, g_inv: Matrix6::zeros() };
        let mut g = Matrix6::<f64>::zeros();
        for (node, &m) in mass.iter().enumerate().take(mesh.node_count()) {
            for dof in 0..3 {
                let row = modes.row(mesh, node, dof);
                for a in 0..6 {
                    for b in 0..6 {
                        g[(a, b)] += m * row[a] * row[b];
                    }
                }
            }
        }
        modes.g_inv = g.try_inverse().ok_or("soft-body rigid modes are degenerate")?;
        Ok(modes)
    }

    /// Row `(node, dof)` of the rigid-mode matrix: translation `e_dof` and rotations `e_a × r`.
    fn row(&self, mesh: &Mesh, node: usize, dof: usize) -> [f64; 6] {
        let (pos, com) = (&mesh.pos, self.com);
        let r = [pos[node][0] - com[0], pos[node][1] - com[1], pos[node][2] - com[2]];
        let mut row = [0.0; 6];
        row[dof] = 1.0;
        match dof {
            0 => {
                row[4] = r[2];
                row[5] = -r[1];
            }
            1 => {
                row[3] = -r[2];
                row[5] = r[0];
            }
            _ => {
                row[3] = r[1];
                row[4] = -r[0];
            }
        }
        row
    }
}

/// The candidate contact nodes: the lateral surface of the grasp zone, column by column and
/// ring by ring, with their outward normals and tributary areas.
struct Candidates {
    nodes: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    areas: Vec<f64>,
    mesh_ids: Vec<usize>,
    grid: Vec<usize>,
    ring_angle: Vec<f64>,
    columns: Vec<usize>,
}

impl Candidates {
    fn of(mesh: &Mesh) -> Self {
        let (nx, n, xs, pos) = (mesh.nx, mesh.n, &mesh.xs, &mesh.pos);
        let mut ring: Vec<(usize, usize)> = Vec::new();
        for j in 0..=n {
            for k in 0..=n {
                if j == 0 || j == n || k == 0 || k == n {
                    ring.push((j, k));
                }
            }
        }
        let angle = |(j, k): (usize, usize)| {
            let p = pos[mesh.id(0, j, k)];
            let (a, b) = mesh.semi(xs[0]);
            (p[2] / b).atan2(p[1] / a)
        };
        ring.sort_by(|p, q| angle(*p).total_cmp(&angle(*q)));
        let ring_angle: Vec<f64> = ring.iter().map(|&p| angle(p)).collect();
        let columns: Vec<usize> = (0..=nx).filter(|&i| xs[i].abs() <= ZONE_HALF_M).collect();
        let columns = if columns.len() >= 2 { columns } else { (0..=nx).collect() };
        let dx = mesh.length / nx as f64;
        let mut c = Self { nodes: Vec::new(), normals: Vec::new(), areas: Vec::new(), mesh_ids: Vec::new(), grid: Vec::new(), ring_angle, columns: Vec::new() };
        for &i in &columns {
            let x = xs[i];
            let (a, b) = mesh.semi(x);
            let h = 1e-4;
            let (a1, b1) = mesh.semi(x + h);
            let (a0, b0) = mesh.semi(x - h);
            let (da, db) = ((a1 - a0) / (2.0 * h), (b1 - b0) / (2.0 * h));
            let span = if i == 0 || i == nx { 0.5 * dx } else { dx };
            for (r, &(j, k)) in ring.iter().enumerate() {
                let p = pos[mesh.id(i, j, k)];
                let gy = p[1] / (a * a);
                let gz = p[2] / (b * b);
                let gx = -(p[1] * p[1] * da / (a * a * a) + p[2] * p[2] * db / (b * b * b));
                let norm = (gx * gx + gy * gy + gz * gz).sqrt();
                let prev = pos[mesh.id(i, ring[(r + ring.len() - 1) % ring.len()].0, ring[(r + ring.len() - 1) % ring.len()].1)];
                let next = pos[mesh.id(i, ring[(r + 1) % ring.len()].0, ring[(r + 1) % ring.len()].1)];
                let dist = |q: [f64; 3]| ((q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
                c.grid.push(c.nodes.len());
                c.nodes.push(p);
                c.normals.push([gx / norm, gy / norm, gz / norm]);
                c.areas.push(span * 0.5 * (dist(prev) + dist(next)));
                c.mesh_ids.push(mesh.id(i, j, k));
            }
        }
        c.columns = columns;
        c
    }
}

/// The mesh's displacements under a balanced unit inward load at each candidate (inertia
/// relief), solved together, then made mass-orthogonal to the rigid motions: column `c` is
/// the response to candidate `c`.
fn unit_load_responses(mesh: &Mesh, assembled: &Assembled, modes: &RigidModes, c: &Candidates) -> DMatrix<f64> {
    let node_count = mesh.node_count();
    let (mass, g_inv) = (&assembled.mass, modes.g_inv);
    let nc = c.nodes.len();
    let mut rhs = DMatrix::<f64>::zeros(3 * node_count, nc);
    for ci in 0..nc {
        let node = c.mesh_ids[ci];
        let f = [-c.normals[ci][0], -c.normals[ci][1], -c.normals[ci][2]];
        let mut pt_f = Vector6::<f64>::zeros();
        for (dof, &fd) in f.iter().enumerate() {
            let row = modes.row(mesh, node, dof);
            (0..6).for_each(|a| pt_f[a] += row[a] * fd);
        }
        let q = g_inv * pt_f;
        for m in 0..node_count {
            for dof in 0..3 {
                let row = modes.row(mesh, m, dof);
                let body: f64 = (0..6).map(|a| row[a] * q[a]).sum();
                rhs[(3 * m + dof, ci)] = -mass[m] * body;
            }
        }
        for dof in 0..3 {
            rhs[(3 * node + dof, ci)] += f[dof];
        }
        assembled.fixed.iter().for_each(|&fd| rhs[(fd, ci)] = 0.0);
    }
    let mut u = assembled.chol.solve(&rhs);
    // Mass-orthogonal to the rigid motions.
    for ci in 0..nc {
        let mut pt_mu = Vector6::<f64>::zeros();
        for m in 0..node_count {
            for dof in 0..3 {
                let row = modes.row(mesh, m, dof);
                let v = mass[m] * u[(3 * m + dof, ci)];
                (0..6).for_each(|a| pt_mu[a] += row[a] * v);
            }
        }
        let r = g_inv * pt_mu;
        for m in 0..node_count {
            for dof in 0..3 {
                let row = modes.row(mesh, m, dof);
                u[(3 * m + dof, ci)] -= (0..6).map(|a| row[a] * r[a]).sum::<f64>();
            }
        }
    }
    u
}

fn cache() -> &'static Cache {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(Vec::new()))
}

impl SoftModel {
    /// The model of `base` (the type's scale-1 shape) with `soft`'s Poisson ratio and cell
    /// size, built once per process and shared.
    pub fn shared(base: &FoodShape, soft: &SoftBody) -> Result<Arc<SoftModel>, String> {
        let [l, w, h] = base.extents_m();
        let family = match base {
            FoodShape::Cylinder { .. } => 0,
            FoodShape::Capsule { .. } => 1,
            FoodShape::Ellipsoid { .. } => 2,
        };
        // Lengths to 0.1 µm: a base shape recovered as `shape / s` differs in the last bits.
        let um = |v: f64| (v * 1e7).round() as u64;
        let key = (um(l), um(w), um(h), soft.poisson_ratio.to_bits(), soft.cell_mm.to_bits(), family);
        if let Some((_, m)) = cache().lock().map_err(|_| "soft-body cache poisoned".to_owned())?.iter().find(|(k, _)| *k == key) {
            return Ok(m.clone());
        }
        let model = Arc::new(Self::build(base, soft.poisson_ratio, soft.cell_mm * 1e-3)?);
        let mut c = cache().lock().map_err(|_| "soft-body cache poisoned".to_owned())?;
        if c.len() > 16 {
            c.remove(0);
        }
        c.push((key, model.clone()));
        Ok(model)
    }

    /// Meshes, assembles, factorises and condenses `shape` (see the module docs).
    pub fn build(shape: &FoodShape, nu: f64, cell_m: f64) -> Result<SoftModel, String> {
        let mesh = Mesh::new(shape, cell_m);
        let d = elasticity(nu);
        let assembled = Assembled::of(&mesh, &d)?;
        let modes = RigidModes::of(&mesh, &assembled.mass)?;
        let c = Candidates::of(&mesh);
        let u = unit_load_responses(&mesh, &assembled, &modes, &c);
        let nc = c.nodes.len();
        let mut compliance = vec![0.0f64; nc * nc];
        for i in 0..nc {
            for dd in 0..nc {
                let m = c.mesh_ids[dd];
                compliance[i * nc + dd] = -(0..3).map(|q| c.normals[dd][q] * u[(3 * m + q, i)]).sum::<f64>();
            }
        }
        for i in 0..nc {
            for dd in i + 1..nc {
                let s = 0.5 * (compliance[i * nc + dd] + compliance[dd * nc + i]);
                compliance[i * nc + dd] = s;
                compliance[dd * nc + i] = s;
            }
        }
        let zone = &assembled.zone_cells;
        let cells = zone.len();
        let mut stress = vec![0.0f32; nc * cells * 6];
        for (e, (cnodes, _)) in zone.iter().enumerate() {
            let (b, _) = mesh.b_at(cnodes, [0.0; 3])?;
            let db = d * b;
            for i in 0..nc {
                let ue = nalgebra::SVector::<f64, 24>::from_fn(|r, _| u[(3 * cnodes[r / 3] + r % 3, i)]);
                let s = db * ue;
                for q in 0..6 {
                    stress[(i * cells + e) * 6 + q] = s[q] as f32;
                }
            }
        }
        Ok(SoftModel {
            nodes: c.nodes,
            normals: c.normals,
            areas: c.areas,
            compliance,
            cell_volumes: zone.iter().map(|(_, v)| *v).collect(),
            stress,
            mesh_nodes: mesh.node_count(),
            mesh_cells: mesh.nx * mesh.n * mesh.n,
            columns_x: c.columns.iter().map(|&i| mesh.xs[i]).collect(),
            columns_ab: c.columns.iter().map(|&i| mesh.semi(mesh.xs[i])).collect(),
            ring_angle: c.ring_angle,
            grid: c.grid,
        })
    }

    /// Number of candidate contact nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the zone has no nodes (never, for a built model).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Bilinear weights of the surface nodes around object-frame point `p` (scale 1): up to
    /// four `(candidate, weight)` pairs; none outside the zone.
    fn surface_weights(&self, p: [f64; 3]) -> Option<[(usize, f64); 4]> {
        let xs = &self.columns_x;
        if p[0] < xs[0] || p[0] > xs[xs.len() - 1] {
            return None;
        }
        let ci = xs.partition_point(|&x| x <= p[0]).clamp(1, xs.len() - 1) - 1;
        let tx = ((p[0] - xs[ci]) / (xs[ci + 1] - xs[ci])).clamp(0.0, 1.0);
        let (a0, b0) = self.columns_ab[ci];
        let (a1, b1) = self.columns_ab[ci + 1];
        let (a, b) = (a0 + tx * (a1 - a0), b0 + tx * (b1 - b0));
        let theta = (p[2] / b).atan2(p[1] / a);
        let ra = &self.ring_angle;
        let m = ra.len();
        let hi = ra.partition_point(|&t| t <= theta) % m;
        let lo = (hi + m - 1) % m;
        let span = (ra[hi] - ra[lo]).rem_euclid(std::f64::consts::TAU);
        let tr = if span > 0.0 { ((theta - ra[lo]).rem_euclid(std::f64::consts::TAU) / span).clamp(0.0, 1.0) } else { 0.0 };
        let at = |c: usize, r: usize| self.grid[c * m + r];
        Some([(at(ci, lo), (1.0 - tx) * (1.0 - tr)), (at(ci, hi), (1.0 - tx) * tr), (at(ci + 1, lo), tx * (1.0 - tr)), (at(ci + 1, hi), tx * tr)])
    }
}

/// An object-frame vector (x length, y width, z up) in the rigid body's frame, whose y axis
/// is the object's length and −x its width (how the simulation lays the object in the hand).
fn to_body(v: [f64; 3]) -> Vector {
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
    model: Arc<SoftModel>,
    scale: f64,
    modulus_pa: f64,
    yield_pa: f64,
    bruise_m3: f64,
    /// The deepest indentation a pad is allowed: 30 % of the zone's largest semi-axis, m.
    max_offset_m: f64,
    /// Penetration each pad is allowed into the rigid collider (the indentation), m.
    pub offset_m: [f64; NUM_PADS],
    /// Nodal contact forces of the last solve, N.
    forces: Vec<f64>,
    /// Pad pressing each node (`usize::MAX`: none).
    owner: Vec<usize>,
    /// The mesh's push-back per pad at the last solve, N.
    fem_force: [f64; NUM_PADS],
    /// Stiffness of each pad's active nodes under a uniform extra indentation, N/m.
    pad_stiffness: [f64; NUM_PADS],
    /// Nodal forces summed over this tick's steps, and the steps.
    tick_forces: Vec<f64>,
    tick_steps: u32,
    /// Consecutive ticks each cell has been above yield.
    over_yield: Vec<u8>,
    yielded: Vec<bool>,
    plastic_m3: f64,
    peak_pa: f64,
    // Scratch.
    active: Vec<usize>,
    penetration: Vec<f64>,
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

    fn c(&self, i: usize, j: usize) -> f64 {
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
    fn candidate_set(&mut self, object_pose: &Pose, pads: &[PadContact<'_>]) -> Vec<usize> {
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
    fn active_set(&self, set: &[usize]) -> Option<ActiveSolution> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn lettuce() -> (FoodShape, SoftBody) {
        (
            FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 },
            SoftBody { young_modulus_kpa: 150.0, poisson_ratio: 0.3, yield_stress_kpa: 20.0, bruise_volume_mm3: 500.0, cell_mm: 10.0 },
        )
    }

    fn index_at(m: &SoftModel, y: f64, z: f64) -> usize {
        // The node nearest the section point (y, z) in the middle column.
        (0..m.len())
            .filter(|&i| m.nodes[i][0].abs() < 1e-9)
            .min_by(|&a, &b| {
                let d = |i: usize| (m.nodes[i][1] - y).powi(2) + (m.nodes[i][2] - z).powi(2);
                d(a).total_cmp(&d(b))
            })
            .unwrap()
    }

    #[test]
    fn a_diametral_pinch_flattens_the_section_and_the_sides_bulge() {
        let (shape, soft) = lettuce();
        let m = SoftModel::build(&shape, soft.poisson_ratio, soft.cell_mm * 1e-3).unwrap();
        let n = m.len();
        assert!(m.mesh_cells >= 500 && n > 100, "{} cells, {n} candidates", m.mesh_cells);
        let (left, right) = (index_at(&m, -0.035, 0.0), index_at(&m, 0.035, 0.0));
        let (top, bottom) = (index_at(&m, 0.0, 0.035), index_at(&m, 0.0, -0.035));
        // Equal and opposite pad loads: inward displacement under them, outward at the sides.
        let w = |at: usize| m.compliance[left * n + at] + m.compliance[right * n + at];
        assert!(w(left) > 0.0 && w(right) > 0.0);
        assert!((w(left) - w(right)).abs() < 1e-3 * w(left), "a symmetric pinch is symmetric: {} vs {}", w(left), w(right));
        assert!(w(top) < 0.0 && w(bottom) < 0.0, "the sides bulge out: {} {}", w(top), w(bottom));
        // A unit load's own indentation is the largest of the surface (the compliance is
        // diagonally dominant per row), and the matrix is positive definite.
        assert!((0..n).all(|j| m.compliance[left * n + j] <= m.compliance[left * n + left]));
        assert!(DMatrix::from_fn(n, n, |r, c| m.compliance[r * n + c]).cholesky().is_some());
    }

    #[test]
    fn every_shape_family_meshes_and_condenses() {
        let soft = lettuce().1;
        for shape in [
            FoodShape::Capsule { radius_m: 0.025, length_m: 0.235 },
            FoodShape::Ellipsoid { length_m: 0.095, width_m: 0.08, height_m: 0.07 },
            FoodShape::Cylinder { radius_m: 0.04, length_m: 0.095 },
        ] {
            let m = SoftModel::build(&shape, soft.poisson_ratio, soft.cell_mm * 1e-3).unwrap_or_else(|e| panic!("{shape:?}: {e}"));
            let n = m.len();
            assert!(n > 50, "{shape:?}: {n} candidate nodes");
            assert!((0..n).all(|i| m.compliance[i * n + i] > 0.0 && m.areas[i] > 0.0), "{shape:?}");
            // The zone's nodes lie on the shape's surface.
            for p in &m.nodes {
                let (w, h) = shape.section_at(p[0]);
                let r = (2.0 * p[1] / w).powi(2) + (2.0 * p[2] / h).powi(2);
                assert!((r - 1.0).abs() < 1e-6, "{shape:?}: node {p:?} off the surface ({r})");
            }
        }
    }

    #[test]
    fn a_deeper_press_widens_the_contact_stiffens_and_yields_tissue() {
        use rapier3d::parry::shape::Cuboid;
        let (shape, soft) = lettuce();
        let mut results = Vec::new();
        for depth_mm in [0.5, 2.0, 5.0, 10.0] {
            let mut food = SoftFood::new(&shape, &soft, 1.0).unwrap();
            // A flat pad 20 mm along the axis and 44 mm tall pressed into the object's −y
            // side (body +x); the object frame sits at the origin.
            let pad = Cuboid::new(Vector::new(0.005, 0.010, 0.022));
            let pose = Pose::from_translation(Vector::new((0.035 + 0.005 - depth_mm * 1e-3) as f32, 0.0, 0.0));
            let contact = PadContact { index: 1, shape: &pad, pose, bound_m: 0.026 };
            for _ in 0..3 {
                food.solve(&Pose::IDENTITY, std::slice::from_ref(&contact));
                food.account_damage();
            }
            let loaded = food.forces.iter().filter(|&&f| f > 0.0).count();
            results.push((depth_mm, food.fem_force_n(1), loaded, food.plastic_volume_mm3(), food.peak_pressure_kpa()));
        }
        for pair in results.windows(2) {
            let ((d0, f0, n0, p0, _), (d1, f1, n1, p1, _)) = (pair[0], pair[1]);
            assert!(f1 > f0 * d1 / d0 * 0.9, "force grows at least with the depth: {pair:?}");
            assert!(n1 >= n0 && p1 >= p0, "{pair:?}");
        }
        assert!(results[3].2 > results[0].2, "the patch widens: {results:?}");
        assert_eq!(results[0].3, 0.0, "a light touch does not bruise: {results:?}");
        assert!(results[3].3 > soft.bruise_volume_mm3, "a 10 mm dent bruises: {results:?}");
    }
}
