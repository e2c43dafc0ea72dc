//! The learning parts: layers, SHAC's actor and critic, Adam, clipping, the LR schedule and the
//! observation normaliser (spec: `shac-reference.md` §1.2, §1.5).
//!
//! | module | what it holds |
//! |---|---|
//! | [`linear`], [`elu`], [`layer_norm`] | the layers: generic forward and `f64` adjoint |
//! | [`mlp`] | Linear → ELU → LayerNorm blocks and an output Linear; flat parameter layout, tape |
//! | [`init`] | PyTorch's default Linear init, orthogonal init, N(0, 1) noise |
//! | [`actor`] | the Gaussian-tanh policy tanh(μ_θ(s) + σ ⊙ ε) |
//! | [`critic`] | the value network V_φ(s) |
//! | [`optim`] | Adam, global-norm clipping, linear LR decay, Polyak averaging |
//! | [`normalizer`] | running mean/std with Chan's update, differentiable normalisation |
//! | [`oracle`] | the networks as [`shac_oracles::GenericFunction`]s, for the gradient checks |
//!
//! Every network keeps ALL its parameters in one flat `Vec<f64>` (layouts in [`mlp`] and
//! [`actor`]), so optimisers, clipping, checkpoints and weight-space perturbations act on a
//! plain vector. Forward passes come twice: `forward_generic::<T: Real>` (the oracles run it on
//! dual numbers; it is the reference) and `forward` on `f64` (faer GEMM, chunked, parallel,
//! recorded on a tape); the adjoints (`vjp`) are hand-written on `f64` and checked against the
//! generic forward by the dot-product test.

pub mod actor;
pub mod critic;
pub mod elu;
pub mod init;
pub mod layer_norm;
pub mod linear;
pub mod mlp;
pub mod normalizer;
pub mod optim;
pub mod oracle;

pub use actor::{Actor, ActorTape, ActorWorkspace, LOGSTD_INIT};
pub use critic::{Critic, CRITIC_INIT_GAIN};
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
    /// A deserialised state whose parts do not fit together.
    #[error("inconsistent {what}: {reason}")]
    InconsistentState {
        /// What was being loaded.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// The self-checks of this module for `shac check`: the MLP, actor (through tanh and before it)
/// and critic adjoints on small random networks, against both oracles.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use shac_oracles::NamedCheck;
    use oracle::{ActorFunction, CriticFunction, MlpFunction};
    use shac_oracles::check::dot_product_test_random;
    vec![
        NamedCheck {
            name: "nn: MLP (Linear→ELU→LayerNorm ×2, Linear) VJP w.r.t. inputs and parameters",
            run: |rng, opts| {
                let f = MlpFunction::new(Mlp::new(5, &[7, 4], 3).expect("valid widths"), 3);
                let x = f.random_point(rng);
                dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
            },
        },
        NamedCheck {
            name: "nn: actor tanh(μ + σ⊙ε) VJP w.r.t. observations, weights and logstd",
            run: |rng, opts| {
                let f = ActorFunction::new(
                    Mlp::new(4, &[6, 5], 3).expect("valid widths"),
                    3,
                    true,
                    rng,
                );
                let x = f.random_point(rng);
                dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
            },
        },
        NamedCheck {
            name: "nn: actor pre-tanh μ + σ⊙ε VJP (the estimators' policy VJP)",
            run: |rng, opts| {
                let f =
                    ActorFunction::new(Mlp::new(4, &[6], 2).expect("valid widths"), 3, false, rng);
                let x = f.random_point(rng);
                dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
            },
        },
        NamedCheck {
            name: "nn: critic V(s) VJP w.r.t. observations and parameters",
            run: |rng, opts| {
                let f = CriticFunction::new(Mlp::new(5, &[6, 6], 1).expect("valid widths"), 4);
                let x = f.random_point(rng);
                dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
            },
        },
    ]
}
