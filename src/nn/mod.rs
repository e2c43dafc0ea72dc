//! The learning parts: layers, SHAC's actor and critic, Adam, clipping, the LR schedule and the
//! observation normaliser of Xu et al. (2022), as DiffRL implements them (`models/actor.py`,
//! `models/critic.py`, `utils/running_mean_std.py` and `algorithms/shac.py`).
//!
//! | module | what it holds |
//! |---|---|
//! | [`linear`], [`elu`], [`layer_norm`] | the layers: generic forward and the fast path's adjoint |
//! | [`float`] | the fast path's two precisions, `f64` and `f32` |
//! | [`mlp`] | Linear → ELU → LayerNorm blocks and an output Linear; flat parameter layout, tape |
//! | [`init`] | PyTorch's default Linear init, orthogonal init, N(0, 1) noise |
//! | [`actor`] | the Gaussian-tanh policy tanh(μ_θ(s) + σ ⊙ ε) |
//! | [`critic`] | the value network V_φ(s) |
//! | [`optim`] | Adam, global-norm clipping, linear LR decay, Polyak averaging |
//! | [`normalizer`] | running mean/std with Chan's update, differentiable normalisation |
//! | [`check`] | the networks as [`shac_oracles::GenericFunction`]s, and this layer's `shac check` entries |
//!
//! Every network keeps ALL its parameters in one flat `Vec<f64>` (layouts in [`mlp`] and
//! [`actor`]), so optimisers, clipping, checkpoints and weight-space perturbations act on a
//! plain vector. Forward passes come twice: `forward_generic::<T: Real>` (the oracles run it on
//! dual numbers; it is the reference) and `forward` on `f64` (faer GEMM, chunked, parallel,
//! recorded on a tape); the adjoints (`vjp`) are hand-written and checked against the generic
//! forward by the dot-product test. The critic fit can run the same fast path on `f32`
//! ([`float`]) from an `f32` copy of the parameters, which stay `f64`.
//!
//! **Errors.** A slice of the wrong length is a programmer error: the public entry points
//! (`forward`, `vjp`, `normalize`, `step`, …) check every length once with `assert!` and carry
//! `#[track_caller]`, so the panic names the caller's line. What comes from a user (widths,
//! learning rates, a checkpoint's parameters) or from the numbers (a non-finite gradient norm)
//! is an [`NnError`].

pub mod actor;
pub mod check;
pub mod critic;
pub mod elu;
pub mod float;
pub mod init;
pub mod layer_norm;
pub mod linear;
pub mod mlp;
pub mod normalizer;
pub mod optim;

pub use actor::{Actor, ActorTape, ActorWorkspace, LOGSTD_INIT};
pub use critic::{Critic, CRITIC_INIT_GAIN};
pub use float::NetFloat;
pub use init::{init_mlp, orthogonal, standard_normal_fill, LinearInit};
pub use mlp::{BlockLayout, Mlp, MlpTape, MlpWorkspace, CHUNK_ROWS};
pub use normalizer::RunningMeanStd;
pub use optim::{clip_grad_norm, polyak_update, Adam, AdamConfig, LinearLrDecay, LR_FLOOR};

/// What can go wrong when building or training a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NnError {
    /// A layer width of zero.
    #[error("layer width {index} is zero (widths are [input, hidden…, output])")]
    ZeroWidth {
        /// Its position in [input, hidden…, output].
        index: usize,
    },
    /// An MLP needs at least an input and an output width.
    #[error("an MLP needs at least two widths (input and output), got {got}")]
    TooFewWidths {
        /// How many were given.
        got: usize,
    },
    /// A parameter vector of the wrong length for its architecture.
    #[error("parameter vector has {got} entries, the architecture needs {expected}")]
    ParamLength {
        /// The architecture's parameter count.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// Widths whose parameter count does not fit in memory's address space.
    #[error("widths {widths:?} need more parameters than a usize can count")]
    TooManyParams {
        /// The widths [input, hidden…, output].
        widths: Vec<usize>,
    },
    /// A critic must have exactly one output.
    #[error("a critic has one output, this network has {got}")]
    CriticOutput {
        /// The output width given.
        got: usize,
    },
    /// The gradient norm is NaN or infinite: the gradient exploded or is undefined.
    #[error("gradient norm is {norm} (NaN or infinite): the gradient exploded or is undefined")]
    NonFiniteGradient {
        /// The offending norm.
        norm: f64,
    },
    /// A learning-rate schedule over zero epochs.
    #[error("a learning-rate schedule needs max_epochs ≥ 1")]
    ZeroEpochs,
    /// A NaN or infinite learning rate.
    #[error("learning rates must be finite")]
    NonFiniteLearningRate,
    /// A state vector of the wrong length for the network it belongs to.
    #[error("{what} has {found} entries, {expected} expected")]
    StateLength {
        /// Which vector (`m`, `v`, `mean`, `var`).
        what: &'static str,
        /// The length the network needs.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// An entry of a state vector that is NaN, infinite or out of its range.
    #[error("{what}[{index}] = {value} is {reason}")]
    BadEntry {
        /// Which vector.
        what: &'static str,
        /// The entry's position.
        index: usize,
        /// Its value.
        value: f64,
        /// What it should be ("not finite", "negative").
        reason: &'static str,
    },
    /// A deserialised state whose parts do not fit together.
    #[error("inconsistent {what}: {reason}")]
    InconsistentState {
        /// What was being loaded.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}
