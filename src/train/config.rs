//! Training configuration: one TOML file per task × variant under `configs/`, every key
//! overridable with `--set key=value`, validated before anything runs.
//!
//! A configuration names its task (`env`) and, optionally, its variant (`algo`, default `shac`);
//! every key it leaves out is taken from that task × variant's shipped preset (`configs/`,
//! [`super::presets`]), or from the task's `shac` preset where the variant has none. The
//! [`Default`] values below (DiffRL's `cfg/shac/cartpole_swing_up.yaml`, the settings common to
//! SHAC's tasks in Xu et al. 2022, Appendix B) fill only keys that no preset states.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::critic_fit::CriticPrecision;
use super::presets::preset;
use crate::envs::registry::{MuscleKind, SnuOptions, TASK_NAMES};
use crate::loss::LossWeights;

/// The gradient estimator / actor loss of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// SHAC's short-horizon loss L₀ through the simulator (FoBG).
    Shac,
    /// The blend α·L₀ + (1−α)·L_λ with α = `td_blend_alpha` (Strozzi & Kick 2024, §3.2).
    ShacTd,
    /// The seed code's blend α·L₀ − (1−α)·L_λ ([`crate::loss::LossWeights::seed_code`]): the
    /// seed repository's TD(λ) term is a positive λ-return, so it enters its loss with the sign
    /// flipped. Reproduced on purpose, to tell whether the seed's published gains belong to the
    /// paper's objective (`shac-td`) or to this one.
    ShacTdSeed,
    /// AoBG: FoBG blended with Suh's action-space ZoBG by the α rule.
    AobgTheo,
    /// AoBG with the weight-space cGSG as the zeroth-order estimate.
    AobgEmp,
    /// Action-space ZoBG alone (α = 0).
    ZobgTheo,
    /// Weight-space cGSG alone (α = 0).
    ZobgEmp,
}

impl Algo {
    /// Every variant, in the order of the seed paper's comparisons.
    pub const ALL: [Algo; 7] =
        [Algo::Shac, Algo::ShacTd, Algo::ShacTdSeed, Algo::AobgTheo, Algo::AobgEmp, Algo::ZobgTheo, Algo::ZobgEmp];

    /// The variant named `name` on the command line (`shac`, `shac-td`, …).
    pub fn from_name(name: &str) -> Option<Algo> {
        Algo::ALL.into_iter().find(|a| a.name() == name)
    }

    /// The name used on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Shac => "shac",
            Algo::ShacTd => "shac-td",
            Algo::ShacTdSeed => "shac-td-seed",
            Algo::AobgTheo => "aobg-theo",
            Algo::AobgEmp => "aobg-emp",
            Algo::ZobgTheo => "zobg-theo",
            Algo::ZobgEmp => "zobg-emp",
        }
    }

    /// The actor loss the variant's window is seeded with: the TD(λ) blend α·L₀ + (1−α)·L_λ
    /// for `shac-td` (α = `td_blend_alpha`; Strozzi & Kick 2024, §3.2), the seed code's
    /// α·L₀ − (1−α)·L_λ for `shac-td-seed`, and SHAC's L₀ for every other variant.
    pub fn loss_weights(self, td_blend_alpha: f64) -> LossWeights {
        match self {
            Algo::ShacTd => LossWeights::blend(td_blend_alpha),
            Algo::ShacTdSeed => LossWeights::seed_code(td_blend_alpha),
            _ => LossWeights::blend(1.0),
        }
    }

    /// Where the variant's zeroth-order samples come from; `None` for the SHAC variants, whose
    /// actor steps on the first-order gradient (FoBG) itself. An estimator variant reads every
    /// environment's first-order share and re-simulates the window from its start.
    pub fn zeroth_order(self) -> Option<ZerothOrder> {
        match self {
            Algo::Shac | Algo::ShacTd | Algo::ShacTdSeed => None,
            Algo::AobgTheo | Algo::ZobgTheo => Some(ZerothOrder::ActionNoise),
            Algo::AobgEmp | Algo::ZobgEmp => Some(ZerothOrder::WeightSpace),
        }
    }

    /// Whether the variant blends its zeroth-order estimate with the FoBG by the α rule (AoBG;
    /// Suh et al. 2022, §4); the `zobg-*` variants step on the zeroth-order estimate alone
    /// (α = 0).
    pub fn blends(self) -> bool {
        matches!(self, Algo::AobgTheo | Algo::AobgEmp)
    }
}

/// The zeroth-order gradient estimate of an estimator variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ZerothOrder {
    /// Suh et al.'s ZoBG in action space: the score of the policy's own action noise times the
    /// window's return, pulled back to the weights through the policy Jacobian.
    ActionNoise,
    /// The cGSG in weight space: antithetic Gaussian perturbations of the actor's parameters.
    WeightSpace,
}

/// How the α rule's confidence radius ε is chosen (`alpha_epsilon`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaEpsilon {
    /// ε = 0 and γ = `alpha_bound`: the seed paper's single hyperparameter γ − ε.
    #[default]
    Zero,
    /// ε from the vector Bernstein bound (Suh et al. 2022) with L the largest per-sample
    /// zeroth-order norm and δ = `alpha_delta`; γ = `alpha_bound` is then the whole budget.
    Bernstein,
}

/// Every setting of a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Task name, one of [`TASK_NAMES`].
    pub env: String,
    /// Estimator / loss variant.
    pub algo: Algo,
    /// Run seed: networks, policy noise, environment streams.
    pub seed: u64,
    /// Training epochs (`max_epochs`).
    pub epochs: usize,
    /// N, parallel environments (`num_actors`).
    pub num_envs: usize,
    /// h, the short-horizon window in control steps (`steps_num`).
    pub horizon: usize,
    /// γ, discount.
    pub gamma: f64,
    /// λ of the TD(λ) critic targets and of L_λ.
    pub lambda: f64,
    /// Initial actor learning rate.
    pub actor_lr: f64,
    /// Initial critic learning rate.
    pub critic_lr: f64,
    /// Learning rate the linear schedule moves toward (1e-5 in the reference).
    pub lr_end: f64,
    /// Polyak coefficient α of the target critic: θ′ ← α θ′ + (1−α) θ.
    pub target_alpha: f64,
    /// Passes over the critic dataset per epoch.
    pub critic_iterations: usize,
    /// Sequential minibatches per critic pass.
    pub num_batch: usize,
    /// Adam (β₁, β₂) for actor and critic.
    pub betas: [f64; 2],
    /// Global L2 norm the gradients are clipped to.
    pub grad_norm: f64,
    /// Actor hidden widths.
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths.
    pub critic_hidden: Vec<usize>,
    /// The critic fit's precision: `f64`, or `f32` as the reference computes it (the parameters
    /// and Adam stay `f64`; `train::critic_fit`).
    pub critic_precision: CriticPrecision,
    /// Initial log σ of the Gaussian policy.
    pub actor_logstd_init: f64,
    /// Randomised start states.
    pub stochastic_init: bool,
    /// A checkpoint every this many epochs (and at the end).
    pub save_interval: usize,
    /// A checkpoint also every this many minutes of wall time (0: off).
    pub checkpoint_minutes: f64,
    /// α of the `shac-td` blend α·L₀ + (1−α)·L_λ.
    pub td_blend_alpha: f64,
    /// σ of the weight-space perturbation (`aobg-emp`, `zobg-emp`).
    pub cgsg_sigma: f64,
    /// cGSG queries per window.
    pub cgsg_queries: usize,
    /// γ − ε of the α rule (the bound on α·B); with `alpha_epsilon = "bernstein"`, γ itself.
    pub alpha_bound: f64,
    /// The α rule's ε: `zero` (default) or `bernstein`.
    pub alpha_epsilon: AlphaEpsilon,
    /// δ ∈ (0, 1) of the Bernstein ε, the probability that the zeroth-order mean misses ∇F by
    /// more than ε.
    pub alpha_delta: f64,
    /// Episodes `eval` rolls out by default.
    pub eval_episodes: usize,
    /// `snu_humanoid`: a folder with the reference's MASS files (`human.xml`,
    /// `muscle284.xml`); absent for the model shipped with the crate.
    pub assets: Option<String>,
    /// `snu_humanoid` with `assets`: keep every body of the skeleton, not only the lower body.
    pub full_body: bool,
    /// `snu_humanoid`: the muscles' tension model, `linear` (the reference's) or `hill`.
    pub muscle_model: MuscleKind,
    /// The in-run gradient audit every this many epochs, and at the first and the last
    /// (`train::audit`); 0 turns it off.
    pub audit_every: usize,
    /// Environments each audit re-runs.
    pub audit_envs: usize,
    /// Random directions in the actor's parameter space per audit.
    pub audit_directions: usize,
}

/// The default audit cadence. One audit costs about 17 % of an Ant epoch and 13 % of a
/// Humanoid epoch (BENCHMARKS.md, "In-run gradient audit"), so every 10 epochs it is about 1.8 %
/// and 1.4 % of the run's wall time, within the 3 % budget with a margin of about 2.
pub const DEFAULT_AUDIT_EVERY: usize = 10;

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            env: "cartpole".into(),
            algo: Algo::Shac,
            seed: 0,
            epochs: 500,
            num_envs: 64,
            horizon: 32,
            gamma: 0.99,
            lambda: 0.95,
            actor_lr: 1e-2,
            critic_lr: 1e-3,
            lr_end: 1e-5,
            target_alpha: 0.2,
            critic_iterations: 16,
            num_batch: 4,
            betas: [0.7, 0.95],
            grad_norm: 1.0,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            critic_precision: CriticPrecision::F64,
            actor_logstd_init: -1.0,
            stochastic_init: true,
            save_interval: 100,
            checkpoint_minutes: 5.0,
            td_blend_alpha: 0.83,
            cgsg_sigma: 0.1,
            cgsg_queries: 5,
            alpha_bound: 0.2,
            alpha_epsilon: AlphaEpsilon::Zero,
            alpha_delta: 0.05,
            eval_episodes: 4,
            assets: None,
            full_body: false,
            muscle_model: MuscleKind::Linear,
            audit_every: DEFAULT_AUDIT_EVERY,
            audit_envs: 2,
            audit_directions: 2,
        }
    }
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, or a key is unknown or has the wrong type.
    #[error("config {path}: {message}")]
    Parse {
        /// The file (or `--set` for overrides).
        path: PathBuf,
        /// toml's message, with line and column.
        message: String,
    },
    /// The file does not say which task it trains.
    #[error("config {path} names no `env`: add a line such as `env = \"ant\"` (tasks: {tasks}); every key it leaves out is then taken from that task's shipped preset", tasks = TASK_NAMES.join(", "))]
    NoEnv {
        /// The file.
        path: PathBuf,
    },
    /// The run would need more memory than the machine has.
    #[error("this run needs about {needed} of memory (networks, optimiser moments, the {envs} × {horizon} rollout window and its tapes), more than this machine's {available}; lower num_envs, horizon or the hidden widths")]
    TooLarge {
        /// The estimate, printed (`12.3 GiB`).
        needed: String,
        /// The machine's memory, printed.
        available: String,
        /// num_envs.
        envs: usize,
        /// horizon.
        horizon: usize,
    },
    /// An override is not of the form `key=value`.
    #[error("--set {0:?}: expected key=value")]
    Override(String),
    /// A value is out of its range.
    #[error("config key `{key}`: {reason}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// Parses one `--set` value as TOML (number, boolean, array, quoted string); a bare word that
/// is not TOML is taken as a string, so `--set algo=shac-td` works.
fn override_value(raw: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}

/// The settings that leave a run's results bit for bit unchanged: the audits' cadence and size
/// (audits never draw from the training streams: `proptests/audit.rs`,
/// `audits_do_not_change_training`) and the checkpoints' cadence (a resumed run equals an
/// uninterrupted one: `proptests/runs.rs`).
pub const BOOKKEEPING_KEYS: [&str; 5] = ["audit_every", "audit_envs", "audit_directions", "save_interval", "checkpoint_minutes"];

impl TrainConfig {
    /// The first key (alphabetically) in which `self` and `other` differ, leaving out the
    /// [`BOOKKEEPING_KEYS`]; `None` when the two train the same run.
    pub fn first_difference_in_results(&self, other: &TrainConfig) -> Option<String> {
        let table = |c: &TrainConfig| match toml::Value::try_from(c) {
            Ok(toml::Value::Table(t)) => t,
            other => panic!("a config serialises to a TOML table, not {other:?}"),
        };
        let (a, b) = (table(self), table(other));
        let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
        keys.sort();
        keys.into_iter().find(|k| !BOOKKEEPING_KEYS.contains(&k.as_str()) && a.get(*k) != b.get(*k)).cloned()
    }

    /// Reads the TOML file at `path`, applies `overrides` (`key=value` strings, in order) and
    /// validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.into(), source })?;
        Self::from_toml(&text, path, overrides)
    }

    /// Parses TOML `text` (named `origin` in errors), applies `overrides`, completes the keys
    /// it leaves out from the shipped preset of its `env` × `algo` (both after the overrides),
    /// and validates. A text without `env` (an empty file, say) is refused.
    pub fn from_toml(text: &str, origin: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let parse_err = |e: toml::de::Error| ConfigError::Parse { path: origin.into(), message: e.to_string() };
        // Parse the file alone first, straight from the text, so that its errors carry lines.
        toml::from_str::<Self>(text).map_err(parse_err)?;
        let mut table = toml::from_str::<toml::Table>(text).map_err(parse_err)?;
        for o in overrides {
            let (k, v) = o.split_once('=').ok_or_else(|| ConfigError::Override(o.clone()))?;
            table.insert(k.trim().to_string(), override_value(v.trim()));
        }
        let env = match table.get("env") {
            Some(toml::Value::String(env)) => env.clone(),
            Some(_) => String::new(), // a type error, reported by `from_table` below
            None => return Err(ConfigError::NoEnv { path: origin.into() }),
        };
        let algo = table.get("algo").cloned().map_or(Ok(Algo::Shac), toml::Value::try_into);
        let mut merged = match algo.ok().and_then(|a| preset(&env, a)).or_else(|| preset(&env, Algo::Shac)) {
            Some(text) => toml::from_str::<toml::Table>(text).expect("shipped presets parse"),
            None => toml::Table::new(),
        };
        merged.extend(table);
        let cfg = Self::from_table(merged, Path::new("--set"))?;
        cfg.validate()?;
        Ok(cfg)
    }

    fn from_table(table: toml::Table, origin: &Path) -> Result<Self, ConfigError> {
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse { path: origin.into(), message: e.to_string() })
    }

    /// Checks every range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, reason: &str| Err(ConfigError::Invalid { key, reason: reason.to_string() });
        let positive = [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("lr_end", self.lr_end),
            ("grad_norm", self.grad_norm),
            ("cgsg_sigma", self.cgsg_sigma),
            ("alpha_bound", self.alpha_bound),
        ];
        for (key, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, &format!("must be a finite number > 0, got {v}"));
            }
        }
        let counts = [
            ("epochs", self.epochs),
            ("num_envs", self.num_envs),
            ("horizon", self.horizon),
            ("critic_iterations", self.critic_iterations),
            ("num_batch", self.num_batch),
            ("save_interval", self.save_interval),
            ("cgsg_queries", self.cgsg_queries),
            ("eval_episodes", self.eval_episodes),
            ("audit_envs", self.audit_envs),
            ("audit_directions", self.audit_directions),
        ];
        for (key, v) in counts {
            if v == 0 {
                return bad(key, "must be at least 1");
            }
        }
        let unit = [
            ("lambda", self.lambda),
            ("target_alpha", self.target_alpha),
            ("td_blend_alpha", self.td_blend_alpha),
        ];
        for (key, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, &format!("must lie in [0, 1], got {v}"));
            }
        }
        if !(self.alpha_delta > 0.0 && self.alpha_delta < 1.0) {
            return bad("alpha_delta", &format!("must lie in (0, 1), got {}", self.alpha_delta));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return bad("gamma", &format!("must lie in (0, 1], got {}", self.gamma));
        }
        if self.betas.iter().any(|b| !(0.0..1.0).contains(b)) {
            return bad("betas", &format!("each must lie in [0, 1), got {:?}", self.betas));
        }
        if !self.actor_logstd_init.is_finite() {
            return bad("actor_logstd_init", "must be finite");
        }
        let Some(dataset) = self.num_envs.checked_mul(self.horizon) else {
            return bad("horizon", &format!("num_envs × horizon = {} × {} overflows; lower either", self.num_envs, self.horizon));
        };
        if self.num_batch > dataset {
            return bad("num_batch", &format!("is {}, more than num_envs × horizon = {dataset} (the critic dataset size)", self.num_batch));
        }
        if !(self.checkpoint_minutes >= 0.0 && self.checkpoint_minutes.is_finite()) {
            return bad("checkpoint_minutes", &format!("must be a finite number ≥ 0 (0 turns it off), got {}", self.checkpoint_minutes));
        }
        if self.algo.zeroth_order().is_some() && self.num_envs < 2 {
            let reason = format!("is 1, but {} estimates the gradient's variance from per-environment samples and needs num_envs ≥ 2", self.algo.name());
            return bad("num_envs", &reason);
        }
        if self.algo.zeroth_order() == Some(ZerothOrder::WeightSpace) && self.cgsg_queries < 2 {
            let reason = format!("is {}, but {}'s cGSG estimate needs at least 2 queries for its variance", self.cgsg_queries, self.algo.name());
            return bad("cgsg_queries", &reason);
        }
        if self.actor_hidden.contains(&0) || self.actor_hidden.is_empty() {
            return bad("actor_hidden", "needs at least one layer, each of width ≥ 1");
        }
        if self.critic_hidden.contains(&0) || self.critic_hidden.is_empty() {
            return bad("critic_hidden", "needs at least one layer, each of width ≥ 1");
        }
        if !TASK_NAMES.contains(&self.env.as_str()) {
            return bad("env", &format!("unknown task {:?} (available: {})", self.env, TASK_NAMES.join(", ")));
        }
        let snu_only = [("assets", self.assets.is_some()), ("full_body", self.full_body), ("muscle_model", self.muscle_model != MuscleKind::Linear)];
        for (key, set) in snu_only {
            if set && self.env != "snu_humanoid" {
                return bad(key, &format!("applies to snu_humanoid only, not {:?}", self.env));
            }
        }
        if self.full_body && self.assets.is_none() {
            return bad("full_body", "needs `assets` (the shipped model is a lower body)");
        }
        Ok(())
    }

    /// A lower bound on the bytes a run needs on a task with these observation, action and state
    /// widths: the actor (parameters, gradient, two Adam moments, the epoch's rewind copy, and
    /// one gradient per environment for the estimator variants), the critic and target critic
    /// likewise, and the window: per step and environment the observations, actions, states and
    /// every layer's activations of both networks. `None` when it overflows a `u128`.
    pub fn memory_estimate(&self, obs_dim: usize, act_dim: usize, state_dim: usize) -> Option<u128> {
        let params = |input: usize, hidden: &[usize], output: usize| -> Option<u128> {
            let w: Vec<u128> = std::iter::once(input).chain(hidden.iter().copied()).chain([output]).map(|x| x as u128).collect();
            w.windows(2).try_fold(0u128, |acc, p| acc.checked_add(p[0].checked_add(3)?.checked_mul(p[1])?))
        };
        let (od, ad, sd) = (obs_dim as u128, act_dim as u128, state_dim as u128);
        let n = self.num_envs as u128;
        let actor = params(obs_dim, &self.actor_hidden, act_dim)?.checked_add(ad)?;
        let critic = params(obs_dim, &self.critic_hidden, 1)?;
        let per_env = if self.algo.zeroth_order().is_some() { n } else { 0 };
        let nets = actor.checked_mul(per_env.checked_add(6)?)?.checked_add(critic.checked_mul(9)?)?;
        let widths: u128 = self.actor_hidden.iter().chain(&self.critic_hidden).map(|&w| w as u128).sum();
        let per_step = od.checked_mul(4)?.checked_add(ad.checked_mul(4)?)?.checked_add(sd.checked_mul(2)?)?.checked_add(widths.checked_mul(4)?)?;
        let window = n.checked_mul(self.horizon as u128)?.checked_mul(per_step)?;
        nets.checked_add(window)?.checked_mul(8)
    }

    /// Refuses the run when [`TrainConfig::memory_estimate`] exceeds the machine's memory
    /// (`MemTotal` of `/proc/meminfo`; not checked where that is unknown).
    pub fn check_memory(&self, obs_dim: usize, act_dim: usize, state_dim: usize) -> Result<(), ConfigError> {
        let Some(total) = machine_memory() else { return Ok(()) };
        let needed = self.memory_estimate(obs_dim, act_dim, state_dim);
        if needed.is_some_and(|b| b <= total as u128) {
            return Ok(());
        }
        let needed = needed.map_or("more than 2^128 bytes".to_string(), |b| gib(b as f64));
        Err(ConfigError::TooLarge { needed, available: gib(total as f64), envs: self.num_envs, horizon: self.horizon })
    }

    /// How to build `snu_humanoid` from this configuration.
    pub fn snu_options(&self) -> SnuOptions<'_> {
        SnuOptions { assets: self.assets.as_deref().map(Path::new), full_body: self.full_body, muscles: self.muscle_model }
    }
}

/// The machine's memory in bytes (`MemTotal` in `/proc/meminfo`), if known.
fn machine_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: u64 = text.lines().find_map(|l| l.strip_prefix("MemTotal:"))?.trim().trim_end_matches("kB").trim().parse().ok()?;
    kib.checked_mul(1024)
}

/// Bytes in GiB, one decimal.
fn gib(bytes: f64) -> String {
    format!("{:.1} GiB", bytes / (1u64 << 30) as f64)
}
