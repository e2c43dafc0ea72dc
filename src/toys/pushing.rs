//! Pushing a box with a penalty-contact pusher ("curling"; Suh et al. 2022, §5;
//! alpha_gradient `examples/curling`).

use super::Objective;
use crate::scalar::{c, re, Real};

/// Two point masses m on a line: a pusher (x₁, driven by the force u) and a box (x₂). When the
/// gap x₂ − x₁ is below 1 they repel with the penalty force F = k·(1 − (x₂ − x₁)). Semi-implicit
/// Euler with velocity damping: v ← damping·v + (h/m)·force, then x ← x + h·v.
///
/// Open-loop trajectory optimisation over u₀…u_{T−1} (the parameter vector, dimension T):
///
///   f(u) = Σ_{t=0}^{T−1} [(s_{t+1} − s_g)ᵀQ(s_{t+1} − s_g) + R u_t²],   s = (x₁, x₂, v₁, v₂),
///
/// from s₀ = (0, 1, 0, 0) toward s_g = (1, 2, 0, 0), Q = diag(0.1, 10, 0.1, 0.1) (= Q_d, so the
/// last summand is the terminal cost), R = 1; Suh starts from uₜ = 0.1. Units: metres, seconds,
/// newtons, kilograms.
#[derive(Debug, Clone, Copy)]
pub struct Pushing {
    /// k, the contact stiffness (N/m).
    pub stiffness: f64,
    /// The velocity damping factor per step.
    pub damping: f64,
    /// h, the time step (s).
    pub dt: f64,
    /// T, the number of steps.
    pub horizon: usize,
    /// m, each body's mass (kg).
    pub mass: f64,
}

/// s₀.
const START: [f64; 4] = [0.0, 1.0, 0.0, 0.0];
/// s_g.
const GOAL: [f64; 4] = [1.0, 2.0, 0.0, 0.0];
/// diag Q = diag Q_d.
const STATE_WEIGHT: [f64; 4] = [0.1, 10.0, 0.1, 0.1];
/// R.
const CONTROL_WEIGHT: f64 = 1.0;

impl Pushing {
    /// The soft case: k = 10, damping 0.998, h = 0.005, T = 400, m = 0.1.
    pub fn soft() -> Self {
        Pushing { stiffness: 10.0, damping: 0.998, dt: 0.005, horizon: 400, mass: 0.1 }
    }

    /// The stiff case: k = 1000, damping 0.99, h = 0.005, T = 200, m = 0.1.
    pub fn stiff() -> Self {
        Pushing { stiffness: 1000.0, damping: 0.99, dt: 0.005, horizon: 200, mass: 0.1 }
    }

    /// The number of steps from s₀ for which, with controls in 0.1 ± 0.05, the stiff case's
    /// contact stays active with penetration ≥ 10⁻⁵ (it first separates at step 8 under
    /// uₜ = 0.1), so that the cost is smooth there.
    pub const STIFF_CONTACT_HELD: usize = 6;

    /// T controls uₜ = 0.1 + 0.05·U(−1, 1) around Suh's initial guess.
    pub fn controls_near_initial<R: rand::Rng + ?Sized>(horizon: usize, rng: &mut R) -> Vec<f64> {
        use rand::RngExt;
        (0..horizon).map(|_| 0.1 + 0.05 * rng.random_range(-1.0..1.0)).collect()
    }

    /// Controls near Suh's initial guess ([`Pushing::controls_near_initial`]) whose rollout keeps
    /// at least `margin` from every contact switch ([`Pushing::contact_margin`]): the first of
    /// up to 64 draws that does, or `None`. For the soft case about 79 % of draws qualify at
    /// margin 10⁻⁵; the stiff case's full horizon never does.
    pub fn controls_with_margin<R: rand::Rng + ?Sized>(&self, margin: f64, rng: &mut R) -> Option<Vec<f64>> {
        (0..64).map(|_| Self::controls_near_initial(self.horizon, rng)).find(|u| self.contact_margin(u) >= margin)
    }

    /// The distance to the nearest contact switch along the rollout under `u`:
    /// min_{1≤t<T} |1 − (x₂ − x₁)|(s_t) (s₀ does not depend on u). The cost is smooth in u on a
    /// neighbourhood whose size grows with this margin; gradient checks by finite differences
    /// need it well above the states' response to the difference step.
    pub fn contact_margin(&self, u: &[f64]) -> f64 {
        let (states, _) = self.rollout(u);
        states[1..u.len()].iter().map(|s| (1.0 - (s[1] - s[0])).abs()).fold(f64::INFINITY, f64::min)
    }

    /// Suh's initial controls, uₜ = 0.1.
    pub fn initial_controls(&self) -> Vec<f64> {
        vec![0.1; self.horizon]
    }

    /// One step s ↦ s′ under control u; returns s′ and whether the contact was active.
    fn step<T: Real>(&self, s: [T; 4], u: T) -> ([T; 4], bool) {
        let penetration = T::one() - (s[1] - s[0]);
        let active = re(penetration) > 0.0;
        let force = if active { c::<T>(self.stiffness) * penetration } else { T::zero() };
        let (damp, impulse) = (c::<T>(self.damping), c::<T>(self.dt / self.mass));
        let v1 = damp * s[2] + impulse * (u - force);
        let v2 = damp * s[3] + impulse * force;
        let h = c::<T>(self.dt);
        ([s[0] + h * v1, s[1] + h * v2, v1, v2], active)
    }

    /// The states s₀ … s_T and contact flags of the rollout under `u` (f64).
    fn rollout(&self, u: &[f64]) -> (Vec<[f64; 4]>, Vec<bool>) {
        let mut states = vec![START];
        let mut contacts = Vec::with_capacity(u.len());
        for &ut in u {
            let (next, active) = self.step(*states.last().unwrap(), ut);
            states.push(next);
            contacts.push(active);
        }
        (states, contacts)
    }
}

impl Objective for Pushing {
    fn dim(&self) -> usize {
        self.horizon
    }

    fn value<T: Real>(&self, u: &[T]) -> T {
        let mut s = START.map(c::<T>);
        let mut cost = T::zero();
        for &ut in u {
            s = self.step(s, ut).0;
            for i in 0..4 {
                let e = s[i] - c::<T>(GOAL[i]);
                cost += c::<T>(STATE_WEIGHT[i]) * e * e;
            }
            cost += c::<T>(CONTROL_WEIGHT) * ut * ut;
        }
        cost
    }

    /// The reverse sweep: with s̄_{t+1} = ∂f/∂s_{t+1} accumulated from the cost 2Q(s_{t+1} − s_g)
    /// and the later steps, the step's adjoint is V̄ᵢ = v̄ᵢ′ + h·x̄ᵢ′, ū_t = 2Ru_t + (h/m)V̄₁,
    /// F̄ = (h/m)(V̄₂ − V̄₁), v̄ᵢ = damping·V̄ᵢ, x̄ᵢ = x̄ᵢ′ plus, in contact, x̄₁ += kF̄, x̄₂ −= kF̄.
    fn gradient(&self, u: &[f64]) -> Vec<f64> {
        let (states, contacts) = self.rollout(u);
        let (h, impulse, k) = (self.dt, self.dt / self.mass, self.stiffness);
        let mut bar = [0.0; 4];
        let mut grad = vec![0.0; u.len()];
        for t in (0..u.len()).rev() {
            let s = states[t + 1];
            for i in 0..4 {
                bar[i] += 2.0 * STATE_WEIGHT[i] * (s[i] - GOAL[i]);
            }
            let (big_v1, big_v2) = (bar[2] + h * bar[0], bar[3] + h * bar[1]);
            grad[t] = 2.0 * CONTROL_WEIGHT * u[t] + impulse * big_v1;
            let force_bar = impulse * (big_v2 - big_v1);
            let (mut x1, mut x2) = (bar[0], bar[1]);
            if contacts[t] {
                x1 += k * force_bar;
                x2 -= k * force_bar;
            }
            bar = [x1, x2, self.damping * big_v1, self.damping * big_v2];
        }
        grad
    }
}
