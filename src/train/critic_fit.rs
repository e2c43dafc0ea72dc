//! The critic's update after each window (Xu et al. 2022, Algorithm 1; DiffRL's `SHAC.train` in
//! `algorithms/shac.py`, after `compute_target_values`): `critic_iterations` passes over the h·N
//! (norm(oₜ), yₜ) pairs in `num_batch` contiguous, unshuffled minibatches of the time-major
//! buffer; per minibatch the MSE loss (1/B)Σ(V(o) − y)², its gradient with NaN entries replaced by
//! 0, clipped to `grad_norm`, one Adam step. (The target critic's Polyak update follows, with
//! `nn::polyak_update`.)
//!
//! The loss and its gradient run in the fit's [`CriticPrecision`]: `f64`, or `f32` as DiffRL
//! computes them (PyTorch's default dtype). The parameters, the clipping and Adam stay `f64`
//! either way; an `f32` fit rounds the parameters, inputs and targets to `f32` for each
//! minibatch's forward and adjoint, and its gradient back to `f64` (exactly).

use serde::{Deserialize, Serialize};

use crate::nn::{clip_grad_norm, Adam, Critic, Mlp, MlpTape, MlpWorkspace, NetFloat, NnError};

/// The floating-point type of the critic fit's forward and adjoint passes (`critic_precision`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriticPrecision {
    /// Double precision throughout.
    #[default]
    F64,
    /// Single precision for the minibatches' passes (twice the GEMM rate).
    F32,
}

/// The fit's settings, from the run's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitSettings {
    /// Passes over the dataset.
    pub iterations: usize,
    /// Minibatches per pass.
    pub num_batch: usize,
    /// The global L2 norm each minibatch gradient is clipped to.
    pub max_grad_norm: f64,
    /// The passes' precision.
    pub precision: CriticPrecision,
}

/// Fits `critic` to `targets`; `inputs` are time-major rows (index t·N + env). Returns the mean
/// minibatch loss of the last pass (what the reference logs as `value_loss`).
pub fn fit_critic(critic: &mut Critic, opt: &mut Adam, inputs: &[f64], targets: &[f64], settings: &FitSettings) -> Result<f64, NnError> {
    match settings.precision {
        CriticPrecision::F64 => fit_in::<f64>(critic, opt, inputs, targets, settings),
        CriticPrecision::F32 => fit_in::<f32>(critic, opt, inputs, targets, settings),
    }
}

fn fit_in<E: NetFloat>(critic: &mut Critic, opt: &mut Adam, inputs: &[f64], targets: &[f64], settings: &FitSettings) -> Result<f64, NnError> {
    let od = critic.obs_dim();
    let rows = targets.len();
    let (inputs, targets) = (rounded::<E>(inputs), rounded::<E>(targets));
    let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
    let mut params = vec![E::zero(); critic.num_params()];
    let mut grad_e = vec![E::zero(); critic.num_params()];
    let mut grad = vec![0.0; critic.num_params()];
    let mut last_pass_loss = 0.0;
    for _ in 0..settings.iterations {
        let mut total = 0.0;
        for b in 0..settings.num_batch {
            let r = minibatch_rows(rows, settings.num_batch, b);
            for (p, q) in params.iter_mut().zip(critic.params()) {
                *p = E::round_from_f64(*q);
            }
            let loss = minibatch_gradient(critic.mlp(), &params, &inputs[r.start * od..r.end * od], &targets[r], &mut grad_e, &mut tape, &mut ws);
            total += loss.widen();
            for (g, ge) in grad.iter_mut().zip(&grad_e) {
                *g = ge.widen();
            }
            for g in grad.iter_mut().filter(|g| g.is_nan()) {
                *g = 0.0;
            }
            clip_grad_norm(&mut grad, settings.max_grad_norm)?;
            opt.step(critic.params_mut(), &grad);
        }
        last_pass_loss = total / settings.num_batch as f64;
    }
    Ok(last_pass_loss)
}

/// `x` rounded to `E` (a copy when `E` is `f64`).
pub fn rounded<E: NetFloat>(x: &[f64]) -> Vec<E> {
    x.iter().map(|v| E::round_from_f64(*v)).collect()
}

/// The MSE loss ℓ(φ) = (1/B) Σ_b (V_φ(o_b) − y_b)² of one minibatch and its gradient
/// ∂ℓ/∂φ = (2/B) Σ_b (V_φ(o_b) − y_b) ∂V_φ(o_b)/∂φ in precision `E`, written into `grad`
/// (overwritten): the gradient [`fit_critic`] hands to its optimiser (before the NaN guard and
/// clipping), and the one the in-run audit checks. `mlp` is the critic's architecture, `params`
/// its parameters. Returns ℓ.
pub fn minibatch_gradient<E: NetFloat>(
    mlp: &Mlp,
    params: &[E],
    inputs: &[E],
    targets: &[E],
    grad: &mut [E],
    tape: &mut MlpTape<E>,
    ws: &mut MlpWorkspace<E>,
) -> E {
    assert_eq!(inputs.len(), targets.len() * mlp.input_dim(), "minibatch_gradient: one target per input row");
    let m = E::round_from_f64(targets.len() as f64);
    let two = E::round_from_f64(2.0);
    let value_bar = |first: usize, v: &[E], v_bar: &mut [E]| {
        for ((vb, v), y) in v_bar.iter_mut().zip(v).zip(&targets[first..]) {
            *vb = two * (*v - *y) / m;
        }
    };
    grad.fill(E::zero());
    let v = mlp.forward_vjp(params, inputs, tape, value_bar, grad, ws);
    v.iter().zip(targets).fold(E::zero(), |acc, (v, y)| acc + (*v - *y) * (*v - *y)) / m
}

/// [`minibatch_gradient`] at `critic`'s parameters on an `f64` minibatch, in `precision`, as
/// `f64`: what the fit computes for that minibatch (for the audit and the tests).
pub fn minibatch_gradient_at(critic: &Critic, inputs: &[f64], targets: &[f64], precision: CriticPrecision) -> Vec<f64> {
    fn run<E: NetFloat>(critic: &Critic, inputs: &[f64], targets: &[f64]) -> Vec<f64> {
        let mut grad = vec![E::zero(); critic.num_params()];
        let params = rounded::<E>(critic.params());
        minibatch_gradient(critic.mlp(), &params, &rounded::<E>(inputs), &rounded::<E>(targets), &mut grad, &mut MlpTape::new(), &mut MlpWorkspace::new());
        grad.iter().map(|g| g.widen()).collect()
    }
    match precision {
        CriticPrecision::F64 => run::<f64>(critic, inputs, targets),
        CriticPrecision::F32 => run::<f32>(critic, inputs, targets),
    }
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
