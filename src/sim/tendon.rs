//! Fixed tendons (MuJoCo's `<tendon><fixed>`; MuJoCo documentation, "Modeling → Tendons";
//! `mj_tendon` and the tendon spring-dampers of `mj_passive` in engine_core_smooth.c and
//! engine_passive.c): a length that is a linear combination of joint positions,
//!
//!   L(q) = Σᵢ cᵢ qᵢ,   L̇ = Σᵢ cᵢ q̇ᵢ,
//!
//! and a spring-damper along it with MuJoCo's dead band [L₋, L₊] (`springlength`): the force
//!
//!   F = k (L₊ − L) if L > L₊,  k (L₋ − L) if L < L₋,  0 between;  minus d·L̇,
//!
//! acting on each dof as τᵢ = cᵢ F (the tendon Jacobian is ∂L/∂q = c). The spring is piecewise
//! linear with kinks at L₋ and L₊ (a single point, C⁰ there, when L₋ = L₊, MuJoCo's default).

use super::model::Model;
use crate::scalar::{c, Real};

/// One fixed tendon.
#[derive(Clone, Debug, PartialEq)]
pub struct Tendon {
    /// Name, from the model file (may be empty).
    pub name: String,
    /// (dof, coefficient cᵢ) per joint; hinge and slide joints only, so a dof is a q index
    /// offset: `q_index` is the joint's position coordinate.
    pub joints: Vec<TendonJoint>,
    /// Stiffness k (N/m, or N·m/rad for a tendon of hinges).
    pub stiffness: f64,
    /// Damping d (N·s/m).
    pub damping: f64,
    /// The spring's dead band [L₋, L₊] (MuJoCo's `tendon_lengthspring`).
    pub lengthspring: (f64, f64),
    /// Length limits (`range`, when `limited`), held for limit handling like a joint's.
    pub range: Option<(f64, f64)>,
}

/// One term cᵢ qᵢ of a fixed tendon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TendonJoint {
    /// The joint's position coordinate in q.
    pub q_index: usize,
    /// The joint's dof in q̇.
    pub dof: usize,
    /// cᵢ.
    pub coef: f64,
}

impl Tendon {
    /// L(q) = Σ cᵢ qᵢ.
    pub fn length<T: Real>(&self, q: &[T]) -> T {
        self.joints.iter().fold(T::zero(), |acc, j| acc + c::<T>(j.coef) * q[j.q_index])
    }

    /// L̇ = Σ cᵢ q̇ᵢ.
    pub fn velocity<T: Real>(&self, qd: &[T]) -> T {
        self.joints.iter().fold(T::zero(), |acc, j| acc + c::<T>(j.coef) * qd[j.dof])
    }

    /// The spring-damper force F(L, L̇) along the tendon (module docs).
    pub fn force<T: Real>(&self, length: T, velocity: T) -> T {
        let (lo, hi) = self.lengthspring;
        let k = c::<T>(self.stiffness);
        let spring = if length > c(hi) {
            k * (c::<T>(hi) - length)
        } else if length < c(lo) {
            k * (c::<T>(lo) - length)
        } else {
            T::zero()
        };
        spring - c::<T>(self.damping) * velocity
    }

    /// ∂F/∂L (the spring's slope: −k outside the dead band, 0 inside) and ∂F/∂L̇ = −d.
    fn force_derivatives(&self, length: f64) -> (f64, f64) {
        let (lo, hi) = self.lengthspring;
        let dl = if length > hi || length < lo { -self.stiffness } else { 0.0 };
        (dl, -self.damping)
    }
}

/// Adds every tendon's spring-damper force, τᵢ += cᵢ F (module docs), into `qfrc`.
pub fn add_tendon_forces<T: Real>(model: &Model, q: &[T], qd: &[T], qfrc: &mut [T]) {
    for t in model.tendons.iter().filter(|t| t.stiffness != 0.0 || t.damping != 0.0) {
        let f = t.force(t.length(q), t.velocity(qd));
        for j in &t.joints {
            qfrc[j.dof] += c::<T>(j.coef) * f;
        }
    }
}

/// Adjoint of [`add_tendon_forces`]: with τ̄ = `qfrc_bar`, F̄ = Σ cᵢ τ̄ᵢ, and
/// q̄ᵢ += cᵢ ∂F/∂L F̄, q̇̄ᵢ += cᵢ ∂F/∂L̇ F̄.
pub fn add_tendon_forces_vjp(model: &Model, q: &[f64], qfrc_bar: &[f64], q_bar: &mut [f64], qd_bar: &mut [f64]) {
    for t in model.tendons.iter().filter(|t| t.stiffness != 0.0 || t.damping != 0.0) {
        let f_bar: f64 = t.joints.iter().map(|j| j.coef * qfrc_bar[j.dof]).sum();
        let (dl, dv) = t.force_derivatives(t.length(q));
        for j in &t.joints {
            q_bar[j.q_index] += j.coef * dl * f_bar;
            qd_bar[j.dof] += j.coef * dv * f_bar;
        }
    }
}
