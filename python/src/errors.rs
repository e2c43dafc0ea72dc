//! The exceptions of `shac` and how Rust errors become them.
//!
//! `ShacError` is the base of the package's own errors; `ModelError` (a model file that does not
//! load or a model state it cannot take), `SimulationError` (a step or dynamics failure) and
//! `TrainingError` (a run that stopped) derive from it. Bad arguments (shapes, NaN, unknown
//! names, bad config values) are `ValueError`; a missing file is `FileNotFoundError`. Each
//! carries the Rust message, which names the file, field or key and the reason.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;

create_exception!(_core, ShacError, PyException, "Base class of the errors raised by shac's Rust core.");
create_exception!(_core, ModelError, ShacError, "A model file that does not load, or a state that does not fit the model.");
create_exception!(_core, SimulationError, ShacError, "The dynamics failed (e.g. a mass matrix that is not positive definite).");
create_exception!(_core, TrainingError, ShacError, "A training run stopped (NaN or exploding gradients, bad checkpoint, I/O).");

/// Adds the exception types to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ShacError", py.get_type::<ShacError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("TrainingError", py.get_type::<TrainingError>())?;
    Ok(())
}

/// A `ValueError` with `msg`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A `FileNotFoundError` with `msg`.
pub fn file_not_found(msg: impl Into<String>) -> PyErr {
    PyFileNotFoundError::new_err(msg.into())
}

/// A `ModelError` with `msg`.
pub fn model_error(msg: impl Into<String>) -> PyErr {
    ModelError::new_err(msg.into())
}
