//! SHAC's critic (`CriticMLP` in DiffRL's `models/critic.py`): V_φ(obs) = MLP_φ(obs) with one
//! output, every Linear (the output one too) initialised orthogonally with gain √2 and zero
//! bias, LayerNorm gain 1 and bias 0.
//!
//! Parameter layout: that of [`Mlp`] with widths [obs_dim, hidden…, 1].

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::init::{init_mlp, LinearInit};
use super::mlp::{Mlp, MlpTape, MlpWorkspace};
use super::NnError;
use crate::scalar::Real;

/// The gain of the critic's orthogonal initialisation, √2.
pub const CRITIC_INIT_GAIN: f64 = std::f64::consts::SQRT_2;

/// The value network: its architecture and its flat parameter vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CriticParts")]
pub struct Critic {
    mlp: Mlp,
    params: Vec<f64>,
}

#[derive(Deserialize)]
struct CriticParts {
    mlp: Mlp,
    params: Vec<f64>,
}

impl TryFrom<CriticParts> for Critic {
    type Error = NnError;
    fn try_from(p: CriticParts) -> Result<Self, NnError> {
        Critic::from_params(p.mlp, p.params)
    }
}

impl Critic {
    /// A freshly initialised critic obs_dim → hidden… → 1 (orthogonal, gain √2, zero bias).
    pub fn new<R: Rng + ?Sized>(
        obs_dim: usize,
        hidden: &[usize],
        rng: &mut R,
    ) -> Result<Self, NnError> {
        let mlp = Mlp::new(obs_dim, hidden, 1)?;
        let mut params = vec![0.0; mlp.num_params()];
        init_mlp(
            &mlp,
            LinearInit::Orthogonal {
                gain: CRITIC_INIT_GAIN,
            },
            &mut params,
            rng,
        );
        Ok(Critic { mlp, params })
    }

    /// A critic with given parameters; checks that the network has one output and their length.
    pub fn from_params(mlp: Mlp, params: Vec<f64>) -> Result<Self, NnError> {
        if mlp.output_dim() != 1 {
            return Err(NnError::CriticOutput {
                got: mlp.output_dim(),
            });
        }
        if params.len() != mlp.num_params() {
            return Err(NnError::ParamLength {
                expected: mlp.num_params(),
                got: params.len(),
            });
        }
        Ok(Critic { mlp, params })
    }

    /// The architecture.
    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }
    /// The observation width.
    pub fn obs_dim(&self) -> usize {
        self.mlp.input_dim()
    }
    /// The length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// The flat parameter vector.
    pub fn params(&self) -> &[f64] {
        &self.params
    }
    /// The flat parameter vector, to update in place (Adam, Polyak averaging, loading).
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// V(obs) for a batch (B values), generic over the scalar, with `params` in this critic's
    /// layout (the oracles' path).
    #[track_caller]
    pub fn forward_generic<T: Real>(&self, params: &[T], obs: &[T]) -> Vec<T> {
        self.mlp.forward_generic(params, obs)
    }

    /// The fast forward pass: V(obs) for a batch (B values), recorded in `tape`.
    #[track_caller]
    pub fn forward<'t>(&self, obs: &[f64], tape: &'t mut MlpTape) -> &'t [f64] {
        self.mlp.forward(&self.params, obs, tape)
    }

    /// The forward pass and the adjoint in one sweep ([`Mlp::forward_vjp`]): V(obs) for a batch,
    /// the cotangent V̄ of each chunk of rows from `cotangent(first_row, V, V̄)`, and φ̄ += (∂V/∂φ)ᵀV̄.
    /// Returns V (B values), which lives in the tape.
    #[track_caller]
    pub fn forward_vjp<'t>(
        &self,
        obs: &[f64],
        tape: &'t mut MlpTape,
        cotangent: impl Fn(usize, &[f64], &mut [f64]) + Sync,
        params_bar: &mut [f64],
        ws: &mut MlpWorkspace,
    ) -> &'t [f64] {
        self.mlp
            .forward_vjp(&self.params, obs, tape, cotangent, params_bar, ws)
    }

    /// The adjoint for the cotangent V̄ (B values): writes obs̄ when asked and ADDS φ̄.
    #[track_caller]
    pub fn vjp(
        &self,
        tape: &MlpTape,
        value_bar: &[f64],
        obs_bar: Option<&mut [f64]>,
        params_bar: &mut [f64],
        ws: &mut MlpWorkspace,
    ) {
        self.mlp
            .vjp(&self.params, tape, value_bar, obs_bar, params_bar, ws);
    }
}
