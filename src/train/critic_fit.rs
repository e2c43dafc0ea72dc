//! The critic's update after each window (Xu et al. 2022, Algorithm 1; DiffRL's `SHAC.train` in
//! `algorithms/shac.py`, after `compute_target_values`): `critic_iterations` passes over the h·N
//! (norm(oₜ), yₜ) pairs in `num_batch` contiguous, unshuffled minibatches of the time-major
//! buffer; per minibatch the MSE loss (1/B)Σ(V(o) − y)², its gradient with NaN entries replaced by
//! 0, clipped to `grad_norm`, one Adam step. (The target critic's Polyak update follows, with
//! `nn::polyak_update`.)

use crate::nn::{clip_grad_norm, Adam, Critic, MlpTape, MlpWorkspace, NnError};

/// Fits `critic` to `targets`; `inputs` are time-major rows (index t·N + env). Returns the mean
/// minibatch loss of the last pass (what the reference logs as `value_loss`).
pub fn fit_critic(
    critic: &mut Critic,
    opt: &mut Adam,
    inputs: &[f64],
    targets: &[f64],
    iterations: usize,
    num_batch: usize,
    max_grad_norm: f64,
) -> Result<f64, NnError> {
    let od = critic.obs_dim();
    let rows = targets.len();
    let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
    let mut grad = vec![0.0; critic.num_params()];
    let mut last_pass_loss = 0.0;
    for _ in 0..iterations {
        let mut total = 0.0;
        for b in 0..num_batch {
            let r = minibatch_rows(rows, num_batch, b);
            total += minibatch_gradient(critic, &inputs[r.start * od..r.end * od], &targets[r], &mut grad, &mut tape, &mut ws);
            for g in grad.iter_mut().filter(|g| g.is_nan()) {
                *g = 0.0;
            }
            clip_grad_norm(&mut grad, max_grad_norm)?;
            opt.step(critic.params_mut(), &grad);
        }
        last_pass_loss = total / num_batch as f64;
    }
    Ok(last_pass_loss)
}

/// The MSE loss ℓ(φ) = (1/B) Σ_b (V_φ(o_b) − y_b)² of one minibatch and its gradient
/// ∂ℓ/∂φ = (2/B) Σ_b (V_φ(o_b) − y_b) ∂V_φ(o_b)/∂φ, written into `grad` (overwritten): the
/// gradient [`fit_critic`] hands to its optimiser (before the NaN guard and clipping), and the
/// one the in-run audit checks against dual numbers. Returns ℓ.
pub fn minibatch_gradient(
    critic: &Critic,
    inputs: &[f64],
    targets: &[f64],
    grad: &mut [f64],
    tape: &mut MlpTape,
    ws: &mut MlpWorkspace,
) -> f64 {
    assert_eq!(inputs.len(), targets.len() * critic.obs_dim(), "minibatch_gradient: one target per input row");
    let m = targets.len() as f64;
    let value_bar = |first: usize, v: &[f64], v_bar: &mut [f64]| {
        for ((vb, v), y) in v_bar.iter_mut().zip(v).zip(&targets[first..]) {
            *vb = 2.0 * (v - y) / m;
        }
    };
    grad.fill(0.0);
    let v = critic.forward_vjp(inputs, tape, value_bar, grad, ws);
    v.iter().zip(targets).map(|(v, y)| (v - y) * (v - y)).sum::<f64>() / m
}

/// The critic's dataset of one window, time-major (row t·N + i): the inputs norm(oₜ) of
/// `norm_obs` (`[t]`, N rows each) and the TD(λ) targets of `critic_targets` (env-major,
/// `i·h + t`).
pub fn dataset(norm_obs: &[Vec<f64>], critic_targets: &[f64], num_envs: usize) -> (Vec<f64>, Vec<f64>) {
    let h = norm_obs.len();
    let inputs = norm_obs.iter().flatten().copied().collect();
    let targets = (0..h).flat_map(|t| (0..num_envs).map(move |i| critic_targets[i * h + t])).collect();
    (inputs, targets)
}

/// The rows of minibatch `b` of `num_batch` over `rows` rows (the last takes the remainder).
pub fn minibatch_rows(rows: usize, num_batch: usize, b: usize) -> std::ops::Range<usize> {
    let batch = rows / num_batch;
    b * batch..if b + 1 == num_batch { rows } else { (b + 1) * batch }
}
