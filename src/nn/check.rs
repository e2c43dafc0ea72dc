//! The networks as functions of one flat vector x = [parameters | inputs], for the gradient
//! oracles of `shac-oracles`: `eval` runs the generic forward (so dual numbers run the very code
//! `f64` runs), `vjp` runs the fast path and the hand-written adjoint and returns
//! [θ̄ | input̄]. Used by `shac check` ([`selfchecks`]) and by `proptests/nn.rs`.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
use shac_oracles::{GenericFunction, NamedCheck};

use super::actor::{Actor, ActorTape, ActorWorkspace, LOGSTD_INIT};
use super::critic::Critic;
use super::init::standard_normal_fill;
use super::mlp::{Mlp, MlpTape, MlpWorkspace};

/// Random parameters for an MLP, all entries nonzero in general, of the scale the networks work
/// at: weights N(0, 1/n_in), biases N(0, 1/4), LayerNorm gains 1 + N(0, 1/4) and biases N(0, 1/4).
/// (Unlike a fresh init, LayerNorm's gain and bias are not 1 and 0, so their adjoints are tested
/// in general position.)
pub fn random_mlp_params<R: Rng + ?Sized>(mlp: &Mlp, rng: &mut R) -> Vec<f64> {
    let mut p = vec![0.0; mlp.num_params()];
    let mut n = || -> f64 { StandardNormal.sample(rng) };
    for b in mlp.blocks() {
        let scale = 1.0 / (b.n_in as f64).sqrt();
        for v in &mut p[b.weight..b.bias] {
            *v = scale * n();
        }
        for v in &mut p[b.bias..b.bias + b.n_out] {
            *v = 0.5 * n();
        }
        if let Some(g) = b.norm {
            for v in &mut p[g..g + b.n_out] {
                *v = 1.0 + 0.5 * n();
            }
            for v in &mut p[g + b.n_out..g + 2 * b.n_out] {
                *v = 0.5 * n();
            }
        }
    }
    p
}

/// The smallest |h| over the ELU outputs of a recorded pass: how close the pass comes to ELU's
/// C¹ kink at z = 0, where central differences have an O(h) error their estimate does not
/// model. Tests skip points closer than a margin; the dual and adjoint are exact there anyway.
pub fn kink_distance(tape: &MlpTape) -> f64 {
    tape.elu_outputs()
        .fold(f64::INFINITY, |m, h| m.min(h.abs()))
}

/// x = [θ | inputs (batch×input)] ↦ MLP_θ(inputs) (batch×output).
pub struct MlpFunction {
    /// The architecture.
    pub mlp: Mlp,
    /// The batch size B.
    pub batch: usize,
}

impl MlpFunction {
    /// The MLP on a batch of `batch` rows.
    pub fn new(mlp: Mlp, batch: usize) -> Self {
        MlpFunction { mlp, batch }
    }
    /// A random point [θ | inputs]: [`random_mlp_params`] and N(0, 1) inputs.
    pub fn random_point<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let mut x = random_mlp_params(&self.mlp, rng);
        x.extend(standard_normal_vec(rng, self.batch * self.mlp.input_dim()));
        x
    }
    /// [`kink_distance`] of the forward pass at x.
    pub fn kink_distance(&self, x: &[f64]) -> f64 {
        let (params, inputs) = x.split_at(self.mlp.num_params());
        let mut tape = MlpTape::new();
        self.mlp.forward(params, inputs, &mut tape);
        kink_distance(&tape)
    }
    /// [θ̄ | input̄] from the fast forward and [`Mlp::vjp`].
    pub fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let (params, inputs) = x.split_at(self.mlp.num_params());
        let mut tape = MlpTape::new();
        self.mlp.forward(params, inputs, &mut tape);
        let mut out = vec![0.0; x.len()];
        let (params_bar, inputs_bar) = out.split_at_mut(self.mlp.num_params());
        self.mlp.vjp(
            params,
            &tape,
            y_bar,
            Some(inputs_bar),
            params_bar,
            &mut MlpWorkspace::new(),
        );
        out
    }
}

impl GenericFunction for MlpFunction {
    fn input_dim(&self) -> usize {
        self.mlp.num_params() + self.batch * self.mlp.input_dim()
    }
    fn output_dim(&self) -> usize {
        self.batch * self.mlp.output_dim()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (params, inputs) = x.split_at(self.mlp.num_params());
        self.mlp.forward_generic(params, inputs)
    }
}

/// x = [θ (μ network, logstd) | obs (batch×obs_dim)] ↦ tanh(μ + σ⊙ε), or the pre-tanh
/// μ + σ⊙ε, at fixed noise ε (or ε absent: the deterministic mode).
pub struct ActorFunction {
    actor: Actor,
    batch: usize,
    noise: Option<Vec<f64>>,
    through_tanh: bool,
}

impl ActorFunction {
    /// The actor with hidden network `mlp` on `batch` observations, with ε ~ N(0, I) drawn from
    /// `rng`; output tanh(a) if `through_tanh`, else a.
    pub fn new<R: Rng + ?Sized>(mlp: Mlp, batch: usize, through_tanh: bool, rng: &mut R) -> Self {
        let mut eps = vec![0.0; batch * mlp.output_dim()];
        standard_normal_fill(rng, &mut eps);
        Self::with_noise(mlp, batch, through_tanh, Some(eps))
    }
    /// The same with a given noise ε (B×act_dim), or `None` for the deterministic mode.
    pub fn with_noise(mlp: Mlp, batch: usize, through_tanh: bool, noise: Option<Vec<f64>>) -> Self {
        let params = vec![0.0; mlp.num_params() + mlp.output_dim()];
        let actor = Actor::from_params(mlp, params).expect("length matches by construction");
        ActorFunction {
            actor,
            batch,
            noise,
            through_tanh,
        }
    }
    /// A random point [θ | obs]: [`random_mlp_params`], logstd −1 + N(0, 1/4), N(0, 1) obs.
    pub fn random_point<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let mut x = random_mlp_params(self.actor.mlp(), rng);
        x.extend(
            standard_normal_vec(rng, self.actor.act_dim())
                .iter()
                .map(|e| LOGSTD_INIT + 0.5 * e),
        );
        x.extend(standard_normal_vec(rng, self.batch * self.actor.obs_dim()));
        x
    }
    /// [`kink_distance`] of the μ network's pass at x.
    pub fn kink_distance(&self, x: &[f64]) -> f64 {
        let n = self.actor.num_params();
        MlpFunction::new(self.actor.mlp().clone(), self.batch)
            .kink_distance(&[&x[..self.actor.logstd_offset()], &x[n..]].concat())
    }
    /// [θ̄ | obs̄] from [`Actor::forward`] and [`Actor::vjp`] (or [`Actor::vjp_pre_tanh`]).
    pub fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let n = self.actor.num_params();
        let (params, obs) = x.split_at(n);
        let actor = Actor::from_params(self.actor.mlp().clone(), params.to_vec()).expect("length");
        let mut tape = ActorTape::new();
        actor.forward(obs, self.noise.as_deref(), &mut tape);
        let mut out = vec![0.0; x.len()];
        let (params_bar, obs_bar) = out.split_at_mut(n);
        let mut ws = ActorWorkspace::new();
        if self.through_tanh {
            actor.vjp(&tape, y_bar, Some(obs_bar), params_bar, &mut ws);
        } else {
            actor.vjp_pre_tanh(&tape, y_bar, Some(obs_bar), params_bar, &mut ws);
        }
        out
    }
}

impl GenericFunction for ActorFunction {
    fn input_dim(&self) -> usize {
        self.actor.num_params() + self.batch * self.actor.obs_dim()
    }
    fn output_dim(&self) -> usize {
        self.batch * self.actor.act_dim()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (params, obs) = x.split_at(self.actor.num_params());
        let noise = self.noise.as_deref();
        if self.through_tanh {
            self.actor.forward_generic(params, obs, noise)
        } else {
            self.actor.pre_tanh_generic(params, obs, noise)
        }
    }
}

/// x = [φ | obs (batch×obs_dim)] ↦ V_φ(obs) (batch values).
pub struct CriticFunction {
    critic: Critic,
    batch: usize,
}

impl CriticFunction {
    /// The critic with network `mlp` (one output) on `batch` observations.
    pub fn new(mlp: Mlp, batch: usize) -> Self {
        let params = vec![0.0; mlp.num_params()];
        CriticFunction {
            critic: Critic::from_params(mlp, params).expect("one output"),
            batch,
        }
    }
    /// A random point [φ | obs].
    pub fn random_point<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let mut x = random_mlp_params(self.critic.mlp(), rng);
        x.extend(standard_normal_vec(rng, self.batch * self.critic.obs_dim()));
        x
    }
    /// [`kink_distance`] of the pass at x.
    pub fn kink_distance(&self, x: &[f64]) -> f64 {
        MlpFunction::new(self.critic.mlp().clone(), self.batch).kink_distance(x)
    }
    /// [φ̄ | obs̄] from [`Critic::forward`] and [`Critic::vjp`].
    pub fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let n = self.critic.num_params();
        let (params, obs) = x.split_at(n);
        let critic =
            Critic::from_params(self.critic.mlp().clone(), params.to_vec()).expect("length");
        let mut tape = MlpTape::new();
        critic.forward(obs, &mut tape);
        let mut out = vec![0.0; x.len()];
        let (params_bar, obs_bar) = out.split_at_mut(n);
        critic.vjp(
            &tape,
            y_bar,
            Some(obs_bar),
            params_bar,
            &mut MlpWorkspace::new(),
        );
        out
    }
}

impl GenericFunction for CriticFunction {
    fn input_dim(&self) -> usize {
        self.critic.num_params() + self.batch * self.critic.obs_dim()
    }
    fn output_dim(&self) -> usize {
        self.batch
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (params, obs) = x.split_at(self.critic.num_params());
        self.critic.forward_generic(params, obs)
    }
}

/// The nn layer's entries in `shac check`: the MLP, actor (through tanh and before it)
/// and critic adjoints on small random networks, against both oracles.
pub fn selfchecks() -> Vec<NamedCheck> {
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
