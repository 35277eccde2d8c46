//! The condensed finite-element model of a food shape: the hexahedral mesh, the assembled
//! stiffness, the rigid modes it is free in, and the unit-load responses of the grasp zone's
//! surface nodes (built once per shape and cached).

use super::*;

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
    pub(crate) columns_x: Vec<f64>,
    /// Semi-axes (y, z) of the section at each column, m.
    pub(crate) columns_ab: Vec<(f64, f64)>,
    /// Angle of each ring position in the section (increasing, in (−π, π]).
    pub(crate) ring_angle: Vec<f64>,
    /// Candidate index of (column, ring position).
    pub(crate) grid: Vec<usize>,
}

pub(crate) type CacheKey = (u64, u64, u64, u64, u64, u8);
pub(crate) type Cache = Mutex<Vec<(CacheKey, Arc<SoftModel>)>>;
/// An active set, its forces and the factor of its compliance block.
pub(crate) type ActiveSolution = (Vec<usize>, DVector<f64>, nalgebra::Cholesky<f64, nalgebra::Dyn>);

/// Corners of the trilinear cell in natural coordinates, in the cell's node order.
pub(crate) const CORNERS: [[f64; 3]; 8] =
    [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., 1., 1.], [-1., 1., 1.]];

/// The structured hexahedral mesh of a shape: `nx × n × n` cells, cross-sections mapped from
/// the square onto the (blunted) elliptical section.
pub(crate) struct Mesh<'a> {
    pub(crate) shape: &'a FoodShape,
    pub(crate) length: f64,
    pub(crate) a_max: f64,
    pub(crate) b_max: f64,
    /// The requested cell size, m.
    pub(crate) cell_m: f64,
    pub(crate) nx: usize,
    pub(crate) n: usize,
    /// x of each node column, m.
    pub(crate) xs: Vec<f64>,
    /// Node positions, object frame, m.
    pub(crate) pos: Vec<[f64; 3]>,
}

impl<'a> Mesh<'a> {
    pub(crate) fn new(shape: &'a FoodShape, cell_m: f64) -> Self {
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

    pub(crate) fn node_count(&self) -> usize {
        (self.nx + 1) * (self.n + 1) * (self.n + 1)
    }

    /// The node of column `i`, grid position `(j, k)`.
    pub(crate) fn id(&self, i: usize, j: usize, k: usize) -> usize {
        (i * (self.n + 1) + j) * (self.n + 1) + k
    }

    /// Semi-axes of the section at `x`, the ends blunted at 35 % of the widest section.
    pub(crate) fn semi(&self, x: f64) -> (f64, f64) {
        let (w, h) = self.shape.section_at(x.clamp(-0.5 * self.length, 0.5 * self.length));
        ((0.5 * w).max(0.35 * self.a_max), (0.5 * h).max(0.35 * self.b_max))
    }

    /// The eight nodes of cell `(i, j, k)`, in [`CORNERS`] order.
    pub(crate) fn cell_nodes(&self, i: usize, j: usize, k: usize) -> [usize; 8] {
        let id = |i, j, k| self.id(i, j, k);
        [id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k), id(i, j, k + 1), id(i + 1, j, k + 1), id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1)]
    }

    /// Strain-displacement matrix and Jacobian determinant of a cell at natural point `g`.
    pub(crate) fn b_at(&self, nodes: &[usize; 8], g: [f64; 3]) -> Result<(nalgebra::SMatrix<f64, 6, 24>, f64), String> {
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
pub(crate) fn elasticity(nu: f64) -> Matrix6<f64> {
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
pub(crate) struct Assembled {
    pub(crate) chol: CscCholesky<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) zone_cells: Vec<([usize; 8], f64)>,
    pub(crate) fixed: [usize; 6],
}

impl Assembled {
    pub(crate) fn of(mesh: &Mesh, d: &Matrix6<f64>) -> Result<Self, String> {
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
pub(crate) struct RigidModes {
    pub(crate) com: [f64; 3],
    pub(crate) g_inv: Matrix6<f64>,
}

impl RigidModes {
    pub(crate) fn of(mesh: &Mesh, mass: &[f64]) -> Result<Self, String> {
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
    pub(crate) fn row(&self, mesh: &Mesh, node: usize, dof: usize) -> [f64; 6] {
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
pub(crate) struct Candidates {
    pub(crate) nodes: Vec<[f64; 3]>,
    pub(crate) normals: Vec<[f64; 3]>,
    pub(crate) areas: Vec<f64>,
    pub(crate) mesh_ids: Vec<usize>,
    pub(crate) grid: Vec<usize>,
    pub(crate) ring_angle: Vec<f64>,
    pub(crate) columns: Vec<usize>,
}

impl Candidates {
    pub(crate) fn of(mesh: &Mesh) -> Self {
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
pub(crate) fn unit_load_responses(mesh: &Mesh, assembled: &Assembled, modes: &RigidModes, c: &Candidates) -> DMatrix<f64> {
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

pub(crate) fn cache() -> &'static Cache {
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
    pub(crate) fn surface_weights(&self, p: [f64; 3]) -> Option<[(usize, f64); 4]> {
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
