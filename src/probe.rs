//! `shac probe`: the losses and the AoBG rule as JSON-in/JSON-out commands, so that other tools
//! (or another implementation) can compare numbers with ours. Each probe reads ONE JSON object
//! on stdin and writes one JSON object on stdout; bad input (an unknown or missing field, ragged
//! or empty arrays, mismatched shapes, a parameter out of range) is a [`ProbeError`], which the
//! command prints on stderr with exit code 2. The schemas are in `docs/probes.md`.

use std::io::{Read, Write};
use std::process::ExitCode;

use serde::{Deserialize, Serialize};

use crate::estimators::{aobg, AobgParams, BatchedGradient, Confidence, EstimatorError};
use crate::loss::{actor_loss, actor_loss_vjp, LossError, LossParams, LossWeights, Window};

/// Which probe to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProbeKind {
    /// L₀, L_λ, the blend, the critic targets and the loss gradient of one window.
    ActorLoss,
    /// The AoBG of given FoBG and ZoBG samples, with α and its statistics.
    Aobg,
    /// Mass matrix, bias forces and qacc of a model file at a state file, in MuJoCo's
    /// coordinates (`sim::probe_dynamics`; takes `--model` and `--state`, not stdin).
    Dynamics,
    /// N environments of a task stepped with given actions (`probe_rollout`).
    Rollout,
}

/// Why a probe failed.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// stdin could not be read or stdout written.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
    /// The input is not valid JSON of the schema (serde names the field, line and column).
    #[error("invalid input: {0}")]
    Json(#[from] serde_json::Error),
    /// An array has the wrong shape.
    #[error("`{field}`: {reason}")]
    Shape {
        /// The input field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The loss inputs were rejected.
    #[error("invalid input: {0}")]
    Loss(#[from] LossError),
    /// The estimator inputs were rejected.
    #[error("invalid input: {0}")]
    Estimator(#[from] EstimatorError),
    /// An output overflowed to ±∞ (JSON cannot carry it).
    #[error("output `{field}` is not finite; the inputs are too large")]
    NonFiniteOutput {
        /// The output field.
        field: &'static str,
    },
}

/// Input of `shac probe actor-loss`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActorLossInput {
    gamma: f64,
    lambda: f64,
    weights: Vec<f64>,
    rewards: Vec<Vec<f64>>,
    next_values: Vec<Vec<f64>>,
    terminated: Vec<Vec<bool>>,
    truncated: Vec<Vec<bool>>,
}

/// Output of `shac probe actor-loss`.
#[derive(Debug, Serialize)]
struct ActorLossOutput {
    l0: f64,
    l_lambda: f64,
    loss: f64,
    critic_targets: Vec<Vec<f64>>,
    d_rewards: Vec<Vec<f64>>,
    d_next_values: Vec<Vec<f64>>,
}

/// Input of `shac probe aobg`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AobgInput {
    fobg_samples: Vec<Vec<f64>>,
    zobg_samples: Vec<Vec<f64>>,
    gamma: f64,
    epsilon: f64,
}

/// Output of `shac probe aobg`.
#[derive(Debug, Serialize)]
struct AobgOutput {
    alpha: f64,
    alpha_inf: f64,
    sigma0_sq: f64,
    sigma1_sq: f64,
    bias_norm: f64,
    gradient: Vec<f64>,
}

/// Runs one probe on a JSON document and returns the JSON answer.
pub fn run(kind: ProbeKind, input: &str) -> Result<String, ProbeError> {
    let output = match kind {
        ProbeKind::ActorLoss => serde_json::to_string(&probe_actor_loss(serde_json::from_str(input)?)?)?,
        ProbeKind::Aobg => serde_json::to_string(&probe_aobg(serde_json::from_str(input)?)?)?,
        ProbeKind::Rollout => serde_json::to_string(&crate::probe_rollout::rollout(serde_json::from_str(input)?)?)?,
        ProbeKind::Dynamics => {
            return Err(ProbeError::Shape { field: "dynamics", reason: "reads --model and --state files, not stdin".into() })
        }
    };
    Ok(output)
}

/// The command: stdin → [`run`] → stdout; on error, the message on stderr and exit code 2.
pub fn main(kind: ProbeKind) -> ExitCode {
    let result = (|| -> Result<(), ProbeError> {
        let mut input = String::new();
        std::io::stdin().read_to_string(&mut input)?;
        let output = run(kind, &input)?;
        writeln!(std::io::stdout(), "{output}")?;
        Ok(())
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("shac probe: {e}");
            ExitCode::from(2)
        }
    }
}

fn probe_actor_loss(input: ActorLossInput) -> Result<ActorLossOutput, ProbeError> {
    let (n, h, rewards) = flatten("rewards", &input.rewards, Shape::Any)?;
    let shape = Shape::Exactly(n, h, "`rewards`");
    let (_, _, next_values) = flatten("next_values", &input.next_values, shape)?;
    let (_, _, terminated) = flatten("terminated", &input.terminated, shape)?;
    let (_, _, truncated) = flatten("truncated", &input.truncated, shape)?;
    let [w0, w_lambda] = input.weights[..] else {
        return Err(ProbeError::Shape {
            field: "weights",
            reason: format!("must hold exactly two numbers [w0, w_lambda], got {}", input.weights.len()),
        });
    };
    let weights = LossWeights { l0: w0, l_lambda: w_lambda };
    let params = LossParams::new(input.gamma, input.lambda, weights)?;
    let window = Window::new(n, h, &rewards, &next_values, &terminated, &truncated)?;
    let out = actor_loss(&window, &params);
    let grad = actor_loss_vjp(&window, &params, 1.0);
    let rows = |v: &[f64]| v.chunks(h).map(<[f64]>::to_vec).collect::<Vec<_>>();
    finite("l0", &[out.l0])?;
    finite("l_lambda", &[out.l_lambda])?;
    finite("loss", &[out.loss])?;
    finite("critic_targets", &out.critic_targets)?;
    finite("d_rewards", &grad.d_rewards)?;
    finite("d_next_values", &grad.d_next_values)?;
    Ok(ActorLossOutput {
        l0: out.l0,
        l_lambda: out.l_lambda,
        loss: out.loss,
        critic_targets: rows(&out.critic_targets),
        d_rewards: rows(&grad.d_rewards),
        d_next_values: rows(&grad.d_next_values),
    })
}

fn probe_aobg(input: AobgInput) -> Result<AobgOutput, ProbeError> {
    let (_, d, _) = flatten("fobg_samples", &input.fobg_samples, Shape::Any)?;
    flatten("zobg_samples", &input.zobg_samples, Shape::Columns(d, "`fobg_samples`"))?;
    let first = BatchedGradient::from_samples("FoBG", &input.fobg_samples)?;
    let zeroth = BatchedGradient::from_samples("ZoBG", &input.zobg_samples)?;
    let est = aobg(&first, &zeroth, &AobgParams { gamma: input.gamma, confidence: Confidence::Fixed(input.epsilon) })?;
    let s = est.stats;
    for (field, v) in [
        ("alpha_inf", s.alpha_inf),
        ("sigma0_sq", s.sigma0_sq),
        ("sigma1_sq", s.sigma1_sq),
        ("bias_norm", s.bias_norm),
    ] {
        finite(field, &[v])?;
    }
    finite("gradient", &est.gradient)?;
    Ok(AobgOutput {
        alpha: s.alpha,
        alpha_inf: s.alpha_inf,
        sigma0_sq: s.sigma0_sq,
        sigma1_sq: s.sigma1_sq,
        bias_norm: s.bias_norm,
        gradient: est.gradient,
    })
}

/// The shape an array must have besides being non-empty and rectangular.
#[derive(Clone, Copy)]
enum Shape {
    /// Any N × h.
    Any,
    /// Exactly N × h, like the named field.
    Exactly(usize, usize, &'static str),
    /// Any number of rows of d entries, like the named field.
    Columns(usize, &'static str),
}

/// An [rows][cols] array as (rows, cols, row-major entries): at least one row, at least one
/// column, every row the same length, and the required `shape`.
fn flatten<T: Copy>(field: &'static str, rows: &[Vec<T>], shape: Shape) -> Result<(usize, usize, Vec<T>), ProbeError> {
    let shape_err = |reason: String| ProbeError::Shape { field, reason };
    let cols = rows.first().map_or(0, Vec::len);
    if rows.is_empty() || cols == 0 {
        return Err(shape_err(format!("must be a non-empty array of non-empty arrays, got {} × {cols}", rows.len())));
    }
    if let Some(i) = rows.iter().position(|r| r.len() != cols) {
        return Err(shape_err(format!("ragged: row 0 has {cols} entries, row {i} has {}", rows[i].len())));
    }
    match shape {
        Shape::Exactly(n, h, like) if (rows.len(), cols) != (n, h) => {
            return Err(shape_err(format!("has shape {} × {cols}, expected {n} × {h} like {like}", rows.len())));
        }
        Shape::Columns(d, like) if cols != d => {
            return Err(shape_err(format!("samples have dimension {cols}, expected the dimension of {like}, {d}")));
        }
        _ => {}
    }
    Ok((rows.len(), cols, rows.concat()))
}

fn finite(field: &'static str, values: &[f64]) -> Result<(), ProbeError> {
    if values.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(ProbeError::NonFiniteOutput { field }) }
}
