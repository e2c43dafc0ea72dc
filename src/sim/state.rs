//! The mutable simulation state (MuJoCo's `qpos`/`qvel`): generalised coordinates q and
//! velocities q̇, laid out by [`Joint::q_start`](super::model::Joint) and `v_start`.
//!
//! Per joint (see `sim::kinematics` for the frames):
//! - free: q = (p (3), quaternion w x y z (4)), q̇ = (ω, v) (6);
//! - ball: q = quaternion w x y z (4), q̇ = ω (3);
//! - revolute / prismatic: one angle (rad) or displacement (m) and its rate;
//! - fixed: nothing.

use super::model::Model;
use crate::scalar::Lane;

/// q and q̇ of one system. Quaternions in q should be unit (the integrator renormalises);
/// kinematics normalises them before use, so any nonzero quaternion is a valid input.
#[derive(Debug, PartialEq)]
pub struct State<T: Lane> {
    /// Generalised coordinates q (length `Model::nq`).
    pub q: Vec<T>,
    /// Generalised velocities q̇ (length `Model::nv`).
    pub qd: Vec<T>,
}

/// `clone_from` reuses the vectors (the tapes refill their states in place).
impl<T: Lane> Clone for State<T> {
    fn clone(&self) -> Self {
        State { q: self.q.clone(), qd: self.qd.clone() }
    }
    fn clone_from(&mut self, source: &Self) {
        self.q.clone_from(&source.q);
        self.qd.clone_from(&source.qd);
    }
}

impl State<f64> {
    /// The reference state: q = `Model::qpos0`, q̇ = 0.
    pub fn from_model(model: &Model) -> Self {
        State { q: model.qpos0.clone(), qd: vec![0.0; model.nv] }
    }
}

impl<T: Lane> State<T> {
    /// Checks the lengths of q and q̇ against the model.
    pub fn check(&self, model: &Model) -> Result<(), StateError> {
        check_len("q", model.nq, self.q.len())?;
        check_len("qd", model.nv, self.qd.len())
    }
}

/// A state or force vector that does not fit the model.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StateError {
    /// A vector has the wrong length.
    #[error("{what} has {found} entries, but the model needs {expected}")]
    WrongLength {
        /// Which vector (q, qd, tau, …).
        what: &'static str,
        /// The model's size.
        expected: usize,
        /// The vector's length.
        found: usize,
    },
}

/// `Ok` if `found == expected`, else [`StateError::WrongLength`] naming `what`.
pub fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), StateError> {
    if expected == found {
        Ok(())
    } else {
        Err(StateError::WrongLength { what, expected, found })
    }
}
