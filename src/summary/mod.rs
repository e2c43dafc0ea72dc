//! `shac summarise DIR`: every run folder under DIR (at any depth) grouped by task × algo from
//! its `config.toml`, with the statistics of a comparison across seeds (per group: n, the final
//! training reward's mean ± std and 95 % CI, the deterministic evaluation, env steps, sim steps
//! and wall time per run; against a baseline algo of the same task: Welch's p on the means and
//! Brown–Forsythe's p on the variances), a Markdown table and learning curves per task.
//!
//! A cell whose runs end at fewer training steps than the baseline's (the seed paper's AoBG runs
//! stop at its "LIMIT") is tested against the baseline's runs read at the cell's budget, the
//! smallest final `env_steps` of its runs ([`GroupSummary::baseline_at_env_steps`]; the table
//! marks those p-values "(at N)").
//!
//! The final training reward is the last epoch's `episode_reward`, the mean return of the last
//! 100 finished training episodes, as the SHAC reference reports it (Xu et al. 2022, §5). The
//! deterministic evaluation is the run's `eval.json` (`shac eval RUN --json`), when present.
//! Wall time per run is the sum of the epochs' wall times with any epoch longer than 5× the
//! run's median epoch counted as 5× the median: a run paused (SIGSTOP) while another process
//! measured the machine holds the pause in one epoch, which is not the run's cost.
//!
//! **At an equal budget** (`--at-env-steps N`, [`RunRecord::cut_at_env_steps`]): every run is
//! read only up to its last epoch with at most N training steps, so the whole table (means,
//! evaluations, plots) stands at the same number of training steps. A run cut short has no deterministic evaluation (its
//! `eval.json` is of the final policy).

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

impl RunRecord {
    /// The run as it stood at its last epoch with `env_steps ≤ max_env_steps`: later epochs are
    /// dropped, and so is the evaluation if any epoch was (it belongs to the final policy).
    pub fn cut_at_env_steps(mut self, max_env_steps: u64) -> Self {
        let keep = self.rows.iter().take_while(|r| r.env_steps <= max_env_steps).count();
        if keep < self.rows.len() {
            self.rows.truncate(keep);
            self.eval = None;
        }
        self
    }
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
    /// The training steps at which the baseline's runs were read for the two tests, when this
    /// cell's runs end at fewer steps than the baseline's (`None`: every run at its own end).
    /// A variant that stops early is compared with the baseline at the same budget.
    pub baseline_at_env_steps: Option<u64>,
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
    /// The run folders left out: no episode had finished by their last epoch.
    pub without_reward: Vec<PathBuf>,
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
    let last = |r: &&RunRecord| r.rows.last().expect("filtered on a last row").clone();
    let mut groups = Vec::new();
    for ((task, _, algo), mut rs) in by.clone() {
        rs.sort_by_key(|r| r.seed);
        let x = finals(&rs);
        let budget = rs.iter().map(|r| last(r).env_steps).min().expect("at least one run");
        let base_runs = by.iter().find(|((t, _, a), _)| *t == task && a == baseline && algo != baseline).map(|(_, b)| b);
        let cut_base = base_runs.filter(|b| b.iter().any(|r| last(r).env_steps > budget));
        let base = match cut_base {
            Some(b) => {
                let cut: Vec<RunRecord> = b.iter().map(|r| (*r).clone().cut_at_env_steps(budget)).collect();
                Some(finals(&cut.iter().collect::<Vec<_>>()))
            }
            None => base_runs.map(|b| finals(b)),
        };
        let vs = |f: fn(&[f64], &[f64]) -> Option<f64>| base.as_ref().and_then(|b| f(&x, b));
        let evals: Vec<f64> = rs.iter().filter_map(|r| r.eval).collect();
        let n = rs.len() as f64;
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
            baseline_at_env_steps: cut_base.map(|_| budget),
            welch_p: vs(welch_p),
            brown_forsythe_p: vs(brown_forsythe_p),
            final_rewards: x,
            task,
            algo,
        });
    }
    let without_reward =
        runs.iter().filter(|r| r.rows.last().is_none_or(|l| l.episode_reward.is_none())).map(|r| r.dir.clone()).collect();
    Summary { baseline: baseline.to_string(), groups, without_reward }
}

fn steps(x: f64) -> String {
    if x >= 1e6 {
        format!("{:.2}M", x / 1e6)
    } else if x >= 1e4 {
        format!("{:.1}k", x / 1e3)
    } else {
        format!("{x:.0}")
    }
}

fn wall(seconds: f64) -> String {
    if seconds >= 60.0 { format!("{:.1} min", seconds / 60.0) } else { format!("{seconds:.1} s") }
}

fn p_cell(p: Option<f64>, baseline_at: Option<u64>) -> String {
    let p = p.map_or("–".into(), |p| if p < 1e-3 { format!("{p:.1e}") } else { format!("{p:.3}") });
    match baseline_at {
        Some(n) => format!("{p} (at {})", steps(n as f64)),
        None => p,
    }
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
            let eval = g.eval.map_or("–".into(), |e| format!("{} (n={})", mean_pm_std(e.mean, e.std, g.eval_n), g.eval_n));
            s += &format!(
                "| {} | {} | {} | {} | {ci} | {} | {eval} | {} | {} | {} | {} | {} |\n",
                g.task,
                g.algo,
                g.n,
                mean_pm_std(r.mean, r.std, g.n),
                per_seed.join(", "),
                steps(g.env_steps),
                g.sim_steps.map_or("–".into(), steps),
                wall(g.wall_seconds),
                p_cell(g.welch_p, g.baseline_at_env_steps),
                p_cell(g.brown_forsythe_p, g.baseline_at_env_steps),
            );
        }
        s
    }
}

/// "mean ± std" over n runs; a single run has no spread, so just its value.
fn mean_pm_std(mean: f64, std: f64, n: usize) -> String {
    if n > 1 {
        format!("{mean:.0} ± {std:.0}")
    } else {
        format!("{mean:.0}")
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::metrics::{rewrite, EpochMetrics};
    use crate::train::{Algo, TrainConfig};

    /// Writes a run folder as `shac train` does: config.toml, metrics.csv, and eval.json.
    fn write_run(root: &Path, algo: Algo, seed: u64, final_reward: f64, eval: Option<f64>, sim_per_epoch: u64) {
        let dir = root.join(format!("ant_{}_s{seed}", algo.name()));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = TrainConfig { env: "ant".into(), algo, seed, ..TrainConfig::default() };
        std::fs::write(dir.join("config.toml"), toml::to_string(&cfg).unwrap()).unwrap();
        // Three epochs of 2048 steps and 10 s each, the second paused for 100 s.
        let rows: Vec<EpochMetrics> = (0..3)
            .map(|e| EpochMetrics {
                epoch: e,
                env_steps: 2048 * (e as u64 + 1),
                sim_steps: sim_per_epoch * (e as u64 + 1),
                wall_seconds: [10.0, 120.0, 130.0][e],
                episode_reward: Some(if e == 2 { final_reward } else { 0.0 }),
                ..Default::default()
            })
            .collect();
        rewrite(&dir, &rows).unwrap();
        if let Some(v) = eval {
            std::fs::write(dir.join(crate::sweep::EVAL_FILE), format!("{{\"mean_return\":{v},\"std_return\":0.0,\"episodes\":8}}")).unwrap();
        }
    }

    /// A synthetic folder of runs with the README's Ant final rewards (SHAC and shac-td, five
    /// seeds each): the table's statistics equal the hand-computed ones (mean, std, CI and the
    /// p-values as SciPy gives them), steps and pause-free wall come from the metrics.
    #[test]
    fn summarises_synthetic_runs() {
        let root = std::env::temp_dir().join(format!("shac-summary-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let shac = [5936.0, 5315.0, 5824.0, 6028.0, 5889.0];
        let td = [5567.0, 5435.0, 5627.0, 5163.0, 5545.0];
        for (s, (a, b)) in shac.iter().zip(&td).enumerate() {
            write_run(&root.join("nested"), Algo::Shac, s as u64, *a, Some(a + 100.0), 2048);
            write_run(&root, Algo::ShacTd, s as u64, *b, (s < 3).then_some(*b), 2048 * 2);
        }
        let runs = find_runs(&root).unwrap();
        assert_eq!(runs.len(), 10);
        let summary = summarise(&runs, "shac");
        let [base, other] = &summary.groups[..] else { panic!("two groups: {:?}", summary.groups) };
        assert_eq!((base.algo.as_str(), base.n, other.algo.as_str(), other.n), ("shac", 5, "shac-td", 5));
        assert_eq!(base.final_rewards, shac);
        assert!((base.final_reward.mean - 5798.4).abs() < 1e-9 && (base.final_reward.std - 280.2629122805941).abs() < 1e-9);
        assert!((other.final_reward.ci95.unwrap() - 228.21230327879812).abs() < 1e-6);
        assert_eq!((base.welch_p, base.brown_forsythe_p), (None, None));
        assert!((other.welch_p.unwrap() - 0.06348012516019802).abs() < 1e-9);
        assert!((other.brown_forsythe_p.unwrap() - 0.7239011895693632).abs() < 1e-9);
        assert!((base.eval.unwrap().mean - 5898.4).abs() < 1e-9);
        assert_eq!(other.eval_n, 3);
        assert_eq!((base.env_steps, base.sim_steps, other.sim_steps), (6144.0, Some(6144.0), Some(12288.0)));
        // Epochs of 10, 110 and 10 s: the paused one counts as 5 × the median, 50 s.
        assert!((base.wall_seconds - 70.0).abs() < 1e-9, "{}", base.wall_seconds);
        let md = summary.markdown();
        assert!(md.contains("| ant | shac-td | 5 | 5467 ± 184 | [5239, 5696] | 5567, 5435, 5627, 5163, 5545 | 5543 ± 98 (n=3) | 6144 | 12.3k | 1.2 min | 0.063 | 0.724 |"), "{md}");
        // One run has no spread to show.
        assert_eq!((mean_pm_std(1383.4, 0.0, 1), mean_pm_std(1383.4, 12.6, 2)), ("1383".to_string(), "1383 ± 13".to_string()));
        let pngs = plot_tasks(&runs, &root.join("summary")).unwrap();
        assert_eq!(pngs.len(), 3);
        assert!(pngs.iter().all(|p| std::fs::read(p).unwrap()[1..4] == *b"PNG"));
        std::fs::remove_dir_all(&root).unwrap();
    }

    /// A variant that stops early is tested against the baseline read at its own budget: the
    /// baseline's rewards at that epoch, not at the baseline's end, and the table says so.
    #[test]
    fn early_stoppers_are_compared_at_their_budget() {
        let run = |algo: &str, seed: u64, rewards: &[f64]| RunRecord {
            dir: format!("{algo}{seed}").into(),
            env: "ant".into(),
            algo: algo.into(),
            seed,
            rows: rewards
                .iter()
                .enumerate()
                .map(|(e, &r)| CurveRow { epoch: e, env_steps: 100 * (e as u64 + 1), sim_steps: None, wall_seconds: 1.0, episode_reward: Some(r) })
                .collect(),
            eval: None,
        };
        let at_300 = [10.0, 12.0, 15.0];
        let early = [1.0, 2.0, 4.0];
        let mut runs: Vec<RunRecord> = (0..3).map(|s| run("shac", s, &[0.0, 0.0, at_300[s as usize], 99.0, 100.0 + s as f64])).collect();
        runs.extend((0..3).map(|s| run("aobg-theo", s, &[0.0, 0.0, early[s as usize]])));
        let summary = summarise(&runs, "shac");
        let g = summary.groups.iter().find(|g| g.algo == "aobg-theo").unwrap();
        assert_eq!(g.baseline_at_env_steps, Some(300));
        assert_eq!(g.welch_p, welch_p(&early, &at_300));
        assert_eq!(g.brown_forsythe_p, brown_forsythe_p(&early, &at_300));
        assert!(summary.markdown().contains(&format!("| {} (at 300) |", p_cell(g.welch_p, None))), "{}", summary.markdown());
        let base = summary.groups.iter().find(|g| g.algo == "shac").unwrap();
        assert_eq!((base.baseline_at_env_steps, base.final_rewards.clone()), (None, vec![100.0, 101.0, 102.0]));
    }

    /// Cutting at a budget keeps the epochs up to it, and drops the final policy's evaluation
    /// only when epochs were dropped.
    #[test]
    fn cut_at_env_steps_keeps_the_epochs_within_the_budget() {
        let row = |e: usize| CurveRow {
            epoch: e,
            env_steps: 100 * (e as u64 + 1),
            sim_steps: None,
            wall_seconds: e as f64,
            episode_reward: Some(e as f64),
        };
        let rows = (0..5).map(row).collect();
        let run = RunRecord { dir: "r".into(), env: "ant".into(), algo: "shac".into(), seed: 0, rows, eval: Some(9.0) };
        let cut = run.clone().cut_at_env_steps(350);
        assert_eq!((cut.rows.len(), cut.rows.last().unwrap().env_steps, cut.eval), (3, 300, None));
        let whole = run.clone().cut_at_env_steps(500);
        assert_eq!((whole.rows.len(), whole.eval), (5, Some(9.0)));
        assert!(run.cut_at_env_steps(50).rows.is_empty());
    }
}
