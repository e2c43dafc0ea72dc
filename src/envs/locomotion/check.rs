//! The observation and reward of a task as one vector function for the gradient oracles, and
//! the self-checks `shac check` runs on it.

use rand::RngExt;

use super::{Locomotion, StateDims};

/// [q, q̇, a] ↦ [observation, reward] of one task.
pub struct ObsReward(pub Locomotion);

impl ObsReward {
    fn split<'a, T>(&self, x: &'a [T]) -> (&'a [T], &'a [T], &'a [T]) {
        self.0.dims().split(x)
    }

    /// The adjoint: Jᵀȳ from the hand-written observation and reward adjoints.
    pub fn vjp(&self, x: &[f64], yb: &[f64]) -> Vec<f64> {
        let (q, qd, a) = self.split(x);
        let od = self.0.obs_dim();
        let o = self.0.observation_vjp(q, qd, a, &yb[..od]);
        let r = self.0.reward_vjp(q, qd, a, yb[od]);
        let add = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(p, q)| p + q).collect::<Vec<_>>();
        [add(&o.q, &r.q), add(&o.qd, &r.qd), add(&o.action, &r.action)].concat()
    }
}

impl shac_oracles::GenericFunction for ObsReward {
    fn input_dim(&self) -> usize {
        self.0.dims().state()
    }
    fn output_dim(&self) -> usize {
        self.0.obs_dim() + 1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (q, qd, a) = self.split(x);
        let mut y = self.0.observation(q, qd, a);
        y.push(self.0.reward(q, qd, a));
        y
    }
}

/// The dot-product test of [`ObsReward`] at a random input: positions ±2 m, velocities ±5,
/// actions ±1 (continuous draws, so no input sits on a kink of the height clips).
fn run(task: Locomotion, rng: &mut rand_chacha::ChaCha8Rng, opts: &shac_oracles::check::DotOptions) -> Result<shac_oracles::check::DotProductReport, shac_oracles::check::CheckFailure> {
    let f = ObsReward(task);
    let StateDims { nq, nv, act: na } = task.dims();
    let mut x: Vec<f64> = (0..nq).map(|_| rng.random_range(-2.0..2.0)).collect();
    x.extend((0..nv).map(|_| rng.random_range(-5.0..5.0)));
    x.extend((0..na).map(|_| rng.random_range(-1.0..1.0)));
    shac_oracles::check::dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
}

/// One check per task: observation and reward adjoints against both oracles.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use shac_oracles::NamedCheck;
    vec![
        NamedCheck { name: "locomotion: Hopper observation + reward VJP", run: |r, o| run(Locomotion::Hopper, r, o) },
        NamedCheck { name: "locomotion: Cheetah observation + reward VJP", run: |r, o| run(Locomotion::Cheetah, r, o) },
        NamedCheck { name: "locomotion: Ant observation + reward VJP", run: |r, o| run(Locomotion::Ant, r, o) },
        NamedCheck { name: "locomotion: Humanoid observation + reward VJP", run: |r, o| run(Locomotion::Humanoid, r, o) },
    ]
}
