//! Reward terms that more than one locomotion task uses (DiffRL's `envs/hopper.py`, `cheetah.py`,
//! `ant.py`, `humanoid.py`), each with its derivative: the clipped height bonus (Hopper, Humanoid),
//! the action cost (all four) and the action clip (all four).

use crate::scalar::{c, re, Real};

/// The clipped height term of Hopper and Humanoid (`calculateReward`): with d = clip(h − offset, −1,
/// cap), the term is −200·d² below the offset and slope·d above it (dimensionless reward units
/// per control step; h in metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClippedHeight {
    /// The height (m) at which the term is zero: Hopper −0.45 + 0.15 = −0.3 (of the root slide
    /// z), Humanoid 0.74 + 0.1 = 0.84.
    pub offset: f64,
    /// Upper clip of d (m): Hopper 0.3, Humanoid 0.1.
    pub cap: f64,
    /// Reward per metre above the offset: Hopper 1, Humanoid 10.
    pub slope: f64,
}

/// The penalty coefficient below the offset, per m².
const BELOW_PENALTY: f64 = 200.0;

impl ClippedHeight {
    /// d = clip(h − offset, −1, cap) and ∂d/∂h (0 where the clip is active).
    fn clipped<T: Real>(&self, h: T) -> (T, f64) {
        let d = h - c::<T>(self.offset);
        if re(d) < -1.0 {
            (c(-1.0), 0.0)
        } else if re(d) > self.cap {
            (c(self.cap), 0.0)
        } else {
            (d, 1.0)
        }
    }

    /// Which smooth piece of the term the height h (m) lies in: −2 below the lower clip
    /// (d < −1), −1 on the penalty (−1 ≤ d < 0), 0 on the slope (0 ≤ d ≤ cap), 1 above the cap.
    /// The term is not differentiable where the piece changes.
    pub fn piece(&self, h: f64) -> i8 {
        let d = h - self.offset;
        if d < -1.0 {
            -2
        } else if d > self.cap {
            1
        } else if d < 0.0 {
            -1
        } else {
            0
        }
    }

    /// The term: −200·d² for d < 0, slope·d otherwise.
    pub fn value<T: Real>(&self, h: T) -> T {
        let (d, _) = self.clipped(h);
        if re(d) < 0.0 {
            -c::<T>(BELOW_PENALTY) * d * d
        } else {
            c::<T>(self.slope) * d
        }
    }

    /// ∂(term)/∂h.
    pub fn derivative(&self, h: f64) -> f64 {
        let (d, dd) = self.clipped(h);
        if d < 0.0 {
            -2.0 * BELOW_PENALTY * d * dd
        } else {
            self.slope * dd
        }
    }
}

/// The action cost −k·‖a‖² (k per unit action squared; Hopper and Cheetah 0.1, Humanoid 0.002,
/// Ant 0), of the clipped action the step applied.
pub fn action_cost<T: Real>(coefficient: f64, action: &[T]) -> T {
    let mut s = T::zero();
    for &a in action {
        s += a * a;
    }
    -c::<T>(coefficient) * s
}

/// Adds r̄·∂(−k‖a‖²)/∂a = −2k·r̄·a to `action_bar`.
pub fn action_cost_vjp(coefficient: f64, action: &[f64], reward_bar: f64, action_bar: &mut [f64]) {
    for (b, a) in action_bar.iter_mut().zip(action) {
        *b -= 2.0 * coefficient * reward_bar * a;
    }
}

pub use crate::envs::action::clip_unit;
