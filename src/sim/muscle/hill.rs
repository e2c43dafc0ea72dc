//! A Hill-type muscle–tendon unit with a rigid tendon (Zajac 1989), the normalised curves of
//! Thelen (2003, J. Biomech. Eng. 125:70–77) and first-order activation dynamics
//! (Winters 1995; Thelen 2003). Not in the reference, which uses the linear model
//! (dflex `compute_muscle_force`); offered for the muscle humanoid as a documented option
//! (docs/deviations.md).
//!
//! With path length L (m), its rate L̇ (m/s), activation a ∈ [0, 1]:
//! - normalised fibre length l̃ = (L − l_ts)/(l_opt·cos α) (rigid tendon of slack length l_ts,
//!   constant pennation α, optimal fibre length l_opt);
//! - normalised fibre velocity ṽ = L̇/(l_opt·cos α·v_max), v_max in optimal lengths per second;
//! - tension T = f0·cos α·(a·f_L(l̃)·f_V(ṽ) + f_PE(l̃)) (N), with
//!   - active force–length f_L(l̃) = exp(−(l̃ − 1)²/γ),
//!   - passive f_PE(l̃) = (exp(k_PE·(l̃ − 1)/ε₀) − 1)/(exp(k_PE) − 1) for l̃ > 1, else 0,
//!   - force–velocity f_V(ṽ) = 0 for ṽ ≤ −1, (1 + ṽ)/(1 − ṽ/A_f) for −1 < ṽ ≤ 0 (Hill's
//!     hyperbola, shortening), and (f_len·ṽ + b)/(ṽ + b) for ṽ > 0 (lengthening, rising to
//!     f_len), b = A_f·(f_len − 1)/(A_f + 1) so that f_V is C¹ at ṽ = 0;
//! - activation: ȧ = (u − a)/τ(u, a), τ = τ_act·(0.5 + 1.5a) while u > a, else
//!   τ_deact/(0.5 + 1.5a); over a step h with τ frozen at its start value this is integrated
//!   exactly, a' = u + (a − u)·exp(−h/τ), which stays between a and u for any h.
//!
//! Kinks (first-derivative jumps): l̃ = 1 (passive onset), ṽ = −1 (maximum shortening speed),
//! u = a (activation/deactivation switch). Branches are taken on real parts.

use super::MuscleModel;
use crate::scalar::{c, re, Real};
use crate::sim::model::Muscle;

/// The shape constants of the normalised curves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceCurves {
    /// γ, the width of the active force–length Gaussian (Thelen 2003: 0.45).
    pub active_width: f64,
    /// k_PE, the passive exponential's shape (Thelen 2003: 4).
    pub passive_shape: f64,
    /// ε₀, the passive fibre strain at which f_PE = 1 (Thelen 2003: 0.6).
    pub passive_strain: f64,
    /// A_f, the force–velocity shape factor (Thelen 2003: 0.25).
    pub velocity_shape: f64,
    /// f_len, the force–velocity asymptote while lengthening (OpenSim's Thelen default: 1.8).
    pub lengthening_max: f64,
    /// v_max, the maximum shortening speed in optimal fibre lengths per second (Thelen: 10).
    pub max_speed: f64,
}

impl Default for ForceCurves {
    fn default() -> Self {
        ForceCurves {
            active_width: 0.45,
            passive_shape: 4.0,
            passive_strain: 0.6,
            velocity_shape: 0.25,
            lengthening_max: 1.8,
            max_speed: 10.0,
        }
    }
}

impl ForceCurves {
    /// f_L(l̃) = exp(−(l̃ − 1)²/γ).
    pub fn active_force_length<T: Real>(&self, l: T) -> T {
        let e = l - T::one();
        (-(e * e) / c::<T>(self.active_width)).exp()
    }

    /// f_L′(l̃) = −2(l̃ − 1)/γ·f_L(l̃).
    pub fn active_force_length_slope(&self, l: f64) -> f64 {
        -2.0 * (l - 1.0) / self.active_width * self.active_force_length(l)
    }

    /// f_PE(l̃) = (exp(k_PE(l̃ − 1)/ε₀) − 1)/(exp(k_PE) − 1) for l̃ > 1, else 0.
    pub fn passive_force_length<T: Real>(&self, l: T) -> T {
        if re(l) <= 1.0 {
            return T::zero();
        }
        let k = c::<T>(self.passive_shape);
        ((k * (l - T::one()) / c::<T>(self.passive_strain)).exp() - T::one()) / (k.exp() - T::one())
    }

    /// f_PE′(l̃) = k_PE/ε₀·exp(k_PE(l̃ − 1)/ε₀)/(exp(k_PE) − 1) for l̃ > 1, else 0.
    pub fn passive_force_length_slope(&self, l: f64) -> f64 {
        if l <= 1.0 {
            return 0.0;
        }
        let (k, e0) = (self.passive_shape, self.passive_strain);
        k / e0 * (k * (l - 1.0) / e0).exp() / (k.exp() - 1.0)
    }

    fn lengthening_offset(&self) -> f64 {
        let a = self.velocity_shape;
        a * (self.lengthening_max - 1.0) / (a + 1.0)
    }

    /// f_V(ṽ): 0 for ṽ ≤ −1; (1 + ṽ)/(1 − ṽ/A_f) for −1 < ṽ ≤ 0; (f_len·ṽ + b)/(ṽ + b) for ṽ > 0.
    pub fn force_velocity<T: Real>(&self, v: T) -> T {
        let vr = re(v);
        if vr <= -1.0 {
            T::zero()
        } else if vr <= 0.0 {
            (T::one() + v) / (T::one() - v / c::<T>(self.velocity_shape))
        } else {
            let b = c::<T>(self.lengthening_offset());
            (c::<T>(self.lengthening_max) * v + b) / (v + b)
        }
    }

    /// f_V′(ṽ): 0; (1 + 1/A_f)/(1 − ṽ/A_f)²; b(f_len − 1)/(ṽ + b)², on the same three pieces.
    pub fn force_velocity_slope(&self, v: f64) -> f64 {
        let a = self.velocity_shape;
        if v <= -1.0 {
            0.0
        } else if v <= 0.0 {
            (1.0 + 1.0 / a) / (1.0 - v / a).powi(2)
        } else {
            let b = self.lengthening_offset();
            b * (self.lengthening_max - 1.0) / (v + b).powi(2)
        }
    }
}

/// First-order activation dynamics ȧ = (u − a)/τ(u, a) (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActivationDynamics {
    /// τ_act (s) (OpenSim's Thelen default: 0.015).
    pub activation_time: f64,
    /// τ_deact (s) (OpenSim's Thelen default: 0.050).
    pub deactivation_time: f64,
}

impl Default for ActivationDynamics {
    fn default() -> Self {
        ActivationDynamics { activation_time: 0.015, deactivation_time: 0.050 }
    }
}

impl ActivationDynamics {
    /// τ(u, a) (s): τ_act·(0.5 + 1.5a) while u > a, else τ_deact/(0.5 + 1.5a); the branch is
    /// taken on real parts.
    pub fn time_constant<T: Real>(&self, excitation: T, activation: T) -> T {
        let g = c::<T>(0.5) + c::<T>(1.5) * activation;
        if re(excitation) > re(activation) {
            c::<T>(self.activation_time) * g
        } else {
            c::<T>(self.deactivation_time) / g
        }
    }

    /// ∂τ/∂a: 1.5·τ_act while u > a, else −1.5·τ_deact/(0.5 + 1.5a)².
    pub fn time_constant_slope(&self, excitation: f64, activation: f64) -> f64 {
        let g = 0.5 + 1.5 * activation;
        if excitation > activation {
            1.5 * self.activation_time
        } else {
            -1.5 * self.deactivation_time / (g * g)
        }
    }

    /// a' = u + (a − u)·exp(−h/τ(u, a)) (module docs); a ∈ [0, 1], h in seconds.
    pub fn step<T: Real>(&self, excitation: T, activation: T, h: f64) -> T {
        let tau = self.time_constant(excitation, activation);
        excitation + (activation - excitation) * (-c::<T>(h) / tau).exp()
    }

    /// Adjoint of [`ActivationDynamics::step`]: with E = exp(−h/τ),
    /// ∂a'/∂u = 1 − E and ∂a'/∂a = E + (a − u)·E·h/τ²·∂τ/∂a. Returns (ū, ā).
    pub fn step_vjp(&self, excitation: f64, activation: f64, h: f64, next_bar: f64) -> (f64, f64) {
        let tau = self.time_constant(excitation, activation);
        let dtau = self.time_constant_slope(excitation, activation);
        let e = (-h / tau).exp();
        let da = e + (activation - excitation) * e * h / (tau * tau) * dtau;
        ((1.0 - e) * next_bar, da * next_bar)
    }
}

/// Invalid Hill-muscle parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MuscleParamError {
    /// A parameter that must be positive and finite is not.
    #[error("muscle `{muscle}`: {field} must be positive and finite, got {value}")]
    NonPositive {
        /// The muscle's name.
        muscle: String,
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The pennation angle is outside [0, π/2).
    #[error("muscle `{muscle}`: pennation angle must lie in [0, π/2) rad, got {value}")]
    Pennation {
        /// The muscle's name.
        muscle: String,
        /// Its value.
        value: f64,
    },
}

/// A Hill-type muscle–tendon unit (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HillMuscle {
    /// f0, the maximum isometric fibre force (N).
    pub max_isometric_force: f64,
    /// l_opt (m).
    pub optimal_fibre_length: f64,
    /// l_ts (m).
    pub tendon_slack_length: f64,
    /// α (rad), constant.
    pub pennation: f64,
    /// The curves' shape constants.
    pub curves: ForceCurves,
    /// The activation dynamics.
    pub activation: ActivationDynamics,
}

impl HillMuscle {
    /// A muscle with default curves and activation dynamics, its parameters checked: f0, l_opt > 0,
    /// l_ts ≥ 0, all finite, α ∈ [0, π/2).
    pub fn new(
        name: &str,
        max_isometric_force: f64,
        optimal_fibre_length: f64,
        tendon_slack_length: f64,
        pennation: f64,
    ) -> Result<Self, MuscleParamError> {
        let positive = |field: &'static str, value: f64, allow_zero: bool| {
            let ok = value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0));
            if ok {
                Ok(())
            } else {
                Err(MuscleParamError::NonPositive { muscle: name.to_string(), field, value })
            }
        };
        positive("f0", max_isometric_force, false)?;
        positive("optimal fibre length", optimal_fibre_length, false)?;
        positive("tendon slack length", tendon_slack_length, true)?;
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&pennation) {
            return Err(MuscleParamError::Pennation { muscle: name.to_string(), value: pennation });
        }
        Ok(HillMuscle {
            max_isometric_force,
            optimal_fibre_length,
            tendon_slack_length,
            pennation,
            curves: ForceCurves::default(),
            activation: ActivationDynamics::default(),
        })
    }

    /// From an SNU/MASS muscle unit, whose lengths are relative, and its path length L_ref (m) in
    /// the reference pose. Our reading (docs/deviations.md): l_ts = lt·L_ref, and `lm` is the
    /// optimal fibre length in units of the reference fibre length, l_opt = lm·(L_ref − l_ts)/cos α,
    /// so a muscle with lm = 1 is at its optimal length in the reference pose. `lmax` (−0.1 for
    /// all 284 units of muscle284.xml) is not a length and is not used.
    pub fn from_mass(muscle: &Muscle, reference_length: f64) -> Result<Self, MuscleParamError> {
        let name = muscle.name.as_str();
        if !(reference_length.is_finite() && reference_length > 0.0) {
            return Err(MuscleParamError::NonPositive {
                muscle: name.to_string(),
                field: "reference path length",
                value: reference_length,
            });
        }
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&muscle.pen_angle) {
            return Err(MuscleParamError::Pennation {
                muscle: name.to_string(),
                value: muscle.pen_angle,
            });
        }
        let slack = muscle.lt * reference_length;
        let fibre = (reference_length - slack) / muscle.pen_angle.cos();
        Self::new(name, muscle.f0, muscle.lm * fibre, slack, muscle.pen_angle)
    }

    /// l_opt·cos α, the fibre length along the line of action per unit l̃ (m).
    fn projected_optimal_length(&self) -> f64 {
        self.optimal_fibre_length * self.pennation.cos()
    }

    /// l̃ = (L − l_ts)/(l_opt·cos α).
    pub fn normalised_fibre_length<T: Real>(&self, length: T) -> T {
        (length - c::<T>(self.tendon_slack_length)) / c::<T>(self.projected_optimal_length())
    }

    /// ṽ = L̇/(l_opt·cos α·v_max).
    pub fn normalised_fibre_velocity<T: Real>(&self, speed: T) -> T {
        speed / c::<T>(self.projected_optimal_length() * self.curves.max_speed)
    }
}

impl MuscleModel for HillMuscle {
    /// First-order activation dynamics: the activation lags the excitation.
    const ACTIVATION_STATE: bool = true;

    /// The force–velocity curve f_V(ṽ).
    const SPEED_DEPENDENT: bool = true;

    /// T = f0·cos α·(a·f_L(l̃)·f_V(ṽ) + f_PE(l̃)) (module docs).
    fn tension<T: Real>(&self, length: T, speed: T, activation: T) -> T {
        let l = self.normalised_fibre_length(length);
        let v = self.normalised_fibre_velocity(speed);
        let k = &self.curves;
        let fibre =
            activation * k.active_force_length(l) * k.force_velocity(v) + k.passive_force_length(l);
        fibre * c::<T>(self.max_isometric_force * self.pennation.cos())
    }

    /// L̄ = s·(a·f_L′·f_V + f_PE′)/(l_opt cos α)·T̄, L̇̄ = s·a·f_L·f_V′/(l_opt cos α·v_max)·T̄,
    /// ā = s·f_L·f_V·T̄, with s = f0·cos α.
    fn tension_vjp(
        &self,
        length: f64,
        speed: f64,
        activation: f64,
        tension_bar: f64,
    ) -> (f64, f64, f64) {
        let l = self.normalised_fibre_length(length);
        let v = self.normalised_fibre_velocity(speed);
        let k = &self.curves;
        let (fl, fv) = (k.active_force_length(l), k.force_velocity(v));
        let s = self.max_isometric_force * self.pennation.cos() * tension_bar;
        let per_l = (activation * k.active_force_length_slope(l) * fv
            + k.passive_force_length_slope(l))
            / self.projected_optimal_length();
        let per_v = activation * fl * k.force_velocity_slope(v)
            / (self.projected_optimal_length() * k.max_speed);
        (s * per_l, s * per_v, s * fl * fv)
    }

    fn next_activation<T: Real>(&self, excitation: T, activation: T, h: f64) -> T {
        self.activation.step(excitation, activation, h)
    }

    fn next_activation_vjp(
        &self,
        excitation: f64,
        activation: f64,
        h: f64,
        next_bar: f64,
    ) -> (f64, f64) {
        self.activation.step_vjp(excitation, activation, h, next_bar)
    }
}
