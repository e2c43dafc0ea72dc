//! CartPole swing-up (DiffRL's `envs/cartpole_swing_up.py` on dflex) in closed form.
//!
//! A cart slides along world x; a pole hinges on it about world y, z up. Coordinates
//! q = (x, θ): θ = 0 is the pole pointing **up**, and the pole's direction is (sin θ, 0, cos θ).
//! State s = (x, θ, ẋ, θ̇).
//!
//! Model, as the reference builds it from `cartpole.urdf` (URDF inertials ignored, masses from
//! the collision boxes at density 1000):
//! - cart mass M = 1000·0.5·0.5·0.2 = 50 kg; pole mass m = 1000·0.05·0.05·1.0 = 2.5 kg, its
//!   centre of mass l = 0.5 m along the pole, its inertia about the hinge axis through the COM
//!   I = m(0.05² + 1.0²)/12 (a 0.05×0.05×1.0 box);
//! - armature 0.01 on both dofs, added to the mass-matrix diagonal (dflex's `eval_rigid_mass`);
//! - viscous damping (joint damping 0 + the always-on limit_kd 1.0, dflex's `jcalc_tau`; see
//!   docs/deviations.md) on both dofs;
//! - limit springs limit_ke = 100 outside [−4, 4] m (cart) and [−1000, 1000] rad (pole, the
//!   default for a continuous joint);
//! - actuation τ_x = 1000·clip(a, −1, 1) N;
//! - gravity 9.81 m/s².
//!
//! Equations of motion (Lagrange): H(θ)·q̈ = b(q, q̇, a), with
//!   H = [[M + m + arm, m l cos θ], [m l cos θ, I + m l² + arm]],
//!   b_x = 1000·clip(a) − d·ẋ + f_lim(x) + m l sin θ · θ̇²,
//!   b_θ = −d·θ̇ + f_lim(θ) + m g l sin θ.
//!
//! Integration: 4 substeps of h = 1/240 s, semi-implicit Euler q̇ ← q̇ + h q̈, q ← q + h q̇
//! (dflex's `jcalc_integrate`). The reference rebuilds the mass matrix only every MM_caching_frequency = 4 substeps,
//! counted within one control step, so **H is evaluated once per control step, at the state the
//! step starts from, and reused by all four substeps**; b is re-evaluated every substep.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::action::clip_unit;
use super::task::{StepCotangents, Task};
use crate::scalar::{c, re, Real};

/// Cart mass M, kg.
pub const CART_MASS: f64 = 50.0;
/// Pole mass m, kg.
pub const POLE_MASS: f64 = 2.5;
/// Distance l from the hinge to the pole's centre of mass, m.
pub const POLE_COM: f64 = 0.5;
/// Pole inertia about its COM around the hinge axis, kg·m²: m(0.05² + 1²)/12.
pub const POLE_INERTIA: f64 = POLE_MASS * (0.05 * 0.05 + 1.0) / 12.0;
/// Armature added to both diagonal entries of H, kg (cart) and kg·m² (pole).
pub const ARMATURE: f64 = 0.01;
/// Viscous damping on each dof: joint damping 0 + always-on limit_kd 1.0 (N·s/m, N·m·s/rad).
pub const DAMPING: f64 = 1.0;
/// Joint-limit spring stiffness limit_ke (N/m, N·m/rad).
pub const LIMIT_KE: f64 = 100.0;
/// Cart position limit, m.
pub const CART_LIMIT: f64 = 4.0;
/// Pole angle limit of a continuous joint, rad.
pub const POLE_LIMIT: f64 = 1000.0;
/// Actuation strength, N per unit action.
pub const ACTION_STRENGTH: f64 = 1000.0;
/// Gravity, m/s².
pub const GRAVITY: f64 = 9.81;
/// Control step, s.
pub const DT: f64 = 1.0 / 60.0;
/// Substeps per control step.
pub const SUBSTEPS: usize = 4;
/// Episode length, control steps (4 s).
pub const EPISODE_LENGTH: usize = 240;

/// The CartPole swing-up task.
#[derive(Clone, Debug, Default)]
pub struct CartPole;

/// f_lim(q) = ke·(lo − q) below lo, ke·(hi − q) above hi, else 0 (dflex's `jcalc_tau`); returns the force and
/// its derivative ∂f/∂q.
fn limit_force<T: Real>(q: T, limit: f64) -> (T, f64) {
    if re(q) < -limit {
        (c::<T>(LIMIT_KE) * (c::<T>(-limit) - q), -LIMIT_KE)
    } else if re(q) > limit {
        (c::<T>(LIMIT_KE) * (c::<T>(limit) - q), -LIMIT_KE)
    } else {
        (c(0.0), 0.0)
    }
}

/// The joint-space mass matrix H(θ) = [[M+m+arm, m l cos θ], [m l cos θ, I+m l²+arm]] as
/// (H₀₀, H₀₁, H₁₁).
fn mass_matrix<T: Real>(theta: T) -> (T, T, T) {
    let h00 = c::<T>(CART_MASS + POLE_MASS + ARMATURE);
    let h01 = c::<T>(POLE_MASS * POLE_COM) * theta.cos();
    let h11 = c::<T>(POLE_INERTIA + POLE_MASS * POLE_COM * POLE_COM + ARMATURE);
    (h00, h01, h11)
}

/// y = H⁻¹·b for the symmetric 2×2 H = (h00, h01, h11).
fn solve_sym2<T: Real>(h: (T, T, T), b: [T; 2]) -> [T; 2] {
    let det = h.0 * h.2 - h.1 * h.1;
    [(h.2 * b[0] - h.1 * b[1]) / det, (h.0 * b[1] - h.1 * b[0]) / det]
}

/// b(q, q̇, a): actuation, damping, limits, minus Coriolis and gravity (see the module doc).
fn generalized_force<T: Real>(q: [T; 2], qd: [T; 2], action: T) -> [T; 2] {
    let ml = c::<T>(POLE_MASS * POLE_COM);
    let (u, _) = clip_unit(action);
    let (fx, _) = limit_force(q[0], CART_LIMIT);
    let (ft, _) = limit_force(q[1], POLE_LIMIT);
    let s = q[1].sin();
    [
        c::<T>(ACTION_STRENGTH) * u - c::<T>(DAMPING) * qd[0] + fx + ml * s * qd[1] * qd[1],
        -c::<T>(DAMPING) * qd[1] + ft + ml * c::<T>(GRAVITY) * s,
    ]
}

/// θ wrapped to [−π, π] by atan2(sin θ, cos θ), as the reference's reward does.
fn wrapped_angle<T: Real>(theta: T) -> T {
    theta.sin().atan2(theta.cos())
}

/// The control step (module doc): SUBSTEPS semi-implicit Euler substeps of h = DT/SUBSTEPS
/// with H frozen at the step's start; `visit` sees the positions q at the start of every
/// substep. Returns (x, θ, ẋ, θ̇) at the end.
fn integrate_substeps<T: Real>(state: &[T], action: &[T], mut visit: impl FnMut([T; 2])) -> Vec<T> {
    let h = c::<T>(DT / SUBSTEPS as f64);
    let mm = mass_matrix(state[1]);
    let mut q = [state[0], state[1]];
    let mut qd = [state[2], state[3]];
    for _ in 0..SUBSTEPS {
        visit(q);
        let qdd = solve_sym2(mm, generalized_force(q, qd, action[0]));
        for j in 0..2 {
            qd[j] += h * qdd[j];
            q[j] += h * qd[j];
        }
    }
    vec![q[0], q[1], qd[0], qd[1]]
}

/// The side of a limit ±limit that q lies on: −1 below, 0 inside, 1 above.
fn limit_side(q: f64, limit: f64) -> i8 {
    if q < -limit {
        -1
    } else if q > limit {
        1
    } else {
        0
    }
}

impl CartPole {
    /// Where one control step is not differentiable: whether the action is clipped (|a| > 1),
    /// then, at the start of every substep, the side of the cart limit ±4 m and of the pole
    /// limit ±1000 rad that q lies on (−1 below, 0 inside, 1 above). Two inputs with the same
    /// signature lie in one smooth piece of the step, so a finite-difference stencil between
    /// them measures its derivative (the property tests pick their directions this way).
    pub fn kink_signature(&self, state: &[f64], action: &[f64]) -> Vec<i8> {
        let mut sig = vec![limit_side(action[0], 1.0)];
        integrate_substeps(state, action, |q| sig.extend([limit_side(q[0], CART_LIMIT), limit_side(q[1], POLE_LIMIT)]));
        sig
    }
}

impl Task for CartPole {
    fn name(&self) -> &'static str {
        super::registry::TaskKind::CartPole.name()
    }
    fn state_dim(&self) -> usize {
        4
    }
    fn obs_dim(&self) -> usize {
        5
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn episode_length(&self) -> usize {
        EPISODE_LENGTH
    }

    /// Nominal (x, θ, ẋ, θ̇) = (0, −π, 0, 0), hanging down; with `stochastic`,
    /// x, θ += π(U − ½) and ẋ, θ̇ += ½(U − ½), U ~ U[0, 1) (`cartpole_swing_up.py`, `reset`).
    fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64> {
        let mut s = vec![0.0, -std::f64::consts::PI, 0.0, 0.0];
        if stochastic {
            for v in &mut s[..2] {
                *v += std::f64::consts::PI * (rng.random::<f64>() - 0.5);
            }
            for v in &mut s[2..] {
                *v += 0.5 * (rng.random::<f64>() - 0.5);
            }
        }
        s
    }

    /// Four semi-implicit Euler substeps with H frozen at the step's start (module doc).
    fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T> {
        integrate_substeps(state, action, |_| ())
    }

    /// o = [x, ẋ, sin θ, cos θ, θ̇].
    fn observation<T: Real>(&self, s: &[T]) -> Vec<T> {
        vec![s[0], s[2], s[1].sin(), s[1].cos(), s[3]]
    }

    /// r = −θ_w² − 0.1 θ̇² − 0.05 x² − 0.1 ẋ², θ_w = atan2(sin θ, cos θ); no action cost.
    fn reward<T: Real>(&self, s: &[T], _action: &[T]) -> T {
        let w = wrapped_angle(s[1]);
        -(w * w) - c::<T>(0.1) * s[3] * s[3] - c::<T>(0.05) * s[0] * s[0] - c::<T>(0.1) * s[2] * s[2]
    }

    fn terminated(&self, _next_state: &[f64]) -> bool {
        false
    }

    /// The reverse recomputes the four substeps (cheaper than storing them).
    type Tape = ();

    fn dynamics_taped(&self, state: &[f64], action: &[f64]) -> (Vec<f64>, ()) {
        (self.dynamics(state, action), ())
    }

    fn step_vjp_taped(
        &self,
        _tape: &(),
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> Option<StepCotangents> {
        let h = DT / SUBSTEPS as f64;
        let ml = POLE_MASS * POLE_COM;
        let theta0 = state[1];
        let mm = mass_matrix(theta0);
        // Forward, keeping each substep's start (q, q̇) and its q̈.
        let mut tape = Vec::with_capacity(SUBSTEPS);
        let mut q = [state[0], state[1]];
        let mut qd = [state[2], state[3]];
        for _ in 0..SUBSTEPS {
            let qdd = solve_sym2(mm, generalized_force(q, qd, action[0]));
            tape.push((q, qd, qdd));
            for j in 0..2 {
                qd[j] += h * qdd[j];
                q[j] += h * qd[j];
            }
        }
        // Cotangent of s' from the state, observation and reward outputs.
        let (x, th, xd, thd) = (q[0], q[1], qd[0], qd[1]);
        let w = wrapped_angle(th);
        let mut qb = [
            next_state_bar[0] + obs_bar[0] - 0.1 * x * reward_bar,
            next_state_bar[1] + obs_bar[2] * th.cos() - obs_bar[3] * th.sin() - 2.0 * w * reward_bar,
        ];
        let mut qdb = [
            next_state_bar[2] + obs_bar[1] - 0.2 * xd * reward_bar,
            next_state_bar[3] + obs_bar[4] - 0.2 * thd * reward_bar,
        ];
        let mut theta0_bar = 0.0;
        let mut action_bar = 0.0;
        let (_, du) = clip_unit(action[0]);
        for &(q, qd, qdd) in tape.iter().rev() {
            // q' = q + h q̇'  ⇒  q̄ passes, q̄d' += h q̄.
            for j in 0..2 {
                qdb[j] += h * qb[j];
            }
            // q̇' = q̇ + h q̈  ⇒  q̈̄ = h q̄d'.
            let qdd_bar = [h * qdb[0], h * qdb[1]];
            // q̈ = H⁻¹ b  ⇒  b̄ = H⁻¹ q̈̄, H̄ = −b̄ q̈ᵀ; only H₀₁ = H₁₀ = m l cos θ₀ depends on θ₀.
            let bb = solve_sym2(mm, qdd_bar);
            let h01_bar = -(bb[0] * qdd[1] + bb[1] * qdd[0]);
            theta0_bar += h01_bar * (-ml * theta0.sin());
            // b(q, q̇, a).
            let (s, co) = (q[1].sin(), q[1].cos());
            let (_, dfx) = limit_force(q[0], CART_LIMIT);
            let (_, dft) = limit_force(q[1], POLE_LIMIT);
            qb[0] += bb[0] * dfx;
            qb[1] += bb[0] * ml * co * qd[1] * qd[1] + bb[1] * (dft + ml * GRAVITY * co);
            qdb[0] += -DAMPING * bb[0];
            qdb[1] += bb[0] * 2.0 * ml * s * qd[1] - DAMPING * bb[1];
            action_bar += bb[0] * ACTION_STRENGTH * du;
        }
        qb[1] += theta0_bar;
        Some(StepCotangents { state: vec![qb[0], qb[1], qdb[0], qdb[1]], action: vec![action_bar] })
    }
}
