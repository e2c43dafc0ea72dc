//! `shac probe rollout`: N environments of a task stepped with given actions, as JSON, so that
//! another client of the batch (the Python package's `shac.make(...).step`) can be compared with
//! the command line bit for bit.
//!
//! The batch is the trainer's: [`BatchedEnv::new`] with the task built from the shipped
//! `configs/<env>_shac.toml` (with `overrides`), `num_envs` environments, streams seeded from
//! `seed`; episodes reset inside the step. The schema is in `docs/probes.md`.

use serde::{Deserialize, Serialize};

use crate::envs::registry::{self, TaskVisitor};
use crate::envs::scene::Scene;
use crate::envs::BatchedEnv;
use crate::probe::ProbeError;
use crate::train::config::{Algo, TrainConfig};
use crate::train::presets::preset;

/// Input of `shac probe rollout`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RolloutInput {
    env: String,
    num_envs: usize,
    seed: u64,
    #[serde(default)]
    overrides: Vec<String>,
    /// [T][N][act_dim].
    actions: Vec<Vec<Vec<f64>>>,
}

/// One step's outputs, environment-major.
#[derive(Debug, Serialize)]
struct StepRecord {
    obs: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<Vec<f64>>,
}

/// Output of `shac probe rollout`.
#[derive(Debug, Serialize)]
pub struct RolloutOutput {
    reset_obs: Vec<Vec<f64>>,
    steps: Vec<StepRecord>,
}

struct Roll<'a> {
    input: &'a RolloutInput,
    config: TrainConfig,
}

impl TaskVisitor for Roll<'_> {
    type Output = Result<RolloutOutput, ProbeError>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        let (od, ad, n) = (task.obs_dim(), task.act_dim(), self.config.num_envs);
        let rows = |v: Vec<f64>, d: usize| v.chunks(d).map(<[f64]>::to_vec).collect::<Vec<_>>();
        let mut env = BatchedEnv::new(task, n, self.config.seed, self.config.stochastic_init);
        let reset_obs = rows(env.observations(), od);
        let mut steps = Vec::with_capacity(self.input.actions.len());
        for (t, a) in self.input.actions.iter().enumerate() {
            if a.len() != n || a.iter().any(|r| r.len() != ad) {
                let reason = format!("step {t}: expected {n} rows of {ad} numbers (num_envs × act_dim)");
                return Err(ProbeError::Shape { field: "actions", reason });
            }
            let out = env.step(&a.concat());
            steps.push(StepRecord {
                obs: rows(out.obs, od),
                rewards: out.rewards,
                terminated: out.terminated,
                truncated: out.truncated,
                final_obs: rows(out.obs_before_reset, od),
            });
        }
        Ok(RolloutOutput { reset_obs, steps })
    }
}

/// Runs the rollout of `input`.
pub fn rollout(input: RolloutInput) -> Result<RolloutOutput, ProbeError> {
    let shape = |reason: String| ProbeError::Shape { field: "env", reason };
    let text = preset(&input.env, Algo::Shac).ok_or_else(|| shape(format!("unknown task {:?}", input.env)))?;
    let mut overrides = input.overrides.clone();
    overrides.extend([format!("num_envs={}", input.num_envs), format!("seed={}", input.seed)]);
    let origin = format!("configs/{}_shac.toml", input.env);
    let config = TrainConfig::from_toml(text, std::path::Path::new(&origin), &overrides)
        .map_err(|e| ProbeError::Shape { field: "overrides", reason: e.to_string() })?;
    let snu = config.snu_options();
    let env = config.env.clone();
    registry::build(&env, &snu, Roll { input: &input, config: config.clone() }).map_err(|e| shape(e.to_string()))?
}
