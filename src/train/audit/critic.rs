//! The critic part of the audit: one minibatch of the critic fit, its MSE loss as a
//! [`GenericFunction`] of the critic's parameters, and the gradient the fit computes for it.
//!
//! The gradient is checked on `f64` against the oracles. A fit in `f32` computes the same
//! gradient with the same code in single precision; that one is held to the `f64` gradient
//! within [`F32_GRADIENT_TOL`], or within [`F32_FLOOR_FACTOR`] times the minibatch's `f32`
//! rounding floor where the critic's conditioning makes rounding larger.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shac_oracles::check::{standard_normal_vec, DotOptions};
use shac_oracles::GenericFunction;

use rand::SeedableRng;

use super::{check_direction, DirectionCheck, FLOOR_PERTURBATIONS};
use crate::nn::Critic;
use crate::scalar::c;
use crate::train::critic_fit::{minibatch_gradient_at, minibatch_rows, CriticPrecision};

/// The relative distance ‖g₃₂ − g₆₄‖₂ / ‖g₆₄‖₂ the audit accepts outright between a minibatch
/// gradient computed in `f32` and the same in `f64`: 2¹⁰ units of `f32` rounding
/// (u = 2⁻²⁴, so 6.1·10⁻⁵). On random critics of widths 4–256 the distance has a median of
/// 3.0·10⁻⁷ and stayed below 1.7·10⁻⁶ (`proptests/train.rs`); in training it grows with the
/// critic's conditioning (a median of 1.2·10⁻⁶ over 235 audits of Ant and Hopper, and up to
/// 8.9·10⁻⁵). Beyond it, the distance is held to the minibatch's `f32` rounding floor
/// ([`CriticMinibatch::precision_floor`]) times [`F32_FLOOR_FACTOR`]. A wrong term is O(1).
pub const F32_GRADIENT_TOL: f64 = 1024.0 * f32::EPSILON as f64 / 2.0;

/// How many rounding floors the `f32` gradient may lie from the `f64` one: 64, the hidden width
/// of Ant's and Hopper's critics, whose audits needed the rule, taken as the reductions' length
/// (an `f32` pass rounds every partial sum where the floor perturbs only the parameters). The
/// muscle humanoid's 256-wide critic stayed below 7.9·10⁻⁷ without it. Measured: 2.6 floors on the largest
/// distance seen in training (8.9·10⁻⁵ against a floor of 3.4·10⁻⁵, Ant, epoch 650). A critic
/// with a LayerNorm over two features can exceed it (up to 10³ floors measured on random ones:
/// its rounding is in the activations' cancellation, which the floor does not perturb); such a
/// critic should fit in `f64`.
pub const F32_FLOOR_FACTOR: f64 = 64.0;

/// The outcome of [`CriticMinibatch::precision_check`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrecisionCheck {
    /// ‖g₃₂ − g₆₄‖₂ / ‖g₆₄‖₂.
    pub gap: f64,
    /// The `f32` rounding floor, where measured (0 otherwise).
    pub floor: f64,
    /// Whether gap ≤ [`F32_GRADIENT_TOL`] + [`F32_FLOOR_FACTOR`] × floor.
    pub passed: bool,
}

/// ℓ(φ) = (1/B) Σ_b (V_φ(o_b) − y_b)² on one minibatch, the gradient the fit computed for it,
/// and the direction it is checked along.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticMinibatch {
    /// The critic (its parameters are the input point φ).
    pub critic: Critic,
    /// The minibatch's inputs norm(o), B rows.
    pub inputs: Vec<f64>,
    /// Its TD(λ) targets y.
    pub targets: Vec<f64>,
    /// ∂ℓ/∂φ as [`crate::train::critic_fit::minibatch_gradient`] computes it on `f64`.
    pub gradient: Vec<f64>,
    /// The direction u.
    pub direction: Vec<f64>,
    /// The fit's precision.
    #[serde(default)]
    pub precision: CriticPrecision,
    /// With an `f32` fit, ∂ℓ/∂φ as the fit computes it (rounded to `f32` and back); empty on
    /// `f64`, where it is `gradient`.
    #[serde(default)]
    pub fit_gradient: Vec<f64>,
}

impl CriticMinibatch {
    /// The fit's first minibatch of the dataset (`inputs`, `targets`, time-major) at the
    /// critic's current parameters, with a direction drawn from `rng`.
    pub fn first_of_fit(critic: &Critic, inputs: &[f64], targets: &[f64], num_batch: usize, precision: CriticPrecision, rng: &mut ChaCha8Rng) -> Self {
        let od = critic.obs_dim();
        let rows = minibatch_rows(targets.len(), num_batch, 0);
        let (inputs, targets) = (inputs[rows.start * od..rows.end * od].to_vec(), targets[rows].to_vec());
        let gradient = minibatch_gradient_at(critic, &inputs, &targets, CriticPrecision::F64);
        let fit_gradient = match precision {
            CriticPrecision::F64 => Vec::new(),
            CriticPrecision::F32 => minibatch_gradient_at(critic, &inputs, &targets, precision),
        };
        let direction = standard_normal_vec(rng, critic.num_params());
        CriticMinibatch { critic: critic.clone(), inputs, targets, gradient, direction, precision, fit_gradient }
    }

    /// Checks the gradient along the direction; `Err` when it disagrees with dual numbers.
    pub fn check(&self, opts: &DotOptions) -> Result<DirectionCheck, DirectionCheck> {
        check_direction(self, &self.gradient, self.critic.params(), &self.direction, opts)
    }

    /// ‖g_fit − g₆₄‖₂ / ‖g₆₄‖₂, the fit's gradient against the checked `f64` one (0 for an
    /// `f64` fit, and for a zero gradient computed as zero).
    pub fn precision_gap(&self) -> f64 {
        if self.fit_gradient.is_empty() {
            return 0.0;
        }
        let gap = norm(self.fit_gradient.iter().zip(&self.gradient).map(|(a, b)| a - b));
        let scale = norm(self.gradient.iter().copied());
        if gap == 0.0 { 0.0 } else { gap / scale }
    }

    /// The `f32` rounding floor of this minibatch's gradient: max over m of
    /// ‖g₆₄(φ ⊙ (1 + u ξ_m)) − g₆₄(φ)‖₂ / ‖g₆₄(φ)‖₂, u = 2⁻²⁴ (half an `f32` ulp, relative: what
    /// rounding φ to `f32` does), ξ_m ∈ {−1, +1}ⁿ from a fixed stream m, for
    /// [`FLOOR_PERTURBATIONS`] draws. It is how far the exact gradient moves when the parameters
    /// move by `f32` rounding alone; an `f32` pass, which rounds every intermediate as well, is
    /// not expected to land closer than that.
    pub fn precision_floor(&self) -> f64 {
        use rand::RngExt;
        const SEED: u64 = 0x0f10_0a0d_1700_0003;
        let u = f32::EPSILON as f64 / 2.0;
        let scale = norm(self.gradient.iter().copied());
        (0..FLOOR_PERTURBATIONS)
            .map(|m| {
                let mut rng = ChaCha8Rng::seed_from_u64(SEED);
                rng.set_stream(m);
                let mut critic = self.critic.clone();
                for p in critic.params_mut() {
                    *p *= if rng.random::<bool>() { 1.0 + u } else { 1.0 - u };
                }
                let g = minibatch_gradient_at(&critic, &self.inputs, &self.targets, CriticPrecision::F64);
                norm(g.iter().zip(&self.gradient).map(|(a, b)| a - b)) / scale
            })
            .fold(0.0, f64::max)
    }

    /// The `f32` check: the gap, the floor (measured only when the gap exceeds
    /// [`F32_GRADIENT_TOL`], 0 otherwise), and whether the gap is within
    /// [`F32_GRADIENT_TOL`] + [`F32_FLOOR_FACTOR`] × floor.
    pub fn precision_check(&self) -> PrecisionCheck {
        let gap = self.precision_gap();
        let floor = if gap > F32_GRADIENT_TOL { self.precision_floor() } else { 0.0 };
        PrecisionCheck { gap, floor, passed: gap <= F32_GRADIENT_TOL + F32_FLOOR_FACTOR * floor }
    }
}

/// The Euclidean norm.
fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

impl GenericFunction for CriticMinibatch {
    fn input_dim(&self) -> usize {
        self.critic.num_params()
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, phi: &[T]) -> Vec<T> {
        let x: Vec<T> = self.inputs.iter().map(|v| c(*v)).collect();
        let v = self.critic.forward_generic(phi, &x);
        let sum = v.iter().zip(&self.targets).fold(T::zero(), |acc, (v, y)| {
            let r = *v - c(*y);
            acc + r * r
        });
        vec![sum / c(self.targets.len() as f64)]
    }
}
