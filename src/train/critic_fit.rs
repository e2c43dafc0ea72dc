//! The critic's update after each window (DiffRL's `SHAC.train` in `algorithms/shac.py`, after
//! `compute_target_values`): `critic_iterations` passes over the h·N (norm(oₜ), yₜ) pairs in
//! `num_batch` contiguous, unshuffled minibatches of the time-major buffer; per minibatch the MSE
//! loss (1/B)Σ(V(o) − y)², its gradient with NaN entries replaced by 0, clipped to `grad_norm`, one
//! Adam step. (The target critic's Polyak update follows, with `nn::polyak_update`.)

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
    let batch = rows / num_batch;
    let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
    let mut grad = vec![0.0; critic.num_params()];
    let mut last_pass_loss = 0.0;
    for _ in 0..iterations {
        let mut total = 0.0;
        for b in 0..num_batch {
            let (lo, hi) = (b * batch, if b + 1 == num_batch { rows } else { (b + 1) * batch });
            let m = (hi - lo) as f64;
            let v = critic.forward(&inputs[lo * od..hi * od], &mut tape);
            let resid: Vec<f64> = v.iter().zip(&targets[lo..hi]).map(|(v, y)| v - y).collect();
            total += resid.iter().map(|r| r * r).sum::<f64>() / m;
            let value_bar: Vec<f64> = resid.iter().map(|r| 2.0 * r / m).collect();
            grad.fill(0.0);
            critic.vjp(&tape, &value_bar, None, &mut grad, &mut ws);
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
