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
//!
//! **Limits** (`range`, when `limited`) are penalties like a joint's (`sim::joint`): while L is
//! outside [lower, upper], F gains limit_ke·(bound − L) − limit_kd·L̇, and nothing inside. A
//! loaded model's `limit_ke` and `limit_kd` are 0, as for joints (MuJoCo enforces limits with
//! its constraint solver instead: docs/deviations.md); a task sets them. The branch is chosen
//! on the real part of L, so f64 and dual numbers take the same one; the force is continuous at
//! the bounds, with a kink there.

use super::model::Model;
use crate::scalar::{c, re, Real};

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
    /// Length limits [lower, upper] (`range`, when `limited`).
    pub range: Option<(f64, f64)>,
    /// Limit penalty stiffness (N/m, or N·m/rad for a tendon of hinges) while L is outside
    /// `range`, as [`crate::sim::model::Joint::limit_ke`]; 0 from the loader.
    pub limit_ke: f64,
    /// Limit penalty damping (N·s/m) while L is outside `range`; 0 from the loader.
    pub limit_kd: f64,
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

    /// The bound a length L violates, if any: `Some(lower)` while L < lower, `Some(upper)`
    /// while L > upper, `None` inside the range or for an unlimited tendon.
    pub fn violated_bound(&self, length: f64) -> Option<f64> {
        crate::sim::joint::range_violation(self.range, length)
    }

    /// Whether the tendon can exert a force (a spring, a damper, or a limit with a penalty).
    fn acts(&self) -> bool {
        self.stiffness != 0.0 || self.damping != 0.0 || (self.range.is_some() && (self.limit_ke != 0.0 || self.limit_kd != 0.0))
    }

    /// The force F(L, L̇) along the tendon: the spring-damper and the limit penalty (module docs).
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
        let mut f = spring - c::<T>(self.damping) * velocity;
        if let Some(bound) = self.violated_bound(re(length)) {
            f += c::<T>(self.limit_ke) * (c::<T>(bound) - length) - c::<T>(self.limit_kd) * velocity;
        }
        f
    }

    /// ∂F/∂L (−k outside the dead band, 0 inside; −limit_ke more while a limit is violated) and
    /// ∂F/∂L̇ (−d; −limit_kd more while violated).
    fn force_derivatives(&self, length: f64) -> (f64, f64) {
        let (lo, hi) = self.lengthspring;
        let mut dl = if length > hi || length < lo { -self.stiffness } else { 0.0 };
        let mut dv = -self.damping;
        if self.violated_bound(length).is_some() {
            dl -= self.limit_ke;
            dv -= self.limit_kd;
        }
        (dl, dv)
    }
}

/// Adds every tendon's force (spring-damper and limit penalty), τᵢ += cᵢ F (module docs),
/// into `qfrc`.
pub fn add_tendon_forces<T: Real>(model: &Model, q: &[T], qd: &[T], qfrc: &mut [T]) {
    for t in model.tendons.iter().filter(|t| t.acts()) {
        let f = t.force(t.length(q), t.velocity(qd));
        for j in &t.joints {
            qfrc[j.dof] += c::<T>(j.coef) * f;
        }
    }
}

/// Adjoint of [`add_tendon_forces`]: with τ̄ = `qfrc_bar`, F̄ = Σ cᵢ τ̄ᵢ, and
/// q̄ᵢ += cᵢ ∂F/∂L F̄, q̇̄ᵢ += cᵢ ∂F/∂L̇ F̄.
pub fn add_tendon_forces_vjp(model: &Model, q: &[f64], qfrc_bar: &[f64], q_bar: &mut [f64], qd_bar: &mut [f64]) {
    for t in model.tendons.iter().filter(|t| t.acts()) {
        let f_bar: f64 = t.joints.iter().map(|j| j.coef * qfrc_bar[j.dof]).sum();
        let (dl, dv) = t.force_derivatives(t.length(q));
        for j in &t.joints {
            q_bar[j.q_index] += j.coef * dl * f_bar;
            qd_bar[j.dof] += j.coef * dv * f_bar;
        }
    }
}
