//! Central Gaussian smoothing in weight space (cGSG; Berahas et al. 2022; seed paper §3.1).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::batch::BatchedGradient;
use super::EstimatorError;

/// One cGSG sample gᵢ = (L(θ+σuᵢ) − L(θ−σuᵢ)) / (2σ) · uᵢ, for direction uᵢ ~ N(0, I).
/// E\[gᵢ\] = ∇F_σ(θ), the gradient of the smoothed objective F_σ(θ) = E_u L(θ + σu).
pub fn cgsg_sample(l_plus: f64, l_minus: f64, sigma: f64, direction: &[f64]) -> Vec<f64> {
    let scale = (l_plus - l_minus) / (2.0 * sigma);
    direction.iter().map(|u| u * scale).collect()
}

/// The cGSG estimate Σᵢ (L(θ+σuᵢ) − L(θ−σuᵢ))/(2Nσ)·uᵢ over `nr_query` directions drawn from
/// `rng`, with the per-direction samples' variance. `objective(k, θ′)` evaluates L at perturbed
/// weights θ′ for query k; it is called for θ + σuₖ and then θ − σuₖ with the same k, so that
/// a stochastic objective can use common random numbers on both sides (e.g. the stochastic
/// policy's noise drawn from a stream named by k: the difference then carries no noise of its
/// own beyond what the perturbation changes). σ has the units of θ. Costs 2·`nr_query` evaluations; the seed paper uses σ = 0.1,
/// `nr_query` = 5.
///
/// Errors: σ not positive and finite, `nr_query` < 2, θ empty, a non-finite evaluation.
pub fn cgsg<F, R>(
    theta: &[f64],
    sigma: f64,
    nr_query: usize,
    mut objective: F,
    rng: &mut R,
) -> Result<BatchedGradient, EstimatorError>
where
    F: FnMut(usize, &[f64]) -> f64,
    R: Rng + ?Sized,
{
    if !(sigma > 0.0 && sigma.is_finite()) {
        return Err(EstimatorError::OutOfRange { name: "sigma", value: sigma, range: "(0, ∞)" });
    }
    let mut samples = Vec::with_capacity(nr_query);
    let mut probe = vec![0.0; theta.len()];
    for k in 0..nr_query {
        let u: Vec<f64> = (0..theta.len()).map(|_| StandardNormal.sample(rng)).collect();
        let mut at = |sign: f64| {
            probe.iter_mut().zip(theta.iter().zip(&u)).for_each(|(p, (t, ui))| *p = t + sign * sigma * ui);
            objective(k, &probe)
        };
        let (l_plus, l_minus) = (at(1.0), at(-1.0));
        samples.push(cgsg_sample(l_plus, l_minus, sigma, &u));
    }
    BatchedGradient::from_samples("cGSG", &samples)
}
