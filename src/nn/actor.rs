//! SHAC's stochastic actor (`ActorStochasticMLP` in DiffRL's `models/actor.py`).
//!
//! - μ = MLP_θ(obs) ([`Mlp`], PyTorch's default Linear init),
//! - a state-independent log standard deviation vector, initialised at [`LOGSTD_INIT`] = −1,
//! - the reparameterised sample a = μ + exp(logstd) ⊙ ε with ε ~ N(0, I) (`rsample`),
//! - the action passed to the environment, tanh(a).
//!
//! Deterministic mode (evaluation) is tanh(μ), i.e. ε = 0.
//!
//! # Parameter layout
//! `[ μ-network parameters (layout of [`Mlp`]) | logstd (act_dim) ]`, as
//! `named_parameters()` of the PyTorch module (`mu_net.*`, then `logstd`).
//!
//! # Adjoints
//! With y = tanh(a): ā = ȳ ⊙ (1 − y²); then μ̄ = ā, logstd̄ += Σ_b ā_b ⊙ σ ⊙ ε_b, and the MLP's
//! adjoint carries μ̄ to obs and θ. [`Actor::vjp_pre_tanh`] starts from ā directly: that is the
//! policy VJP Σ_t D_θπ(s_t)ᵀ w_t the estimators need, with cotangent w_t on the pre-tanh action.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::init::{init_mlp, LinearInit};
use super::mlp::{Mlp, MlpTape, MlpWorkspace};
use super::NnError;
use crate::scalar::{c, Real};

/// The initial log standard deviation (`actor_logstd_init`), so σ₀ = e⁻¹ ≈ 0.368.
pub const LOGSTD_INIT: f64 = -1.0;

/// The Gaussian-tanh policy: its architecture and its flat parameter vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ActorParts")]
pub struct Actor {
    mlp: Mlp,
    params: Vec<f64>,
}

#[derive(Deserialize)]
struct ActorParts {
    mlp: Mlp,
    params: Vec<f64>,
}

impl TryFrom<ActorParts> for Actor {
    type Error = NnError;
    fn try_from(p: ActorParts) -> Result<Self, NnError> {
        Actor::from_params(p.mlp, p.params)
    }
}

impl Actor {
    /// A freshly initialised actor obs_dim → hidden… → act_dim: Linear layers with PyTorch's
    /// default init, LayerNorm gain 1 and bias 0, logstd = [`LOGSTD_INIT`].
    pub fn new<R: Rng + ?Sized>(
        obs_dim: usize,
        hidden: &[usize],
        act_dim: usize,
        rng: &mut R,
    ) -> Result<Self, NnError> {
        let mlp = Mlp::new(obs_dim, hidden, act_dim)?;
        let mut params = vec![LOGSTD_INIT; mlp.num_params() + act_dim];
        init_mlp(
            &mlp,
            LinearInit::PyTorchDefault,
            &mut params[..mlp.num_params()],
            rng,
        );
        Ok(Actor { mlp, params })
    }

    /// An actor with given parameters (layout above); checks their length.
    pub fn from_params(mlp: Mlp, params: Vec<f64>) -> Result<Self, NnError> {
        let expected = mlp.num_params() + mlp.output_dim();
        if params.len() != expected {
            return Err(NnError::ParamLength {
                expected,
                got: params.len(),
            });
        }
        Ok(Actor { mlp, params })
    }

    /// The μ network's architecture.
    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }
    /// The observation width.
    pub fn obs_dim(&self) -> usize {
        self.mlp.input_dim()
    }
    /// The action width.
    pub fn act_dim(&self) -> usize {
        self.mlp.output_dim()
    }
    /// The length of the flat parameter vector (μ network + logstd).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// The flat parameter vector.
    pub fn params(&self) -> &[f64] {
        &self.params
    }
    /// The flat parameter vector, to update in place (Adam, perturbations, loading).
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }
    /// Where logstd starts in the parameter vector (= the μ network's parameter count).
    pub fn logstd_offset(&self) -> usize {
        self.mlp.num_params()
    }
    /// The log standard deviation vector.
    pub fn logstd(&self) -> &[f64] {
        &self.params[self.logstd_offset()..]
    }

    /// The pre-tanh action a = μ_θ(obs) + exp(logstd) ⊙ ε (B×act_dim), generic over the scalar
    /// (the oracles' path), with `params` in this actor's layout (they need not be this actor's
    /// values). `noise` is ε (B×act_dim), or `None` for the deterministic a = μ.
    pub fn pre_tanh_generic<T: Real>(
        &self,
        params: &[T],
        obs: &[T],
        noise: Option<&[f64]>,
    ) -> Vec<T> {
        let (net, logstd) = params.split_at(self.logstd_offset());
        let mut a = self.mlp.forward_generic(net, obs);
        if let Some(eps) = noise {
            add_scaled_noise(&mut a, logstd, eps);
        }
        a
    }

    /// The action tanh(a) of [`Actor::pre_tanh_generic`], generic over the scalar.
    #[track_caller]
    pub fn forward_generic<T: Real>(
        &self,
        params: &[T],
        obs: &[T],
        noise: Option<&[f64]>,
    ) -> Vec<T> {
        self.pre_tanh_generic(params, obs, noise)
            .into_iter()
            .map(|v| v.tanh())
            .collect()
    }

    /// The fast forward pass on `f64`: records μ, a = μ + σ ⊙ ε and y = tanh(a) in `tape` and
    /// returns y (B×act_dim). `noise` is ε, or `None` for the deterministic action tanh(μ).
    #[track_caller]
    pub fn forward<'t>(
        &self,
        obs: &[f64],
        noise: Option<&[f64]>,
        tape: &'t mut ActorTape,
    ) -> &'t [f64] {
        let (net, logstd) = self.params.split_at(self.logstd_offset());
        let mu = self.mlp.forward(net, obs, &mut tape.mlp);
        tape.pre_tanh.clear();
        tape.pre_tanh.extend_from_slice(mu);
        tape.noise.clear();
        tape.stochastic = noise.is_some();
        if let Some(eps) = noise {
            tape.noise.extend_from_slice(eps);
            add_scaled_noise(&mut tape.pre_tanh, logstd, eps);
        }
        tape.action.clear();
        tape.action.extend(tape.pre_tanh.iter().map(|v| v.tanh()));
        &tape.action
    }

    /// The adjoint of [`Actor::forward`] for the cotangent ȳ on the action tanh(a) (B×act_dim):
    /// writes obs̄ into `obs_bar` when given and ADDS θ̄ (μ network and logstd) to `params_bar`.
    /// The actor's parameters must not have changed since the forward pass.
    #[track_caller]
    pub fn vjp(
        &self,
        tape: &ActorTape,
        action_bar: &[f64],
        obs_bar: Option<&mut [f64]>,
        params_bar: &mut [f64],
        ws: &mut ActorWorkspace,
    ) {
        assert_eq!(
            action_bar.len(),
            tape.action.len(),
            "Actor::vjp: action_bar must be B×act_dim"
        );
        let mut pre_tanh_bar = std::mem::take(&mut ws.pre_tanh_bar);
        pre_tanh_bar.clear();
        pre_tanh_bar.extend(
            action_bar
                .iter()
                .zip(&tape.action)
                .map(|(yb, y)| yb * (1.0 - y * y)),
        );
        self.vjp_pre_tanh(tape, &pre_tanh_bar, obs_bar, params_bar, ws);
        ws.pre_tanh_bar = pre_tanh_bar;
    }

    /// The adjoint for a cotangent ā on the PRE-tanh action a = μ + σ ⊙ ε (B×act_dim): writes
    /// obs̄ when asked and ADDS θ̄ = (∂a/∂θ)ᵀā to `params_bar`. This is the policy VJP
    /// D_θπ(s)ᵀw of the estimators (accumulate over t by calling it per step).
    #[track_caller]
    pub fn vjp_pre_tanh(
        &self,
        tape: &ActorTape,
        pre_tanh_bar: &[f64],
        obs_bar: Option<&mut [f64]>,
        params_bar: &mut [f64],
        ws: &mut ActorWorkspace,
    ) {
        assert_eq!(
            params_bar.len(),
            self.params.len(),
            "Actor: params_bar has the wrong length"
        );
        assert_eq!(
            pre_tanh_bar.len(),
            tape.pre_tanh.len(),
            "Actor: cotangent must be B×act_dim"
        );
        let off = self.logstd_offset();
        let (net_bar, logstd_bar) = params_bar.split_at_mut(off);
        if tape.stochastic {
            let act = self.act_dim();
            for (ab_row, eps_row) in pre_tanh_bar
                .chunks_exact(act)
                .zip(tape.noise.chunks_exact(act))
            {
                for ((lb, l), (ab, e)) in logstd_bar
                    .iter_mut()
                    .zip(self.logstd())
                    .zip(ab_row.iter().zip(eps_row))
                {
                    *lb += ab * l.exp() * e;
                }
            }
        }
        self.mlp.vjp(
            &self.params[..off],
            &tape.mlp,
            pre_tanh_bar,
            obs_bar,
            net_bar,
            &mut ws.mlp,
        );
    }
}

/// a ← a + exp(logstd) ⊙ ε, row by row (a and ε are B×act_dim).
#[track_caller]
fn add_scaled_noise<T: Real>(a: &mut [T], logstd: &[T], eps: &[f64]) {
    assert_eq!(eps.len(), a.len(), "Actor: noise must be B×act_dim");
    let act = logstd.len();
    for (row, eps_row) in a.chunks_exact_mut(act).zip(eps.chunks_exact(act)) {
        for ((v, l), e) in row.iter_mut().zip(logstd).zip(eps_row) {
            *v += l.exp() * c::<T>(*e);
        }
    }
}

/// The record of one [`Actor::forward`]: the μ network's tape, ε, a and tanh(a).
#[derive(Clone, Debug, Default)]
pub struct ActorTape {
    mlp: MlpTape,
    stochastic: bool,
    noise: Vec<f64>,
    pre_tanh: Vec<f64>,
    action: Vec<f64>,
}

impl ActorTape {
    /// An empty tape; it takes its shape from the first forward pass.
    pub fn new() -> Self {
        Self::default()
    }
    /// The μ network's tape.
    pub fn mlp_tape(&self) -> &MlpTape {
        &self.mlp
    }
    /// μ (B×act_dim).
    pub fn mean(&self) -> &[f64] {
        self.mlp.output()
    }
    /// The pre-tanh action a = μ + σ ⊙ ε (= μ in deterministic mode).
    pub fn pre_tanh(&self) -> &[f64] {
        &self.pre_tanh
    }
    /// The action tanh(a).
    pub fn action(&self) -> &[f64] {
        &self.action
    }
    /// The noise ε used, or `None` in deterministic mode.
    pub fn noise(&self) -> Option<&[f64]> {
        self.stochastic.then_some(self.noise.as_slice())
    }
}

/// Scratch space of the actor's adjoint.
#[derive(Clone, Debug, Default)]
pub struct ActorWorkspace {
    mlp: MlpWorkspace,
    pre_tanh_bar: Vec<f64>,
}

impl ActorWorkspace {
    /// An empty workspace; it takes its shape from the first adjoint pass.
    pub fn new() -> Self {
        Self::default()
    }
}
