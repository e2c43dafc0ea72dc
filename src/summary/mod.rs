//! `shac summarise DIR`: every run folder under DIR (at any depth) grouped by task × algo from
//! its `config.toml`, with the statistics of a comparison across seeds (per group: n, the final
//! training reward's mean ± std and 95 % CI, the deterministic evaluation, env steps, sim steps
//! and wall time per run; against a baseline algo of the same task: Welch's p on the means and
//! Brown–Forsythe's p on the variances), a Markdown table and learning curves per task.
//!
//! The final training reward is the last epoch's `episode_reward`, the mean return of the last
//! 100 finished training episodes, as the SHAC reference reports it (Xu et al. 2022, §5). The
//! deterministic evaluation is the run's `eval.json` (`shac eval RUN --json`), when present.
//! Wall time per run is the sum of the epochs' wall times with any epoch longer than 5× the
//! run's median epoch counted as the median: a run paused (SIGSTOP) while another process
//! measured the machine holds the pause in one epoch, which is not the run's cost.

pub mod cli;
pub mod stats;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::train::plot::{plot_learning_curves, CurveGroup, XAxis};
use stats::{brown_forsythe_p, ci95_half_width, mean_std, welch_p};

/// One epoch of a run, as `summarise` reads it from `metrics.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    /// Epoch.
    pub epoch: usize,
    /// Training-rollout steps so far.
    pub env_steps: u64,
    /// Every simulated step so far (`None` for runs written before the column existed).
    pub sim_steps: Option<u64>,
    /// Training seconds so far.
    pub wall_seconds: f64,
    /// Mean return of the last 100 finished episodes, if any finished.
    pub episode_reward: Option<f64>,
}

/// One run folder.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// The folder.
    pub dir: PathBuf,
    /// Task.
    pub env: String,
    /// Variant name.
    pub algo: String,
    /// Seed.
    pub seed: u64,
    /// Its epochs.
    pub rows: Vec<CurveRow>,
    /// The deterministic evaluation's mean return, if `eval.json` exists.
    pub eval: Option<f64>,
}

#[derive(Deserialize)]
struct ConfigHead {
    env: String,
    algo: String,
    seed: u64,
}

#[derive(Deserialize)]
struct EvalHead {
    mean_return: f64,
}

/// Reads `metrics.csv` by column name.
pub fn read_curve(path: &Path) -> Result<Vec<CurveRow>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let need = |name: &str| col(name).ok_or_else(|| format!("{}: no column `{name}`", path.display()));
    let (ce, cs, cw, cr) = (need("epoch")?, need("env_steps")?, need("wall_seconds")?, need("episode_reward")?);
    let csim = col("sim_steps");
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| format!("{}:{}: bad `{what}`", path.display(), i + 2);
        let get = |c: usize| f.get(c).copied().unwrap_or("");
        out.push(CurveRow {
            epoch: get(ce).parse().map_err(|_| bad("epoch"))?,
            env_steps: get(cs).parse().map_err(|_| bad("env_steps"))?,
            sim_steps: csim.map(|c| get(c).parse().map_err(|_| bad("sim_steps"))).transpose()?,
            wall_seconds: get(cw).parse().map_err(|_| bad("wall_seconds"))?,
            episode_reward: match get(cr) {
                "" => None,
                v => Some(v.parse().map_err(|_| bad("episode_reward"))?),
            },
        });
    }
    Ok(out)
}

/// Every run folder (holding `config.toml` and `metrics.csv`) under `root`, at any depth,
/// sorted by path.
pub fn find_runs(root: &Path) -> Result<Vec<RunRecord>, String> {
    let mut dirs = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("config.toml").is_file() && d.join("metrics.csv").is_file() {
            dirs.push(d);
            continue;
        }
        let entries = std::fs::read_dir(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        stack.extend(entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()));
    }
    dirs.sort();
    if dirs.is_empty() {
        return Err(format!("{}: no run folders (config.toml + metrics.csv) in it", root.display()));
    }
    dirs.into_iter().map(read_run).collect()
}

fn read_run(dir: PathBuf) -> Result<RunRecord, String> {
    let cfg_path = dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path).map_err(|e| format!("{}: {e}", cfg_path.display()))?;
    let head: ConfigHead = toml::from_str(&text).map_err(|e| format!("{}: {e}", cfg_path.display()))?;
    let rows = read_curve(&dir.join("metrics.csv"))?;
    let eval_path = dir.join(crate::sweep::EVAL_FILE);
    let eval = if eval_path.is_file() {
        let t = std::fs::read_to_string(&eval_path).map_err(|e| format!("{}: {e}", eval_path.display()))?;
        Some(serde_json::from_str::<EvalHead>(&t).map_err(|e| format!("{}: {e}", eval_path.display()))?.mean_return)
    } else {
        None
    };
    Ok(RunRecord { dir, env: head.env, algo: head.algo, seed: head.seed, rows, eval })
}

/// The wall time of a run without pauses (module doc).
pub fn wall_without_pauses(rows: &[CurveRow]) -> f64 {
    let mut deltas: Vec<f64> = std::iter::once(0.0)
        .chain(rows.iter().map(|r| r.wall_seconds))
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1] - w[0])
        .collect();
    if deltas.is_empty() {
        return 0.0;
    }
    let mut sorted = deltas.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let median = if n % 2 == 1 { sorted[n / 2] } else { (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0 };
    deltas.iter_mut().for_each(|d| *d = d.min(5.0 * median));
    deltas.iter().sum()
}

/// A mean, a sample std and the 95 % CI half-width over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
    /// t₀.₉₇₅ · std/√n (`None` for one value).
    pub ci95: Option<f64>,
}

impl Spread {
    fn of(x: &[f64]) -> Option<Self> {
        if x.is_empty() {
            return None;
        }
        let (mean, std) = mean_std(x);
        Some(Spread { mean, std, ci95: ci95_half_width(x) })
    }
}

/// One task × algo cell of the table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupSummary {
    /// Task.
    pub task: String,
    /// Variant.
    pub algo: String,
    /// Runs (seeds) with at least one finished episode.
    pub n: usize,
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// Each run's final training reward, in seed order.
    pub final_rewards: Vec<f64>,
    /// Their mean ± std and CI.
    pub final_reward: Spread,
    /// The deterministic evaluations' mean ± std over the runs that have one.
    pub eval: Option<Spread>,
    /// How many runs have an evaluation.
    pub eval_n: usize,
    /// Mean training-rollout steps per run.
    pub env_steps: f64,
    /// Mean simulated steps per run (`None` if a run predates the column).
    pub sim_steps: Option<f64>,
    /// Mean wall seconds per run (pauses removed).
    pub wall_seconds: f64,
    /// Welch's two-sided p on the final rewards' means against the baseline algo.
    pub welch_p: Option<f64>,
    /// Brown–Forsythe's p on their variances against the baseline algo.
    pub brown_forsythe_p: Option<f64>,
}

/// The summary of a folder of runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The algo every other algo of a task is tested against.
    pub baseline: String,
    /// One cell per task × algo, sorted by task, then algo in [`crate::train::Algo::ALL`]
    /// order.
    pub groups: Vec<GroupSummary>,
}

fn algo_rank(name: &str) -> usize {
    crate::train::Algo::ALL.iter().position(|a| a.name() == name).unwrap_or(usize::MAX)
}

/// Groups `runs` by task × algo and computes the statistics against `baseline`.
pub fn summarise(runs: &[RunRecord], baseline: &str) -> Summary {
    let mut by: BTreeMap<(String, usize, String), Vec<&RunRecord>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.rows.last().is_some_and(|l| l.episode_reward.is_some())) {
        by.entry((r.env.clone(), algo_rank(&r.algo), r.algo.clone())).or_default().push(r);
    }
    let finals = |rs: &[&RunRecord]| -> Vec<f64> { rs.iter().filter_map(|r| r.rows.last().and_then(|l| l.episode_reward)).collect() };
    let mut groups = Vec::new();
    for ((task, _, algo), mut rs) in by.clone() {
        rs.sort_by_key(|r| r.seed);
        let x = finals(&rs);
        let base = by.iter().find(|((t, _, a), _)| *t == task && a == baseline).map(|(_, b)| finals(b));
        let vs = |f: fn(&[f64], &[f64]) -> Option<f64>| base.as_ref().filter(|_| algo != baseline).and_then(|b| f(&x, b));
        let evals: Vec<f64> = rs.iter().filter_map(|r| r.eval).collect();
        let n = rs.len() as f64;
        let last = |r: &&RunRecord| r.rows.last().expect("filtered on a last row").clone();
        let sims: Option<Vec<u64>> = rs.iter().map(|r| last(r).sim_steps).collect();
        groups.push(GroupSummary {
            n: rs.len(),
            seeds: rs.iter().map(|r| r.seed).collect(),
            final_reward: Spread::of(&x).expect("at least one run"),
            eval: Spread::of(&evals),
            eval_n: evals.len(),
            env_steps: rs.iter().map(|r| last(r).env_steps as f64).sum::<f64>() / n,
            sim_steps: sims.map(|s| s.iter().map(|&v| v as f64).sum::<f64>() / n),
            wall_seconds: rs.iter().map(|r| wall_without_pauses(&r.rows)).sum::<f64>() / n,
            welch_p: vs(welch_p),
            brown_forsythe_p: vs(brown_forsythe_p),
            final_rewards: x,
            task,
            algo,
        });
    }
    Summary { baseline: baseline.to_string(), groups }
}

fn steps(x: f64) -> String {
    format!("{:.2}M", x / 1e6)
}

fn p_cell(p: Option<f64>) -> String {
    p.map_or("–".into(), |p| if p < 1e-3 { format!("{p:.1e}") } else { format!("{p:.3}") })
}

impl Summary {
    /// The Markdown table, one row per task × algo.
    pub fn markdown(&self) -> String {
        let b = &self.baseline;
        let mut s = format!(
            "| task | algo | n | final training reward (mean ± std) | 95% CI | per seed | deterministic eval | env steps | sim steps | wall per run | p means vs {b} (Welch) | p variances vs {b} (Brown–Forsythe) |\n"
        );
        s += "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        for g in &self.groups {
            let r = g.final_reward;
            let ci = r.ci95.map_or("–".into(), |h| format!("[{:.0}, {:.0}]", r.mean - h, r.mean + h));
            let per_seed: Vec<String> = g.final_rewards.iter().map(|x| format!("{x:.0}")).collect();
            let eval = g.eval.map_or("–".into(), |e| format!("{:.0} ± {:.0} (n={})", e.mean, e.std, g.eval_n));
            s += &format!(
                "| {} | {} | {} | {:.0} ± {:.0} | {ci} | {} | {eval} | {} | {} | {:.1} min | {} | {} |\n",
                g.task,
                g.algo,
                g.n,
                r.mean,
                r.std,
                per_seed.join(", "),
                steps(g.env_steps),
                g.sim_steps.map_or("–".into(), steps),
                g.wall_seconds / 60.0,
                p_cell(g.welch_p),
                p_cell(g.brown_forsythe_p),
            );
        }
        s
    }
}

/// Draws, per task, the algos' mean ± std learning curves against each x axis into
/// `out/<task>_<axis>.png`; returns the files written. Runs without `sim_steps` are left out
/// of the sim-steps plots.
pub fn plot_tasks(runs: &[RunRecord], out: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut tasks: Vec<&str> = runs.iter().map(|r| r.env.as_str()).collect();
    tasks.sort();
    tasks.dedup();
    let mut written = Vec::new();
    for task in tasks {
        for (axis, suffix) in [(XAxis::EnvSteps, "env_steps"), (XAxis::SimSteps, "sim_steps"), (XAxis::WallSeconds, "wall")] {
            let mut algos: Vec<&str> = runs.iter().filter(|r| r.env == task).map(|r| r.algo.as_str()).collect();
            algos.sort_by_key(|a| (algo_rank(a), a.to_string()));
            algos.dedup();
            let groups: Vec<CurveGroup> = algos
                .iter()
                .map(|algo| CurveGroup {
                    label: algo.to_string(),
                    runs: runs
                        .iter()
                        .filter(|r| r.env == task && r.algo == *algo)
                        .filter(|r| axis != XAxis::SimSteps || r.rows.iter().all(|row| row.sim_steps.is_some()))
                        .map(|r| {
                            r.rows
                                .iter()
                                .filter_map(|row| {
                                    let x = match axis {
                                        XAxis::EnvSteps => row.env_steps as f64,
                                        XAxis::SimSteps => row.sim_steps? as f64,
                                        XAxis::WallSeconds => row.wall_seconds,
                                    };
                                    Some((row.epoch, x, row.episode_reward?))
                                })
                                .collect()
                        })
                        .collect(),
                })
                .filter(|g| !g.runs.is_empty())
                .collect();
            if groups.is_empty() {
                continue;
            }
            let path = out.join(format!("{task}_{suffix}.png"));
            plot_learning_curves(&groups, &format!("{task}: episode reward"), axis, &path)?;
            written.push(path);
        }
    }
    Ok(written)
}
