//! One short-horizon window: the differentiable rollout of the stochastic policy through the
//! batched environment (steps 1–3 of one epoch in docs/architecture.md), and its reverse sweep.
//!
//! Forward, for t = 0 … h−1 (DiffRL's `SHAC.compute_actor_loss` in `algorithms/shac.py`):
//!   aₜ = tanh(μ_θ(norm(oₜ)) + σ ⊙ εₜ), (sₜ₊₁, oₜ₊₁, rₜ) = step(sₜ, aₜ),
//!   V̂ₜ = V′(norm(ōₜ₊₁)) with ōₜ₊₁ the pre-reset observation (all h values after the last step),
//! where `norm` is the normaliser frozen at the window start and V′ the target critic. The live
//! normaliser is updated with o₀ and with every returned (post-reset) oₜ₊₁.
//!
//! Reverse, given ∂L/∂rₜ and ∂L/∂V̂ₜ: the value VJPs of all h steps (independent of each other),
//! then for t = h−1 … 0: observation VJP → environment step VJP → policy VJP.
//! The cotangents of sₜ and oₜ carry to step t−1 only for environments not reset at t−1: a
//! reset (and the window start) cuts the gradient, as the reference's state cloning does.

use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::phase::PhaseTimes;
use crate::envs::{BatchedEnv, StepCotangents, StepVjpJob, Task, LANES};
use crate::nn::{standard_normal_fill, Actor, ActorTape, ActorWorkspace, Critic, MlpTape, MlpWorkspace, RunningMeanStd};

/// What a window keeps for its loss, its reverse sweep and the critic's dataset.
/// Per-step arrays are indexed `[t]` and hold N rows; loss arrays are env-major (`env·h + t`).
/// `P` is the task's step tape ([`Task::Tape`]).
#[derive(Default)]
pub struct WindowRecord<P = ()> {
    /// Whether [`rollout`] keeps the step tapes (the reverse sweep then skips re-running each
    /// step's forward); a record for the loss alone (the estimators' baselines) need not.
    pub keep_tapes: bool,
    /// Each step's tapes, `[t][env]`, when `keep_tapes`.
    pub tapes: Vec<Vec<P>>,
    /// N.
    pub num_envs: usize,
    /// h.
    pub horizon: usize,
    /// The normaliser frozen at the window start.
    pub frozen: Option<RunningMeanStd>,
    /// sₜ before each step (N × state_dim).
    pub states: Vec<Vec<f64>>,
    /// norm(oₜ), the actor's inputs (N × obs_dim): the critic's dataset inputs.
    pub norm_obs: Vec<Vec<f64>>,
    /// The actor's tapes (hold aₜ = tanh(…)).
    pub actor_tapes: Vec<ActorTape>,
    /// The target critic's tapes at norm(ōₜ₊₁).
    pub value_tapes: Vec<MlpTape>,
    /// done (terminated or truncated) at step t, per environment.
    pub done: Vec<Vec<bool>>,
    /// invalid (NaN/explosion) at step t, per environment.
    pub invalid: Vec<Vec<bool>>,
    /// rₜ, env-major.
    pub rewards: Vec<f64>,
    /// V̂ₜ, env-major.
    pub next_values: Vec<f64>,
    /// terminated, env-major.
    pub terminated: Vec<bool>,
    /// truncated, env-major.
    pub truncated: Vec<bool>,
    /// How many steps were flagged invalid.
    pub invalid_steps: usize,
    /// Wall time of the rollout's phases (added to by every [`rollout`]).
    pub times: PhaseTimes,
}

impl<P> WindowRecord<P> {
    /// An empty record that keeps the step tapes (the training windows').
    pub fn taped() -> Self
    where
        P: Default,
    {
        WindowRecord { keep_tapes: true, ..Default::default() }
    }
}

/// The largest |V̂| the reference accepts before it stops with an error.
pub const VALUE_LIMIT: f64 = 1e6;

/// Rolls the policy out for h steps (module doc). With `stochastic`, εₜ is drawn from `rng`
/// (the training rollout); without, ε = 0 and `rng` is untouched (the noise-free baselines of
/// the estimators). `on_step` sees each step's rewards and done flags (episode bookkeeping).
/// Reuses `rec`'s buffers.
#[allow(clippy::too_many_arguments)]
pub fn rollout<K: Task>(
    env: &mut BatchedEnv<K>,
    actor: &Actor,
    target_critic: &Critic,
    obs_rms: &mut RunningMeanStd,
    rng: &mut ChaCha8Rng,
    horizon: usize,
    stochastic: bool,
    rec: &mut WindowRecord<K::Tape>,
    mut on_step: impl FnMut(&[f64], &dyn Fn(usize) -> bool),
) {
    let n = env.num_envs();
    let (sd, od, ad) = (env.task().state_dim(), env.task().obs_dim(), env.task().act_dim());
    let frozen = obs_rms.clone();
    rec.num_envs = n;
    rec.horizon = horizon;
    rec.states.resize(horizon, Vec::new());
    rec.norm_obs.resize(horizon, Vec::new());
    rec.actor_tapes.resize_with(horizon, ActorTape::new);
    rec.value_tapes.resize_with(horizon, MlpTape::new);
    rec.done.resize(horizon, Vec::new());
    rec.tapes.resize_with(if rec.keep_tapes { horizon } else { 0 }, Vec::new);
    rec.invalid.resize(horizon, Vec::new());
    for v in [&mut rec.rewards, &mut rec.next_values] {
        v.clear();
        v.resize(n * horizon, 0.0);
    }
    for v in [&mut rec.terminated, &mut rec.truncated] {
        v.clear();
        v.resize(n * horizon, false);
    }
    rec.invalid_steps = 0;
    let obs0 = env.observations();
    obs_rms.update(&obs0);
    let mut nobs = vec![0.0; n * od];
    frozen.normalize(&obs0, &mut nobs);
    let mut eps = vec![0.0; n * ad];
    let mut value_inputs = vec![Vec::new(); horizon];
    for (t, value_input) in value_inputs.iter_mut().enumerate() {
        rec.states[t].clear();
        rec.states[t].extend_from_slice(env.states());
        debug_assert_eq!(rec.states[t].len(), n * sd);
        if stochastic {
            standard_normal_fill(rng, &mut eps);
        }
        let tape = &mut rec.actor_tapes[t];
        let actions = PhaseTimes::time(&mut rec.times.actor, || actor.forward(&nobs, Some(&eps), tape).to_vec());
        rec.norm_obs[t].clone_from(&nobs);
        let out = PhaseTimes::time(&mut rec.times.sim_forward, || {
            if rec.keep_tapes {
                env.step_taped(&actions, &mut rec.tapes[t])
            } else {
                env.step(&actions)
            }
        });
        obs_rms.update(&out.obs);
        frozen.normalize(&out.obs, &mut nobs);
        // V′ at the pre-reset observation; an invalid one (NaN or exploded) is replaced by the
        // post-reset observation, whose value the loss never uses (the step is terminated).
        let mut pre = out.obs_before_reset.clone();
        for i in (0..n).filter(|&i| out.invalid[i]) {
            pre[i * od..(i + 1) * od].copy_from_slice(&out.obs[i * od..(i + 1) * od]);
        }
        value_input.resize(n * od, 0.0);
        frozen.normalize(&pre, value_input);
        for i in 0..n {
            let k = i * horizon + t;
            rec.rewards[k] = out.rewards[i];
            rec.terminated[k] = out.terminated[i];
            rec.truncated[k] = out.truncated[i];
        }
        rec.done[t] = (0..n).map(|i| out.done(i)).collect();
        rec.invalid_steps += out.invalid.iter().filter(|&&b| b).count();
        rec.invalid[t] = out.invalid;
        on_step(&out.rewards, &|i| rec.done[t][i]);
    }
    // No step needs V̂ₜ, so the target critic runs once the window is done: its h passes are
    // independent and share the cores (each is the same pass as alone, so results do not change).
    PhaseTimes::time(&mut rec.times.critic, || {
        let values: Vec<&[f64]> = rec.value_tapes.par_iter_mut().zip(&value_inputs).map(|(tape, x)| target_critic.forward(x, tape)).collect();
        for (t, values) in values.iter().enumerate() {
            for (i, v) in values.iter().enumerate() {
                rec.next_values[i * horizon + t] = *v;
            }
        }
    });
    rec.frozen = Some(frozen);
}

/// Scratch buffers of the reverse sweep.
#[derive(Default)]
pub struct SweepWorkspace {
    /// Wall time of the sweeps' phases (added to by every [`reverse_sweep`]).
    pub times: PhaseTimes,
    actor: ActorWorkspace,
    /// The target critic's VJP of each step t.
    values: Vec<ValueVjp>,
}

/// The target critic's VJP at one step: its workspace, the cotangent of its parameters (not
/// used: the target critic is not trained by the actor's loss) and norm(ōₜ₊₁)̄, its result.
#[derive(Default)]
struct ValueVjp {
    ws: MlpWorkspace,
    params_bar: Vec<f64>,
    obs_bar: Vec<f64>,
}

/// The reverse sweep of [`rollout`]: given ∂L/∂rₜ and ∂L/∂V̂ₜ (env-major, from the loss's
/// adjoint), ADDS ∂L/∂θ to `grad` (the actor's flat layout). See the module doc.
///
/// With `per_env`, also ADDS each environment's own share of ∂L/∂θ to `per_env[i]` (the
/// per-sample first-order gradients the estimators need; their sum is `grad` up to rounding):
/// the policy VJP is replayed row by row from the recorded inputs and noise.
#[allow(clippy::too_many_arguments)]
pub fn reverse_sweep<K: Task>(
    task: &K,
    actor: &Actor,
    target_critic: &Critic,
    rec: &WindowRecord<K::Tape>,
    d_rewards: &[f64],
    d_next_values: &[f64],
    grad: &mut [f64],
    mut per_env: Option<&mut [Vec<f64>]>,
    ws: &mut SweepWorkspace,
) {
    let (n, h) = (rec.num_envs, rec.horizon);
    let (sd, od, ad) = (task.state_dim(), task.obs_dim(), task.act_dim());
    let frozen = rec.frozen.as_ref().expect("reverse_sweep after rollout");
    // Value VJPs: V̄ₜ → norm(ōₜ₊₁)̄ for every t at once (they need nothing from the sweep; each is
    // the same pass as alone, so results do not change).
    ws.values.resize_with(h, Default::default);
    PhaseTimes::time(&mut ws.times.critic, || {
        ws.values.par_iter_mut().zip(&rec.value_tapes).enumerate().for_each(|(t, (v, tape))| {
            let value_bar: Vec<f64> = (0..n).map(|i| d_next_values[i * h + t]).collect();
            v.params_bar.clear();
            v.params_bar.resize(target_critic.num_params(), 0.0);
            v.obs_bar.resize(n * od, 0.0);
            target_critic.vjp(tape, &value_bar, Some(&mut v.obs_bar), &mut v.params_bar, &mut v.ws);
        });
    });
    let mut carry_state = vec![0.0; n * sd];
    let mut carry_obs = vec![0.0; n * od];
    let mut nobs_bar = vec![0.0; n * od];
    let mut obs_bar = vec![0.0; n * od];
    for t in (0..h).rev() {
        // Observation VJP through the frozen normaliser, plus what later steps sent back.
        frozen.normalize_vjp(&ws.values[t].obs_bar, &mut obs_bar);
        for (o, c) in obs_bar.iter_mut().zip(&carry_obs) {
            *o += c;
        }
        // Environment step VJP, per environment in parallel. The failed-step rule, applied here
        // only: an invalid step (flagged by the batch) or one whose reverse fails passes zero
        // cotangents (`StepCotangents::zeros`).
        let actions = rec.actor_tapes[t].action();
        let states = &rec.states[t];
        // Environments go LANES at a time through the task's lockstep reverse.
        let cots: Vec<StepCotangents> = PhaseTimes::time(&mut ws.times.sim_vjp, || {
            let groups: Vec<Vec<StepCotangents>> = (0..n.div_ceil(LANES))
                .into_par_iter()
                .map(|g| {
                    let envs = g * LANES..((g + 1) * LANES).min(n);
                    let args = |i: usize| {
                        let (s, a) = (&states[i * sd..(i + 1) * sd], &actions[i * ad..(i + 1) * ad]);
                        (s, a, &carry_state[i * sd..(i + 1) * sd], &obs_bar[i * od..(i + 1) * od], d_rewards[i * h + t])
                    };
                    let valid: Vec<usize> = envs.clone().filter(|&i| !rec.invalid[t][i]).collect();
                    let mut reversed = match rec.tapes.get(t) {
                        Some(tapes) => {
                            let jobs: Vec<StepVjpJob<'_, K::Tape>> = valid
                                .iter()
                                .map(|&i| {
                                    let (state, action, next_state_bar, obs_bar, reward_bar) = args(i);
                                    StepVjpJob { tape: &tapes[i], state, action, next_state_bar, obs_bar, reward_bar }
                                })
                                .collect();
                            task.step_vjp_taped_lanes(&jobs)
                        }
                        None => valid
                            .iter()
                            .map(|&i| {
                                let (s, a, s_bar, o_bar, r_bar) = args(i);
                                task.step_vjp(s, a, s_bar, o_bar, r_bar)
                            })
                            .collect(),
                    }
                    .into_iter();
                    envs.map(|i| if rec.invalid[t][i] { None } else { reversed.next().flatten() })
                        .map(|c| c.unwrap_or_else(|| StepCotangents::zeros(sd, ad)))
                        .collect()
                })
                .collect();
            groups.into_iter().flatten().collect()
        });
        // Policy VJP: āₜ → θ̄ (accumulated) and norm(oₜ)̄.
        let action_bar: Vec<f64> = cots.iter().flat_map(|c| c.action.iter().copied()).collect();
        PhaseTimes::time(&mut ws.times.actor, || {
            actor.vjp(&rec.actor_tapes[t], &action_bar, Some(&mut nobs_bar), grad, &mut ws.actor);
            if let Some(pe) = per_env.as_deref_mut() {
                let (inputs, noise) = (&rec.norm_obs[t], rec.actor_tapes[t].noise());
                pe.par_iter_mut().enumerate().for_each(|(i, g)| {
                    let (mut tape, mut aws) = (ActorTape::new(), ActorWorkspace::new());
                    actor.forward(&inputs[i * od..(i + 1) * od], noise.map(|e| &e[i * ad..(i + 1) * ad]), &mut tape);
                    actor.vjp(&tape, &action_bar[i * ad..(i + 1) * ad], None, g, &mut aws);
                });
            }
        });
        frozen.normalize_vjp(&nobs_bar, &mut carry_obs);
        // Carry sₜ̄, oₜ̄ into step t−1 unless environment i was reset there (or t is the start).
        for (i, c) in cots.iter().enumerate() {
            let cut = t == 0 || rec.done[t - 1][i];
            let s = &mut carry_state[i * sd..(i + 1) * sd];
            if cut {
                s.fill(0.0);
                carry_obs[i * od..(i + 1) * od].fill(0.0);
            } else {
                s.copy_from_slice(&c.state);
            }
        }
    }
}
