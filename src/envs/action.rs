//! The action clip every environment applies before actuation (DiffRL's `envs/*.py`, first line
//! of every `step`: `torch.clip(actions, -1., 1.)`): one home for it, shared by all tasks.

use crate::scalar::{c, re, Real};

/// clip(a, −1, 1) and its derivative d clip/da (1 inside, 0 where the clip is active). Branches
/// on the real part, so f64 and dual numbers take the same branch. Dimensionless.
pub fn clip_unit<T: Real>(a: T) -> (T, f64) {
    if re(a) > 1.0 {
        (c(1.0), 0.0)
    } else if re(a) < -1.0 {
        (c(-1.0), 0.0)
    } else {
        (a, 1.0)
    }
}
