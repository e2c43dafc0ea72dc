//! `shac.Model.from_mjcf(path)`: a model's mass matrix, bias forces and accelerations in
//! MuJoCo's coordinates, exactly as `shac probe dynamics` gives them
//! ([`shac::sim::probe_dynamics::dynamics_at`]).

use std::path::PathBuf;

use numpy::PyArray2;
use pyo3::prelude::*;
use shac::sim::mjcf::{load_file, MjcfErrorKind};
use shac::sim::probe_dynamics::{dynamics_at, DynamicsAnswer, DynamicsProbeError, MujocoState};

use crate::arrays::{to_matrix, to_vector, vector};
use crate::errors::{file_not_found, model_error, value_error, SimulationError};

/// A model loaded from an MJCF file.
#[pyclass(module = "shac._core")]
pub struct Model {
    model: shac::sim::model::Model,
    path: String,
}

impl Model {
    fn answer(&self, py: Python<'_>, qpos: &Bound<'_, PyAny>, qvel: Option<&Bound<'_, PyAny>>) -> PyResult<DynamicsAnswer> {
        let qpos = vector(qpos, "qpos", self.model.nq)?;
        let qvel = match qvel {
            Some(v) => vector(v, "qvel", self.model.nv)?,
            None => vec![0.0; self.model.nv],
        };
        let state = MujocoState { qpos, qvel };
        let m = &self.model;
        py.detach(|| dynamics_at(m, &state, "the state")).map_err(|e| match e {
            DynamicsProbeError::StateShape { .. } | DynamicsProbeError::BadQuaternion { .. } => value_error(e.to_string()),
            other => SimulationError::new_err(other.to_string()),
        })
    }
}

#[pymethods]
impl Model {
    /// Loads an MJCF file (the supported subset, see the crate's docs); errors name the file,
    /// line and reason.
    #[staticmethod]
    fn from_mjcf(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let name = path.display().to_string();
        if !path.is_file() {
            return Err(file_not_found(format!("{name}: no such file")));
        }
        let model = py.detach(|| load_file(&path)).map_err(|e| match e.kind {
            MjcfErrorKind::Io(_) => file_not_found(e.to_string()),
            _ => model_error(e.to_string()),
        })?;
        Ok(Model { model, path: name })
    }

    /// Number of position coordinates (MuJoCo's nq).
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq
    }
    /// Number of degrees of freedom (MuJoCo's nv).
    #[getter]
    fn nv(&self) -> usize {
        self.model.nv
    }
    /// The model's reference configuration (MuJoCo's qpos0).
    #[getter]
    fn qpos0<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        to_vector(py, self.model.qpos0.clone())
    }

    /// H(q) with armature, [nv, nv], in MuJoCo's coordinates (as `mj_fullM`).
    fn mass_matrix<'py>(&self, py: Python<'py>, qpos: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = self.answer(py, qpos, None)?;
        let nv = self.model.nv;
        to_matrix(py, a.mass_matrix.concat(), nv, nv)
    }

    /// c(q, q̇) = Coriolis + centrifugal + gravity, [nv], in MuJoCo's coordinates (as
    /// `qfrc_bias`).
    fn bias_forces<'py>(&self, py: Python<'py>, qpos: &Bound<'py, PyAny>, qvel: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        Ok(to_vector(py, self.answer(py, qpos, Some(qvel))?.bias_forces))
    }

    /// q̈ = H⁻¹(τ_passive − c), [nv], with the joints' passive forces (springs, damping), no
    /// actuation and no contact (as MuJoCo's `qacc` with zero controls and contacts disabled).
    fn qacc<'py>(&self, py: Python<'py>, qpos: &Bound<'py, PyAny>, qvel: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        Ok(to_vector(py, self.answer(py, qpos, Some(qvel))?.qacc))
    }

    fn __repr__(&self) -> String {
        format!("shac.Model({:?}, nq={}, nv={})", self.path, self.model.nq, self.model.nv)
    }
}
