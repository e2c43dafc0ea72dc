//! The critic part of the audit: one minibatch of the critic fit, its MSE loss as a
//! [`GenericFunction`] of the critic's parameters, and the gradient the fit computes for it.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shac_oracles::check::{standard_normal_vec, DotOptions};
use shac_oracles::GenericFunction;

use super::{check_direction, DirectionCheck};
use crate::nn::{Critic, MlpTape, MlpWorkspace};
use crate::scalar::c;
use crate::train::critic_fit::{minibatch_gradient, minibatch_rows};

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
    /// ∂ℓ/∂φ as [`minibatch_gradient`] computes it.
    pub gradient: Vec<f64>,
    /// The direction u.
    pub direction: Vec<f64>,
}

impl CriticMinibatch {
    /// The fit's first minibatch of the dataset (`inputs`, `targets`, time-major) at the
    /// critic's current parameters, with a direction drawn from `rng`.
    pub fn first_of_fit(critic: &Critic, inputs: &[f64], targets: &[f64], num_batch: usize, rng: &mut ChaCha8Rng) -> Self {
        let od = critic.obs_dim();
        let rows = minibatch_rows(targets.len(), num_batch, 0);
        let (inputs, targets) = (inputs[rows.start * od..rows.end * od].to_vec(), targets[rows].to_vec());
        let mut gradient = vec![0.0; critic.num_params()];
        minibatch_gradient(critic, &inputs, &targets, &mut gradient, &mut MlpTape::new(), &mut MlpWorkspace::new());
        let direction = standard_normal_vec(rng, critic.num_params());
        CriticMinibatch { critic: critic.clone(), inputs, targets, gradient, direction }
    }

    /// Checks the gradient along the direction; `Err` when it disagrees with dual numbers.
    pub fn check(&self, opts: &DotOptions) -> Result<DirectionCheck, DirectionCheck> {
        check_direction(self, &self.gradient, self.critic.params(), &self.direction, opts)
    }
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
