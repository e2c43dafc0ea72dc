//! `shac._core`: the Rust side of the Python package `shac`.
//!
//! - [`env`]: a batched task behind one object type whatever the task's Rust type
//!   (`shac.make`), with the differentiable pure step and its VJP (`shac.torch.step`).
//! - [`kinks`]: where a step is not smooth, so that tests keep finite differences off the kinks.
//! - [`model`]: an MJCF model's mass matrix, bias forces and accelerations in MuJoCo's
//!   coordinates (`shac.Model`).
//! - [`train`]: the trainer with the command line's behaviour (`shac.train`).
//! - [`errors`]: the exception types and the mapping of Rust errors onto them.
//!
//! Every long call releases the GIL; the batched calls run on rayon's thread pool and give the
//! same bits whatever its size (each environment's result depends on its own inputs only).

use pyo3::prelude::*;

mod arrays;
mod env;
mod errors;
mod kinks;
mod model;
mod train;

/// The module `shac._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<env::Env>()?;
    m.add_class::<model::Model>()?;
    m.add_function(wrap_pyfunction!(env::tasks, m)?)?;
    m.add_function(wrap_pyfunction!(env::make, m)?)?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    Ok(())
}

/// The size of the thread pool the batched calls run on (rayon's global pool; set it with the
/// environment variable `RAYON_NUM_THREADS` before the first call). Results do not depend on it.
#[pyfunction]
fn num_threads() -> usize {
    rayon::current_num_threads()
}
