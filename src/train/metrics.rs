//! Per-epoch metrics: `metrics.csv` (one row per epoch) and `log.jsonl` (one JSON object per
//! epoch) in the run folder, and the episode-return tracker behind `episode_reward`.

use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// One epoch's record. `None` is written as an empty CSV cell (a quantity the variant lacks).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch index, from 0.
    pub epoch: usize,
    /// Control steps of the training rollouts so far, all environments (h·N per epoch).
    pub env_steps: u64,
    /// Every control step simulated so far, all environments: the training rollouts plus the
    /// estimators' extra windows (a noise-free baseline window per epoch for the theoretical
    /// variants, 2 × `cgsg_queries` perturbed windows for the empirical ones). The cost axis on
    /// which variants compare fairly. The in-run audit's replays are not counted: they verify
    /// the gradient, at the same cost for every variant.
    #[serde(default)]
    pub sim_steps: u64,
    /// Seconds of training so far (carried over a resume).
    pub wall_seconds: f64,
    /// Mean undiscounted return of the last 100 finished episodes (`None` before the first).
    pub episode_reward: Option<f64>,
    /// The actor loss of the epoch's window.
    pub actor_loss: f64,
    /// Mean critic loss over the epoch's minibatches.
    pub critic_loss: f64,
    /// Actor gradient norm before clipping.
    pub grad_norm: f64,
    /// Blend weight α of the first-order estimate (`None` for plain SHAC).
    pub alpha: Option<f64>,
    /// σ̂₀², empirical variance of the zeroth-order estimate.
    pub sigma0_sq: Option<f64>,
    /// σ̂₁², empirical variance of the first-order estimate.
    pub sigma1_sq: Option<f64>,
    /// B = ‖ḡ₁ − ḡ₀‖, the bias proxy of the α rule.
    pub bias_norm: Option<f64>,
    /// Current Gaussian policy σ, mean over action dimensions.
    pub policy_sigma: f64,
    /// Steps of this epoch flagged invalid (NaN/Inf or |x| > 1e6) and reset.
    pub invalid_steps: usize,
    /// The in-run audit's worst |adjoint − dual| / magnitude (`None` on epochs without audit).
    #[serde(default)]
    pub audit_rel_err_dual: Option<f64>,
    /// The in-run audit's worst |adjoint − finite difference| / magnitude.
    #[serde(default)]
    pub audit_rel_err_fd: Option<f64>,
}

/// The CSV columns, in order.
pub const CSV_COLUMNS: [&str; 16] = [
    "epoch",
    "env_steps",
    "sim_steps",
    "wall_seconds",
    "episode_reward",
    "actor_loss",
    "critic_loss",
    "grad_norm",
    "alpha",
    "sigma0_sq",
    "sigma1_sq",
    "bias_norm",
    "policy_sigma",
    "invalid_steps",
    "audit_rel_err_dual",
    "audit_rel_err_fd",
];

fn cell(v: Option<f64>) -> String {
    v.map(|x| format!("{x:e}")).unwrap_or_default()
}

impl EpochMetrics {
    /// The CSV row (full precision, `{:e}` round-trips exactly).
    pub fn csv_row(&self) -> String {
        [
            self.epoch.to_string(),
            self.env_steps.to_string(),
            self.sim_steps.to_string(),
            format!("{:.3}", self.wall_seconds),
            cell(self.episode_reward),
            cell(Some(self.actor_loss)),
            cell(Some(self.critic_loss)),
            cell(Some(self.grad_norm)),
            cell(self.alpha),
            cell(self.sigma0_sq),
            cell(self.sigma1_sq),
            cell(self.bias_norm),
            cell(Some(self.policy_sigma)),
            self.invalid_steps.to_string(),
            cell(self.audit_rel_err_dual),
            cell(self.audit_rel_err_fd),
        ]
        .join(",")
    }
}

/// Writes `metrics.csv` and `log.jsonl` from scratch with `rows` (used at start and on resume,
/// so the files always hold exactly the epochs the run has completed).
pub fn rewrite(dir: &Path, rows: &[EpochMetrics]) -> std::io::Result<()> {
    let mut csv = CSV_COLUMNS.join(",") + "\n";
    let mut jsonl = String::new();
    for r in rows {
        csv += &(r.csv_row() + "\n");
        jsonl += &(serde_json::to_string(r).map_err(std::io::Error::other)? + "\n");
    }
    std::fs::write(dir.join("metrics.csv"), csv)?;
    std::fs::write(dir.join("log.jsonl"), jsonl)
}

/// Appends one epoch to both files.
pub fn append(dir: &Path, row: &EpochMetrics) -> std::io::Result<()> {
    let open = |name| std::fs::OpenOptions::new().append(true).create(true).open(dir.join(name));
    writeln!(open("metrics.csv")?, "{}", row.csv_row())?;
    writeln!(open("log.jsonl")?, "{}", serde_json::to_string(row).map_err(std::io::Error::other)?)
}

/// Reads the (epoch, env_steps, episode_reward) columns of a `metrics.csv`, skipping epochs
/// without a finished episode.
pub fn read_rewards(path: &Path) -> Result<Vec<(usize, u64, f64)>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = lines.next().map(|(_, l)| l.split(',').collect()).unwrap_or_default();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| format!("{}: no column {name}", path.display()))
    };
    let (ce, cs, cr) = (col("epoch")?, col("env_steps")?, col("episode_reward")?);
    let mut out = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| format!("{}:{}: bad {what}", path.display(), i + 1);
        let get = |c: usize| f.get(c).copied().unwrap_or("");
        if get(cr).is_empty() {
            continue;
        }
        out.push((
            get(ce).parse().map_err(|_| bad("epoch"))?,
            get(cs).parse().map_err(|_| bad("env_steps"))?,
            get(cr).parse().map_err(|_| bad("episode_reward"))?,
        ));
    }
    Ok(out)
}

/// Undiscounted returns of the running episodes and the last 100 finished ones
/// (the reference's `AverageMeter(1, 100)`, DiffRL's `utils/average_meter.py`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTracker {
    /// Return so far of each environment's current episode.
    pub running: Vec<f64>,
    /// The last (at most 100) finished episodes' returns, oldest first.
    pub finished: VecDeque<f64>,
}

/// How many finished episodes the mean reward averages.
pub const REWARD_WINDOW: usize = 100;

impl EpisodeTracker {
    /// A tracker for `n` environments.
    pub fn new(n: usize) -> Self {
        Self { running: vec![0.0; n], finished: VecDeque::new() }
    }

    /// Adds step rewards; environments flagged in `done` close their episode.
    pub fn record(&mut self, rewards: &[f64], done: impl Fn(usize) -> bool) {
        for (i, r) in rewards.iter().enumerate() {
            self.running[i] += r;
            if done(i) {
                if self.finished.len() == REWARD_WINDOW {
                    self.finished.pop_front();
                }
                self.finished.push_back(self.running[i]);
                self.running[i] = 0.0;
            }
        }
    }

    /// Mean of the finished returns, summed in order (`None` if none finished yet).
    pub fn mean(&self) -> Option<f64> {
        (!self.finished.is_empty()).then(|| self.finished.iter().sum::<f64>() / self.finished.len() as f64)
    }
}
