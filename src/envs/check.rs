//! The environments' oracle adaptors and their entries in `shac check`: K chained steps of a
//! task as one [`GenericFunction`] ([`StepChain`]), CartPole's steps, the locomotion tasks'
//! observation and reward ([`super::locomotion::check`]) and the muscle humanoid's.

use nalgebra::Vector3;
use rand::RngExt;
use shac_oracles::check::dot_product_test_random;
use shac_oracles::{GenericFunction, NamedCheck};

use super::cartpole::CartPole;
use super::snu_humanoid::{muscle_activations, muscle_activations_vjp, observation, observation_dim, observation_vjp, reward, reward_vjp, START_HEIGHT};
use super::task::Task;

/// The environment layer's entries in `shac check`, CartPole first.
pub fn selfchecks() -> Vec<NamedCheck> {
    let mut checks = cartpole_checks();
    checks.extend(super::locomotion::check::selfchecks());
    checks.extend(snu_humanoid_checks());
    checks
}

/// K consecutive steps of `task` chained into one vector function for the oracles (not a
/// training window, which is `train::rollout`): each step maps [sₜ, aₜ] ↦ [sₜ₊₁, oₜ₊₁, rₜ];
/// input [s₀, a₀, …, a_{K−1}], output [s₁, o₁, r₀, …, s_K, o_K, r_{K−1}].
pub struct StepChain<'a, K: Task> {
    /// The task.
    pub task: &'a K,
    /// K, the number of steps.
    pub steps: usize,
}

impl<K: Task> StepChain<'_, K> {
    /// Length of one step's output block [s, o, r].
    fn block(&self) -> usize {
        self.task.state_dim() + self.task.obs_dim() + 1
    }

    /// The adjoint of [`StepChain`]: chains [`Task::step_vjp`] backwards over the K steps.
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (sd, ad, od) = (self.task.state_dim(), self.task.act_dim(), self.task.obs_dim());
        let mut states = vec![x[..sd].to_vec()];
        for k in 0..self.steps {
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            let next = self.task.dynamics(&states[k], a);
            states.push(next);
        }
        let mut xbar = vec![0.0; x.len()];
        let mut sbar = vec![0.0; sd];
        for k in (0..self.steps).rev() {
            let out = &ybar[k * self.block()..(k + 1) * self.block()];
            let next_bar: Vec<f64> = out[..sd].iter().zip(&sbar).map(|(a, b)| a + b).collect();
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            let cot = self.task.step_vjp(&states[k], a, &next_bar, &out[sd..sd + od], out[sd + od]).unwrap_or_else(|| {
                panic!("{} step {k} of {} failed: no derivative to check", self.task.name(), self.steps)
            });
            xbar[sd + k * ad..sd + (k + 1) * ad].copy_from_slice(&cot.action);
            sbar = cot.state;
        }
        xbar[..sd].copy_from_slice(&sbar);
        xbar
    }
}

impl<K: Task> GenericFunction for StepChain<'_, K> {
    fn input_dim(&self) -> usize {
        self.task.state_dim() + self.steps * self.task.act_dim()
    }
    fn output_dim(&self) -> usize {
        self.steps * self.block()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (sd, ad) = (self.task.state_dim(), self.task.act_dim());
        let mut s = x[..sd].to_vec();
        let mut y = Vec::with_capacity(self.output_dim());
        for k in 0..self.steps {
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            s = self.task.dynamics(&s, a);
            y.extend_from_slice(&s);
            y.extend(self.task.observation(&s));
            y.push(self.task.reward(&s, a));
        }
        y
    }
}

/// CartPole's entry: three chained CartPole steps (dynamics,
/// observation, reward) and their reverse, against both oracles.
fn cartpole_checks() -> Vec<NamedCheck> {
    vec![NamedCheck {
        name: "envs: CartPole 3-step rollout (state, observation, reward) VJP",
        run: |rng, opts| {
            let f = StepChain { task: &CartPole, steps: 3 };
            // Random states (cart within its limits, any pole angle) and actions inside the clip.
            let x = vec![
                rng.random_range(-3.5..3.5),
                rng.random_range(-7.0..7.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(-0.95..0.95),
                rng.random_range(-0.95..0.95),
                rng.random_range(-0.95..0.95),
            ];
            dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
        },
    }]
}

/// The muscle humanoid's entries: the observation (reference layout, nq 29, nv 24) and
/// the reward with the activation map, against both oracles.
fn snu_humanoid_checks() -> Vec<NamedCheck> {
    const NQ: usize = 29;
    const NV: usize = 24;
    /// x = (q, q̇) ↦ observation (start at the origin, height 1).
    struct Obs;
    impl GenericFunction for Obs {
        fn input_dim(&self) -> usize {
            NQ + NV
        }
        fn output_dim(&self) -> usize {
            observation_dim(NQ, NV)
        }
        fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            observation(&x[..NQ], &x[NQ..], &Vector3::new(0.0, 0.0, START_HEIGHT))
        }
    }
    /// x = (obs (53), u (8)) ↦ r(obs, α(u)).
    struct Rew;
    impl GenericFunction for Rew {
        fn input_dim(&self) -> usize {
            61
        }
        fn output_dim(&self) -> usize {
            1
        }
        fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            vec![reward(&x[..53], &muscle_activations(&x[53..]))]
        }
    }
    vec![
        NamedCheck {
            name: "envs::snu_humanoid: 53-value observation VJP",
            run: |rng, opts| {
                let mut x: Vec<f64> = (0..NQ + NV).map(|_| rng.random_range(-2.0..2.0)).collect();
                x[3] = 2.5 + x[3].abs(); // pelvis quaternion away from zero norm
                let start = Vector3::new(0.0, 0.0, START_HEIGHT);
                let vjp = |x: &[f64], yb: &[f64]| {
                    let (qb, qdb) = observation_vjp(&x[..NQ], &x[NQ..], &start, yb);
                    [qb, qdb].concat()
                };
                dot_product_test_random(&Obs, vjp, &x, rng, opts)
            },
        },
        NamedCheck {
            name: "envs::snu_humanoid: reward with activation map VJP",
            run: |rng, opts| {
                // Excitations inside (−0.99, 0.99): the clip's kinks at ±1 are excluded.
                let mut x: Vec<f64> = (0..53).map(|_| rng.random_range(-3.0..3.0)).collect();
                x.extend((0..8).map(|_| rng.random_range(-0.99..0.99)));
                let vjp = |x: &[f64], yb: &[f64]| {
                    let alpha = muscle_activations(&x[53..]);
                    let (ob, ab) = reward_vjp(&x[..53], &alpha, yb[0]);
                    [ob, muscle_activations_vjp(&x[53..], &ab)].concat()
                };
                dot_product_test_random(&Rew, vjp, &x, rng, opts)
            },
        },
    ]
}
