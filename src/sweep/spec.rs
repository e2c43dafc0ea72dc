//! The sweep specification: a TOML file listing tasks × algos × seeds and `--set` overrides,
//! expanded into one [`RunSpec`] per run.
//!
//! ```toml
//! tasks = ["ant", "hopper"]
//! algos = ["shac", "shac-td", "shac-td-seed"]
//! seeds = [0, 1, 2, 3, 4]
//! epochs = 1000                       # optional: overrides every run's epochs
//! set = ["save_interval=50"]          # optional: `--set` overrides for every run
//! eval_episodes = 8                   # optional: `shac eval` after each run (eval.json)
//!
//! [task_set]                          # optional: overrides for one task only
//! hopper = ["epochs=2000"]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::envs::registry::TASK_NAMES;
use crate::train::config::{Algo, TrainConfig};
use crate::train::presets::preset;

/// A sweep file as written.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Task names (`shac train --env`).
    pub tasks: Vec<String>,
    /// Variant names (`shac train --algo`).
    pub algos: Vec<String>,
    /// Run seeds.
    pub seeds: Vec<u64>,
    /// Epochs of every run (else each shipped config's own).
    #[serde(default)]
    pub epochs: Option<usize>,
    /// `key=value` overrides for every run, applied in order.
    #[serde(default)]
    pub set: Vec<String>,
    /// Per task, overrides applied after `set`.
    #[serde(default)]
    pub task_set: BTreeMap<String, Vec<String>>,
    /// Episodes of the deterministic evaluation after each run (none if absent).
    #[serde(default)]
    pub eval_episodes: Option<usize>,
}

/// One run of a sweep: what `shac train` is called with.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// The run folder's name, `<task>_<algo>_s<seed>`.
    pub name: String,
    /// Task.
    pub env: String,
    /// Variant.
    pub algo: Algo,
    /// Seed.
    pub seed: u64,
    /// Every `--set` override of the run, in order (epochs included).
    pub overrides: Vec<String>,
}

/// Why a sweep file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("cannot read sweep spec {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid sweep spec.
    #[error("sweep spec {path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong (toml's message with line and column, or the field and the reason).
        message: String,
    },
}

impl SweepSpec {
    /// Reads and checks the spec at `path`.
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Read { path: path.into(), source })?;
        Self::parse(&text, path)
    }

    /// Parses `text` (named `origin` in errors) and checks it: names known, lists non-empty,
    /// every run's configuration valid.
    pub fn parse(text: &str, origin: &Path) -> Result<Self, SpecError> {
        let invalid = |message: String| SpecError::Invalid { path: origin.into(), message };
        let spec: SweepSpec = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        for (field, empty) in [("tasks", spec.tasks.is_empty()), ("algos", spec.algos.is_empty()), ("seeds", spec.seeds.is_empty())] {
            if empty {
                return Err(invalid(format!("`{field}` must list at least one entry")));
            }
        }
        for t in spec.tasks.iter().chain(spec.task_set.keys()) {
            if !TASK_NAMES.contains(&t.as_str()) {
                return Err(invalid(format!("unknown task {t:?} (available: {})", TASK_NAMES.join(", "))));
            }
        }
        for a in &spec.algos {
            if Algo::from_name(a).is_none() {
                let names: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
                return Err(invalid(format!("unknown algo {a:?} (available: {})", names.join(", "))));
            }
        }
        if spec.eval_episodes == Some(0) {
            return Err(invalid("`eval_episodes` must be at least 1".into()));
        }
        spec.check_runs(origin)?;
        Ok(spec)
    }

    /// The spec with `extra` `key=value` overrides (`shac sweep --set`) after its own `set`, for
    /// every run; checked as [`SweepSpec::parse`] checks a file (`origin` names it in errors).
    pub fn with_overrides(mut self, extra: &[String], origin: &Path) -> Result<Self, SpecError> {
        self.set.extend(extra.iter().cloned());
        self.check_runs(origin)?;
        Ok(self)
    }

    /// Every run must have a shipped config and a valid configuration before anything runs.
    fn check_runs(&self, origin: &Path) -> Result<(), SpecError> {
        for run in self.runs() {
            run.config().map_err(|e| SpecError::Invalid { path: origin.into(), message: format!("run {}: {e}", run.name) })?;
        }
        Ok(())
    }

    /// The runs, task-major then algo then seed, in the file's order.
    pub fn runs(&self) -> Vec<RunSpec> {
        let mut out = Vec::new();
        for env in &self.tasks {
            for algo in self.algos.iter().filter_map(|a| Algo::from_name(a)) {
                for &seed in &self.seeds {
                    let mut overrides = vec![format!("seed={seed}")];
                    overrides.extend(self.epochs.map(|e| format!("epochs={e}")));
                    overrides.extend(self.set.iter().cloned());
                    overrides.extend(self.task_set.get(env).into_iter().flatten().cloned());
                    out.push(RunSpec { name: format!("{env}_{}_s{seed}", algo.name()), env: env.clone(), algo, seed, overrides });
                }
            }
        }
        out
    }
}

impl RunSpec {
    /// The run's resolved configuration: the shipped config with the overrides.
    pub fn config(&self) -> Result<TrainConfig, String> {
        let text = preset(&self.env, self.algo).ok_or_else(|| format!("no shipped config for {} × {}", self.env, self.algo.name()))?;
        let origin = format!("configs/{}_{}.toml", self.env, self.algo.name().replace('-', "_"));
        TrainConfig::from_toml(text, Path::new(&origin), &self.overrides).map_err(|e| e.to_string())
    }

    /// The arguments of `shac` that start this run fresh in `dir`. `--force`, because the sweep
    /// has already made `dir` for the run's `train.log`; a fresh start is chosen only where `dir`
    /// holds no checkpoint, and `shac train` never trains over a checkpoint, forced or not.
    pub fn train_args(&self, dir: &Path) -> Vec<String> {
        let mut args = vec!["train".into(), "--env".into(), self.env.clone(), "--algo".into(), self.algo.name().into()];
        for o in &self.overrides {
            args.extend(["--set".into(), o.clone()]);
        }
        args.extend(["--out".into(), dir.display().to_string(), "--force".into(), "--quiet".into()]);
        args
    }
}

/// The arguments of `shac` that continue the run in `dir` from its checkpoint.
pub fn resume_args(dir: &Path) -> Vec<String> {
    vec!["train".into(), "--resume".into(), dir.display().to_string(), "--quiet".into()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
tasks = ["cartpole", "ant"]
algos = ["shac", "shac-td-seed"]
seeds = [0, 3]
epochs = 4
set = ["num_envs=8"]
[task_set]
ant = ["horizon=16"]
"#;

    /// Tasks × algos × seeds, task-major; overrides in the order seed, epochs, set, task_set.
    #[test]
    fn expands_the_product_in_order() {
        let spec = SweepSpec::parse(SPEC, Path::new("s.toml")).unwrap();
        let runs = spec.runs();
        let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            ["cartpole_shac_s0", "cartpole_shac_s3", "cartpole_shac-td-seed_s0", "cartpole_shac-td-seed_s3", "ant_shac_s0", "ant_shac_s3", "ant_shac-td-seed_s0", "ant_shac-td-seed_s3"]
        );
        assert_eq!(runs[5].overrides, ["seed=3", "epochs=4", "num_envs=8", "horizon=16"]);
        let cfg = runs[5].config().unwrap();
        assert_eq!((cfg.seed, cfg.epochs, cfg.num_envs, cfg.horizon, cfg.algo), (3, 4, 8, 16, Algo::Shac));
        assert_eq!(
            runs[0].train_args(Path::new("d/x")),
            ["train", "--env", "cartpole", "--algo", "shac", "--set", "seed=0", "--set", "epochs=4", "--set", "num_envs=8", "--out", "d/x", "--force", "--quiet"]
        );
    }

    /// Bad specs are refused with the file and the reason: unknown names, empty lists, a run
    /// whose configuration is invalid (named), an unknown key (with its line).
    #[test]
    fn bad_specs_name_the_problem() {
        let cases = [
            (SPEC.replace("\"ant\"]", "\"antt\"]"), "unknown task \"antt\""),
            (SPEC.replace("\"shac-td-seed\"", "\"shac-tdd\""), "unknown algo \"shac-tdd\""),
            (SPEC.replace("seeds = [0, 3]", "seeds = []"), "`seeds` must list"),
            (SPEC.replace("num_envs=8", "num_envs=0"), "run cartpole_shac_s0: config key `num_envs`"),
            (SPEC.replace("epochs = 4", "epochs = 4\nepoch = 3"), "line 6"),
        ];
        for (text, expected) in cases {
            let err = SweepSpec::parse(&text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(err.starts_with("sweep spec s.toml: ") && err.contains(expected), "{err}");
        }
    }

    /// `--set` overrides follow the file's own `set` in every run, and a bad one is refused with
    /// the run and the key.
    #[test]
    fn command_line_overrides_follow_the_file() {
        let spec = SweepSpec::parse(SPEC, Path::new("s.toml")).unwrap();
        let more = spec.clone().with_overrides(&["horizon=8".into()], Path::new("s.toml")).unwrap();
        assert_eq!(more.runs()[0].overrides, ["seed=0", "epochs=4", "num_envs=8", "horizon=8"]);
        assert_eq!(more.runs()[5].overrides, ["seed=3", "epochs=4", "num_envs=8", "horizon=8", "horizon=16"]);
        let err = spec.with_overrides(&["num_envs=0".into()], Path::new("s.toml")).unwrap_err().to_string();
        assert!(err.starts_with("sweep spec s.toml: run cartpole_shac_s0: config key `num_envs`"), "{err}");
    }

    /// The shipped sweep specs (`configs/sweeps/`) parse, and every run they list has a valid
    /// configuration.
    #[test]
    fn shipped_specs_parse() {
        let specs = [
            ("seed_claims_ant_hopper", include_str!("../../configs/sweeps/seed_claims_ant_hopper.toml"), 30),
            ("seed_claims_ant_hopper_aobg", include_str!("../../configs/sweeps/seed_claims_ant_hopper_aobg.toml"), 20),
            ("seed_claims_humanoid", include_str!("../../configs/sweeps/seed_claims_humanoid.toml"), 15),
            ("seed_claims_snu", include_str!("../../configs/sweeps/seed_claims_snu.toml"), 6),
            ("cartpole_smoke", include_str!("../../configs/sweeps/cartpole_smoke.toml"), 14),
        ];
        for (name, text, runs) in specs {
            let spec = SweepSpec::parse(text, Path::new(name)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(spec.runs().len(), runs, "{name}");
        }
    }
}
