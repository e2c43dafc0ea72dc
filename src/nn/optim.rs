//! Training helpers that act on a flat parameter vector: Adam, global-norm gradient clipping
//! and the linear learning-rate decay of SHAC (`algorithms/shac.py`, PyTorch's `optim.Adam` and
//! `nn.utils.clip_grad_norm_`).

use serde::{Deserialize, Serialize};

use super::NnError;

/// Adam's settings. [`AdamConfig::default`] is PyTorch's (β = (0.9, 0.999), ε = 1e-8);
/// [`AdamConfig::shac`] has SHAC's betas (0.7, 0.95).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// The learning rate α.
    pub lr: f64,
    /// β₁, the decay of the first-moment average.
    pub beta1: f64,
    /// β₂, the decay of the second-moment average.
    pub beta2: f64,
    /// ε, added to √v̂.
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

impl AdamConfig {
    /// SHAC's optimiser: betas (0.7, 0.95), PyTorch's ε, the given learning rate.
    pub fn shac(lr: f64) -> Self {
        AdamConfig {
            lr,
            beta1: 0.7,
            beta2: 0.95,
            ..Self::default()
        }
    }
}

/// Adam (Kingma & Ba 2015) on a flat vector, with PyTorch's arithmetic: at step t,
/// m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g², and
/// θ ← θ − (α/(1−β₁ᵗ)) · m / (√v/√(1−β₂ᵗ) + ε).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "AdamState")]
pub struct Adam {
    /// The settings; `config.lr` may be changed between steps (learning-rate schedule).
    pub config: AdamConfig,
    step: u64,
    m: Vec<f64>,
    v: Vec<f64>,
}

/// The serialised form of [`Adam`], checked on load.
#[derive(Deserialize)]
struct AdamState {
    config: AdamConfig,
    step: u64,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl TryFrom<AdamState> for Adam {
    type Error = NnError;
    fn try_from(s: AdamState) -> Result<Self, NnError> {
        if s.m.len() != s.v.len() {
            let reason = format!("m has {} entries, v has {}", s.m.len(), s.v.len());
            return Err(NnError::InconsistentState {
                what: "Adam state",
                reason,
            });
        }
        Ok(Adam {
            config: s.config,
            step: s.step,
            m: s.m,
            v: s.v,
        })
    }
}

impl Adam {
    /// A fresh optimiser for `n` parameters (moments zero, step 0).
    pub fn new(n: usize, config: AdamConfig) -> Self {
        Adam {
            config,
            step: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// The number of steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The number of parameters it optimises.
    pub fn len(&self) -> usize {
        self.m.len()
    }
    /// Whether it optimises no parameters.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// The moments (m, v).
    pub fn moments(&self) -> (&[f64], &[f64]) {
        (&self.m, &self.v)
    }

    /// Checks a loaded optimiser against the network it drives: m and v of length `n`, every
    /// m finite, every v finite and ≥ 0 (v is an average of squares). A typed error instead of
    /// the length assertion in [`Adam::step`].
    pub fn check(&self, n: usize) -> Result<(), NnError> {
        for (what, x) in [("m", &self.m), ("v", &self.v)] {
            if x.len() != n {
                return Err(NnError::StateLength { what, expected: n, found: x.len() });
            }
        }
        check_entries("m", &self.m, false)?;
        check_entries("v", &self.v, true)
    }

    /// One update of `params` with gradient `grad` (both of length [`Adam::len`]).
    #[track_caller]
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        assert_eq!(
            params.len(),
            self.m.len(),
            "Adam: params has the wrong length"
        );
        assert_eq!(grad.len(), self.m.len(), "Adam: grad has the wrong length");
        self.step += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        let t = self.step as i32;
        let step_size = lr / (1.0 - beta1.powi(t));
        let sqrt_bc2 = (1.0 - beta2.powi(t)).sqrt();
        for ((p, g), (m, v)) in params
            .iter_mut()
            .zip(grad)
            .zip(self.m.iter_mut().zip(&mut self.v))
        {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *p -= step_size * *m / (v.sqrt() / sqrt_bc2 + eps);
        }
    }
}

/// The first entry of `x` that is not finite (or, with `non_negative`, is negative), as an
/// error naming `what`.
pub(crate) fn check_entries(what: &'static str, x: &[f64], non_negative: bool) -> Result<(), NnError> {
    for (index, &value) in x.iter().enumerate() {
        let reason = if !value.is_finite() {
            "not finite"
        } else if non_negative && value < 0.0 {
            "negative"
        } else {
            continue;
        };
        return Err(NnError::BadEntry { what, index, value, reason });
    }
    Ok(())
}

/// Global-norm clipping as `clip_grad_norm_`: n = ‖g‖₂; if n > max_norm, g ← g·max_norm/(n + 1e-6).
/// Returns the norm BEFORE clipping. A NaN or infinite norm (including overflow of Σg²) is
/// returned as [`NnError::NonFiniteGradient`] and `grad` is left untouched.
pub fn clip_grad_norm(grad: &mut [f64], max_norm: f64) -> Result<f64, NnError> {
    let norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    if !norm.is_finite() {
        return Err(NnError::NonFiniteGradient { norm });
    }
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for g in grad.iter_mut() {
            *g *= coef;
        }
    }
    Ok(norm)
}

/// Polyak averaging of a target network (SHAC's target critic, once per epoch):
/// θ_targ ← α·θ_targ + (1 − α)·θ, with α = `target_critic_alpha` (0.2, or 0.995 for the
/// humanoids; DiffRL's `SHAC.train` and `examples/cfg/shac/*.yaml`).
#[track_caller]
pub fn polyak_update(target: &mut [f64], source: &[f64], alpha: f64) {
    assert_eq!(target.len(), source.len(), "polyak_update: length mismatch");
    for (t, s) in target.iter_mut().zip(source) {
        *t = alpha * *t + (1.0 - alpha) * s;
    }
}

/// The final learning rate of SHAC's linear schedule.
pub const LR_FLOOR: f64 = 1e-5;

/// SHAC's linear learning-rate decay, lr(e) = lr₀ + (floor − lr₀)·e/max_epochs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LinearLrDecayParts")]
pub struct LinearLrDecay {
    initial: f64,
    floor: f64,
    max_epochs: usize,
}

#[derive(Deserialize)]
struct LinearLrDecayParts {
    initial: f64,
    floor: f64,
    max_epochs: usize,
}

impl TryFrom<LinearLrDecayParts> for LinearLrDecay {
    type Error = NnError;
    fn try_from(p: LinearLrDecayParts) -> Result<Self, NnError> {
        LinearLrDecay::new(p.initial, p.floor, p.max_epochs)
    }
}

impl LinearLrDecay {
    /// The schedule from `initial` towards `floor` (SHAC: [`LR_FLOOR`]) over `max_epochs` ≥ 1.
    pub fn new(initial: f64, floor: f64, max_epochs: usize) -> Result<Self, NnError> {
        if max_epochs == 0 {
            return Err(NnError::ZeroEpochs);
        }
        if !(initial.is_finite() && floor.is_finite()) {
            return Err(NnError::NonFiniteLearningRate);
        }
        Ok(LinearLrDecay {
            initial,
            floor,
            max_epochs,
        })
    }

    /// The learning rate at `epoch` (0-based).
    pub fn at(&self, epoch: usize) -> f64 {
        self.initial + (self.floor - self.initial) * epoch as f64 / self.max_epochs as f64
    }
}
