//! Toy problems for the gradient estimators, after Suh et al. (2022) and its repository
//! `hjsuh94/alpha_gradient` (constants from its `examples/`). They are plain functions of a
//! parameter vector (or short rollouts), not batched tasks ([`crate::envs::Task`]), so they live
//! here rather than under `envs/`. They double as user examples of [`crate::estimators`].
//!
//! | problem | smooth? | what it shows |
//! |---|---|---|
//! | [`Heaviside`] | discontinuous | FoBG ≡ 0 is biased; ZoBG recovers the Gaussian density |
//! | [`SoftHeaviside`] | Lipschitz, stiff | FoBG's empirical bias at small N |
//! | [`BallWall`] | discontinuous | FoBG descent stalls (θ ≈ 0.50), ZoBG/AoBG reach ≈ 0.83 |
//! | [`Pushing`] | stiff contact | FoBG good at k = 10, high-variance at k = 1000 |
//! | [`Quadratic`], [`Sine`] | smooth | E\[ZoBG\] = E\[FoBG\] = ∇F, σ̂₁² < σ̂₀² |
//! | [`LinearQuadratic`] | smooth rollout | the policy form of the ZoBG with a linear policy |
//!
//! Each toy is an [`Objective`]: a value generic over [`Real`] and its hand-written gradient
//! (zero where the value is piecewise constant), checked against the oracles through
//! [`AsFunction`] wherever it is differentiable.

mod ball_wall;
pub mod check;
mod closed_form;
mod gradient_samples;
mod heaviside;
mod lqr;
mod pushing;

pub use ball_wall::BallWall;
pub use closed_form::{Quadratic, Sine};
pub use gradient_samples::{first_order_samples, zeroth_order_samples};
pub use heaviside::{Heaviside, SoftHeaviside};
pub use lqr::{LinearQuadratic, LqrFunction, LqrGradient};
pub use pushing::Pushing;

use nalgebra::RealField;
use shac_oracles::GenericFunction;

use crate::scalar::Real;

/// A cost f: ℝᵈ → ℝ to be smoothed, F(θ) = E_w f(θ + w), w ~ N(0, σ²I), and minimised.
pub trait Objective {
    /// d.
    fn dim(&self) -> usize;
    /// f(x), generic so that dual numbers run the same code.
    fn value<T: Real>(&self, x: &[T]) -> T;
    /// ∇f(x), hand-written: what a differentiable simulator returns (0 on flat pieces).
    fn gradient(&self, x: &[f64]) -> Vec<f64>;
}

/// An [`Objective`] seen by the oracles: x ↦ [f(x)], with VJP ȳ·∇f(x) ([`AsFunction::vjp`]).
pub struct AsFunction<'a, P>(pub &'a P);

impl<P: Objective> AsFunction<'_, P> {
    /// Jᵀȳ = ȳ₀·∇f(x).
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        self.0.gradient(x).into_iter().map(|g| g * ybar[0]).collect()
    }
}

impl<P: Objective> GenericFunction for AsFunction<'_, P> {
    fn input_dim(&self) -> usize {
        self.0.dim()
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![self.0.value(x)]
    }
}

/// The contact margin ([`Pushing::contact_margin`]) required for a finite-difference check: the
/// difference step (≈ 2.4·10⁻⁵ in u) moves the positions by at most T·h²/m·δu ≈ 10⁻⁶ over
/// T = 400 steps, a tenth of this.
pub const CONTACT_MARGIN: f64 = 1e-5;
