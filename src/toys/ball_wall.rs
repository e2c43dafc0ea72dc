//! A ball thrown at a wall (Suh et al. 2022, §3; alpha_gradient `examples/ball_with_wall`).

use super::Objective;
use crate::scalar::{c, re, Real};

/// A ball launched at angle θ with speed v₀ toward a wall of height h at distance d.
///
/// Landing distance x_t = 2v₀² sin θ cos θ / g. If x_t ≤ d the ball lands short of the wall;
/// otherwise, if its height at the wall, y = d tan θ − g d²/(2v₀² cos²θ), is ≤ h it is blocked
/// and x_final = d; else it clears and x_final = x_t. The cost f(θ) = −x_final² (maximise the
/// squared distance) jumps where the ball first clears the wall and is flat while it is
/// blocked. Units: metres, seconds, radians.
#[derive(Debug, Clone, Copy)]
pub struct BallWall {
    /// v₀ = 1 m/s.
    pub speed: f64,
    /// g = 9.81 m/s².
    pub gravity: f64,
    /// d = 0.06 m.
    pub wall_distance: f64,
    /// h = 0.02 m.
    pub wall_height: f64,
}

impl Default for BallWall {
    /// Suh's constants: v₀ = 1, g = 9.81, d = 0.06, h = 0.02.
    fn default() -> Self {
        BallWall { speed: 1.0, gravity: 9.81, wall_distance: 0.06, wall_height: 0.02 }
    }
}

impl BallWall {
    /// Whether the ball is blocked by the wall at angle θ (then x_final = d, a flat piece).
    pub fn is_blocked(&self, theta: f64) -> bool {
        let (d, v2) = (self.wall_distance, self.speed * self.speed);
        let x_t = 2.0 * v2 * theta.sin() * theta.cos() / self.gravity;
        let height = d * theta.tan() - self.gravity * d * d / (2.0 * v2 * theta.cos().powi(2));
        x_t > d && height <= self.wall_height
    }
}

impl Objective for BallWall {
    fn dim(&self) -> usize {
        1
    }
    fn value<T: Real>(&self, x: &[T]) -> T {
        let theta = x[0];
        let x_final = if self.is_blocked(re(theta)) {
            c::<T>(self.wall_distance)
        } else {
            c::<T>(2.0 * self.speed * self.speed / self.gravity) * theta.sin() * theta.cos()
        };
        -(x_final * x_final)
    }
    /// f′ = −2 x_t · 2v₀² cos 2θ / g off the wall, 0 while blocked.
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let theta = x[0];
        if self.is_blocked(theta) {
            return vec![0.0];
        }
        let k = 2.0 * self.speed * self.speed / self.gravity;
        let x_t = k * theta.sin() * theta.cos();
        vec![-2.0 * x_t * k * (2.0 * theta).cos()]
    }
}
