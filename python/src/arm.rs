//! `liftcell.arm.Arm`: an arm's chain from its URDF, its forward and inverse kinematics.

use liftcell_core::arm::ArmModel;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// An arm read from a URDF: the chain from its root to `tool_link`.
#[pyclass(name = "Arm", module = "liftcell._liftcell", frozen)]
pub struct PyArm {
    model: ArmModel,
}

/// A pose as `(x, y, z, qx, qy, qz, qw)` (m, unit quaternion).
fn pose_tuple(p: &Isometry3<f64>) -> (f64, f64, f64, f64, f64, f64, f64) {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    (t.x, t.y, t.z, q.x, q.y, q.z, q.w)
}

impl PyArm {
    fn angles(&self, q: Vec<f64>, what: &str) -> PyResult<Vec<f64>> {
        if q.len() != self.model.dof() {
            return Err(PyValueError::new_err(format!("{what}: {} angles for an arm of {} joints", q.len(), self.model.dof())));
        }
        if let Some(i) = q.iter().position(|a| !a.is_finite()) {
            return Err(PyValueError::new_err(format!("{what}[{i}] is not finite")));
        }
        Ok(q)
    }
}

#[pymethods]
impl PyArm {
    #[new]
    #[pyo3(signature = (urdf, tool_link = "tool0"))]
    fn new(urdf: &str, tool_link: &str) -> PyResult<Self> {
        let path = std::path::Path::new(urdf);
        if !path.is_file() {
            return Err(PyOSError::new_err(format!("{urdf}: no such file")));
        }
        ArmModel::from_urdf(path, tool_link).map(|model| Self { model }).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The joints' names, base outward.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The tool link's pose at joint angles `q` (rad) as `(x, y, z, qx, qy, qz, qw)`.
    fn forward(&self, q: Vec<f64>) -> PyResult<(f64, f64, f64, f64, f64, f64, f64)> {
        let q = self.angles(q, "q")?;
        Ok(pose_tuple(&self.model.tool_pose(&q)))
    }

    /// Joint angles that put the tool at `pose` (`(x, y, z, qx, qy, qz, qw)`), from `seed`.
    fn inverse(&self, pose: (f64, f64, f64, f64, f64, f64, f64), seed: Vec<f64>) -> PyResult<Vec<f64>> {
        let seed = self.angles(seed, "seed")?;
        let (x, y, z, qx, qy, qz, qw) = pose;
        let q = Quaternion::new(qw, qx, qy, qz);
        if !(q.norm().is_finite() && q.norm() > 1e-9) {
            return Err(PyValueError::new_err("pose: the quaternion must be finite and non-zero"));
        }
        let target = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_quaternion(q));
        self.model.inverse(&target, &seed).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}
