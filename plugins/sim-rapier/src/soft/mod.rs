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

mod contact;
mod model;

pub use contact::{PadContact, SoftFood};
pub use model::SoftModel;
use model::*;

/// Half-length of the grasp zone (candidate contact nodes) at scale 1, m: the pinch closes on
/// the object's middle, and the pads are 20 mm wide.
const ZONE_HALF_M: f64 = 0.045;
/// Nodes this close outside a pad join the contact problem (they may bulge into it), m.
const NEAR_M: f32 = 0.002;
/// Ticks in a row a cell's stress must pass yield to count as yielded (0.1 s at 30 Hz).
pub const YIELD_TICKS: usize = 3;
/// Relaxation of the offset update.
const RELAX: f64 = 0.5;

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
