//! Drawing FoBG and ZoBG samples for an [`Objective`] under Gaussian smoothing.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::Objective;
use crate::estimators::{zobg_samples, EstimatorError, ZobgRollout};

fn perturbation<R: Rng + ?Sized>(dim: usize, sigma: f64, rng: &mut R) -> Vec<f64> {
    (0..dim).map(|_| sigma * Distribution::<f64>::sample(&StandardNormal, rng)).collect()
}

fn shifted(theta: &[f64], w: &[f64]) -> Vec<f64> {
    theta.iter().zip(w).map(|(t, wi)| t + wi).collect()
}

/// N first-order samples ∇f(θ + wᵢ), wᵢ ~ N(0, σ²I): the FoBG's per-sample gradients of the
/// smoothed objective F(θ) = E f(θ + w).
pub fn first_order_samples<P: Objective, R: Rng + ?Sized>(
    problem: &P,
    theta: &[f64],
    sigma: f64,
    n: usize,
    rng: &mut R,
) -> Vec<Vec<f64>> {
    (0..n).map(|_| problem.gradient(&shifted(theta, &perturbation(theta.len(), sigma, rng)))).collect()
}

/// N zeroth-order samples (f(θ + wᵢ) − f(θ)) wᵢ/σ², the trajectory form of the ZoBG: the
/// policy form ([`zobg_samples`]) with the identity policy π(θ) = θ.
pub fn zeroth_order_samples<P: Objective, R: Rng + ?Sized>(
    problem: &P,
    theta: &[f64],
    sigma: f64,
    n: usize,
    rng: &mut R,
) -> Result<Vec<Vec<f64>>, EstimatorError> {
    let baseline = problem.value(theta);
    let noise: Vec<Vec<f64>> = (0..n).map(|_| perturbation(theta.len(), sigma, rng)).collect();
    let rollouts: Vec<ZobgRollout> = noise
        .iter()
        .map(|w| ZobgRollout { value_noisy: problem.value(&shifted(theta, w)), value_baseline: baseline, noise: w })
        .collect();
    let identity = |_: usize, c: &[f64]| c.to_vec();
    zobg_samples(&rollouts, sigma.into(), &identity)
}
