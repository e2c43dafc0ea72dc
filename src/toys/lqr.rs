//! A short linear-quadratic rollout under a linear policy: the smooth test of the policy-form
//! ZoBG (Suh et al. 2022, §5, `examples/linear_system`, at a small size).

use nalgebra::RealField;
use shac_oracles::GenericFunction;

use crate::scalar::{c, Real};

/// x_{t+1} = A x_t + B u_t with u_t = K x_t + w_t, cost
/// V(x₀, w, K) = Σ_{t<H} (x_tᵀ Q x_t + u_tᵀ R u_t) + x_Hᵀ Q_f x_H, with diagonal Q, R, Q_f.
/// The policy parameters θ = K (m × n, row-major); D_θπ(x)ᵀ c = c xᵀ.
#[derive(Debug, Clone)]
pub struct LinearQuadratic {
    /// n, the state dimension.
    pub n: usize,
    /// m, the control dimension.
    pub m: usize,
    /// A (n × n, row-major).
    pub a: Vec<f64>,
    /// B (n × m, row-major).
    pub b: Vec<f64>,
    /// diag Q.
    pub q: Vec<f64>,
    /// diag R.
    pub r: Vec<f64>,
    /// diag Q_f.
    pub q_final: Vec<f64>,
    /// H, the number of steps.
    pub horizon: usize,
}

/// ∇V with respect to the policy and the noise.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrGradient {
    /// ∂V/∂K (m × n, row-major).
    pub policy: Vec<f64>,
    /// ∂V/∂w_t, time-major (H × m).
    pub noise: Vec<f64>,
}

impl LinearQuadratic {
    /// A lightly damped 2-D double integrator with one control, H = 5:
    /// A = [[1, 0.1], [0, 0.95]], B = [0, 0.1]ᵀ, Q = I, R = 0.1, Q_f = 10·I.
    pub fn example() -> Self {
        LinearQuadratic {
            n: 2,
            m: 1,
            a: vec![1.0, 0.1, 0.0, 0.95],
            b: vec![0.0, 0.1],
            q: vec![1.0, 1.0],
            r: vec![0.1],
            q_final: vec![10.0, 10.0],
            horizon: 5,
        }
    }

    /// The number of policy parameters, m·n.
    pub fn policy_dim(&self) -> usize {
        self.m * self.n
    }

    /// The states x₀ … x_H and controls u₀ … u_{H−1}, and the cost V, generic over the scalar.
    /// `noise` is time-major (H × m).
    pub fn rollout<T: Real>(&self, policy: &[T], x0: &[T], noise: &[T]) -> (Vec<Vec<T>>, Vec<Vec<T>>, T) {
        let (n, m) = (self.n, self.m);
        let mut states = vec![x0.to_vec()];
        let mut controls = Vec::with_capacity(self.horizon);
        let mut cost = T::zero();
        for t in 0..self.horizon {
            let x = &states[t];
            let u: Vec<T> = (0..m)
                .map(|i| (0..n).fold(noise[t * m + i], |acc, j| acc + policy[i * n + j] * x[j]))
                .collect();
            cost += weighted_square(&self.q, x) + weighted_square(&self.r, &u);
            let next: Vec<T> = (0..n)
                .map(|i| {
                    let ax = (0..n).fold(T::zero(), |acc, j| acc + c::<T>(self.a[i * n + j]) * x[j]);
                    (0..m).fold(ax, |acc, j| acc + c::<T>(self.b[i * m + j]) * u[j])
                })
                .collect();
            controls.push(u);
            states.push(next);
        }
        cost += weighted_square(&self.q_final, &states[self.horizon]);
        (states, controls, cost)
    }

    /// V(x₀, w, K).
    pub fn cost(&self, policy: &[f64], x0: &[f64], noise: &[f64]) -> f64 {
        self.rollout(policy, x0, noise).2
    }

    /// The reverse sweep: λ_H = 2Q_f x_H; for t = H−1 … 0, ū_t = 2R u_t + Bᵀλ_{t+1} (= ∂V/∂w_t),
    /// K̄ += ū_t x_tᵀ, λ_t = 2Q x_t + Aᵀλ_{t+1} + Kᵀū_t.
    pub fn gradient(&self, policy: &[f64], x0: &[f64], noise: &[f64]) -> LqrGradient {
        let (n, m) = (self.n, self.m);
        let (states, controls, _) = self.rollout(policy, x0, noise);
        let mut lam: Vec<f64> = (0..n).map(|j| 2.0 * self.q_final[j] * states[self.horizon][j]).collect();
        let mut d_policy = vec![0.0; m * n];
        let mut d_noise = vec![0.0; self.horizon * m];
        for t in (0..self.horizon).rev() {
            let (x, u) = (&states[t], &controls[t]);
            let u_bar: Vec<f64> = (0..m)
                .map(|i| 2.0 * self.r[i] * u[i] + (0..n).map(|k| self.b[k * m + i] * lam[k]).sum::<f64>())
                .collect();
            for i in 0..m {
                d_noise[t * m + i] = u_bar[i];
                for j in 0..n {
                    d_policy[i * n + j] += u_bar[i] * x[j];
                }
            }
            lam = (0..n)
                .map(|j| {
                    let at_lam: f64 = (0..n).map(|k| self.a[k * n + j] * lam[k]).sum();
                    let kt_u: f64 = (0..m).map(|i| policy[i * n + j] * u_bar[i]).sum();
                    2.0 * self.q[j] * x[j] + at_lam + kt_u
                })
                .collect();
        }
        LqrGradient { policy: d_policy, noise: d_noise }
    }

    /// The policy VJP along the rollout: Σ_t D_Kπ(x_t)ᵀ c_t = Σ_t c_t x_tᵀ (m × n, row-major),
    /// with x_t the states of the rollout with this noise, `cotangents` time-major (H × m).
    pub fn policy_vjp(&self, policy: &[f64], x0: &[f64], noise: &[f64], cotangents: &[f64]) -> Vec<f64> {
        let (states, _, _) = self.rollout(policy, x0, noise);
        let (n, m) = (self.n, self.m);
        let mut out = vec![0.0; m * n];
        for t in 0..self.horizon {
            for i in 0..m {
                for j in 0..n {
                    out[i * n + j] += cotangents[t * m + i] * states[t][j];
                }
            }
        }
        out
    }

    /// (K, w) ↦ [V(x₀, w, K)] at a fixed x₀, for the oracles.
    pub fn as_function(&self, x0: Vec<f64>) -> LqrFunction<'_> {
        LqrFunction { lqr: self, x0 }
    }
}

/// vᵀ diag(w) v.
fn weighted_square<T: Real>(w: &[f64], v: &[T]) -> T {
    w.iter().zip(v).fold(T::zero(), |acc, (wi, vi)| acc + c::<T>(*wi) * *vi * *vi)
}

/// [`LinearQuadratic::as_function`]: inputs \[K (m·n), w (H·m)\], output \[V\].
pub struct LqrFunction<'a> {
    lqr: &'a LinearQuadratic,
    x0: Vec<f64>,
}

impl LqrFunction<'_> {
    /// Jᵀȳ = ȳ·[∂V/∂K, ∂V/∂w].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let k = self.lqr.policy_dim();
        let g = self.lqr.gradient(&x[..k], &self.x0, &x[k..]);
        g.policy.into_iter().chain(g.noise).map(|v| v * ybar[0]).collect()
    }
}

impl GenericFunction for LqrFunction<'_> {
    fn input_dim(&self) -> usize {
        self.lqr.policy_dim() + self.lqr.horizon * self.lqr.m
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let k = self.lqr.policy_dim();
        let x0: Vec<T> = self.x0.iter().map(|v| c::<T>(*v)).collect();
        vec![self.lqr.rollout(&x[..k], &x0, &x[k..]).2]
    }
}
