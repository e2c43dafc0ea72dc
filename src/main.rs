//! The `shac` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use shac::train::config::{Algo, TrainConfig};
use shac::train::presets::preset;
use shac::train::run::{self, TrainOptions};

#[derive(Parser)]
#[command(name = "shac", version, about = "SHAC through a differentiable simulator, every gradient checked")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Re-run every registered gradient check (dot-product test against dual numbers and finite
    /// differences) and print what was verified.
    Check {
        /// Seed of the random inputs and probes.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Random trials per check.
        #[arg(long, default_value_t = 8)]
        trials: usize,
        /// Re-run one failed in-run audit (`RUN/audit_failure_<epoch>.json`) alone and print
        /// the harness's drill-down report.
        #[arg(long, value_name = "FILE")]
        replay: Option<PathBuf>,
    },
    /// Check the evidence a run folder carries: checkpoint and config integrity, provenance,
    /// metrics rows, every gradient audit; writes RUN/audit_report.md and RUN/audit.png. Exit
    /// status 0 only when everything holds.
    Audit {
        /// Run folders.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Print the summaries as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Train a policy: `shac train --env cartpole --algo shac --seed 0 --out runs/cartpole`, or
    /// continue one with `shac train --resume runs/cartpole`.
    Train {
        /// Task (with --algo, selects the shipped config `configs/<env>_<algo>.toml`).
        #[arg(long, default_value = "cartpole")]
        env: String,
        /// Variant: shac, shac-td, shac-td-seed, aobg-theo, aobg-emp, zobg-theo, zobg-emp.
        #[arg(long, default_value = "shac")]
        algo: String,
        /// A TOML config file instead of the shipped one.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run seed (overrides the config's).
        #[arg(long)]
        seed: Option<u64>,
        /// Epochs (overrides the config's).
        #[arg(long)]
        epochs: Option<usize>,
        /// Override any config key: --set key=value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// `snu_humanoid`: a folder with the reference's MASS files (human.xml, muscle284.xml)
        /// instead of the shipped model (the same as --set assets=DIR).
        #[arg(long, value_name = "DIR")]
        assets: Option<PathBuf>,
        /// The run folder.
        #[arg(long, default_value = "runs/run")]
        out: PathBuf,
        /// Continue the run in this folder from its checkpoint.
        #[arg(long, conflicts_with_all = ["config", "seed", "epochs", "overrides", "assets"])]
        resume: Option<PathBuf>,
        /// Stop after this many epochs of this invocation (resume later with --resume).
        #[arg(long)]
        stop_after: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Roll out a trained run's deterministic policy and print its mean return.
    Eval {
        /// The run folder.
        run: PathBuf,
        /// Episodes (default: the config's eval_episodes).
        #[arg(long)]
        episodes: Option<usize>,
        /// Print {"mean_return","std_return","episodes"} as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Overlay learning curves (each path a run folder or a folder of seed runs; mean ± std).
    Plot {
        /// Run folders.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long, default_value = "learning_curves.png")]
        out: PathBuf,
        /// The plot's title.
        #[arg(long, default_value = "episode reward")]
        title: String,
    },
    /// Draw one episode of a run's deterministic policy as an animated GIF (side view).
    Render {
        /// The run folder.
        run: PathBuf,
        /// The GIF to write.
        #[arg(long, default_value = "rollout.gif")]
        out: PathBuf,
    },
    /// Run a sweep (tasks × algos × seeds from SPEC.toml) as run folders DIR/<task>_<algo>_s<seed>:
    /// locally, --jobs at a time, skipping finished runs and resuming unfinished ones; or, with
    /// --emit slurm, write DIR/sweep.sbatch (a Slurm job array, one task per run).
    Sweep(shac::sweep::cli::SweepArgs),
    /// Summarise a folder of runs: per task × algo n, final reward mean ± std and 95% CI,
    /// deterministic eval, env/sim steps, wall per run, Welch and Brown–Forsythe p-values against
    /// a baseline algo; writes DIR/summary.md and learning curves per task.
    Summarise(shac::summary::cli::SummariseArgs),
    /// Read one JSON object on stdin, write one JSON object on stdout (schemas in
    /// docs/probes.md). Exit code 2 on invalid input.
    Probe {
        /// Which probe: `actor-loss` (L₀, L_λ, critic targets, gradient), `aobg` (α rule), or
        /// `dynamics` (mass matrix, bias forces, qacc in MuJoCo's coordinates; reads files, not
        /// stdin).
        #[arg(value_enum)]
        kind: shac::probe::ProbeKind,
        /// `dynamics`: the MJCF model file.
        #[arg(long)]
        model: Option<std::path::PathBuf>,
        /// `dynamics`: the state file, {"qpos": [...], "qvel": [...]} in MuJoCo's coordinates.
        #[arg(long)]
        state: Option<std::path::PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { replay: Some(file), .. } => shac::train::audit::replay::main(&file),
        Command::Check { seed, trials, replay: None } => run_check(seed, trials),
        Command::Audit { runs, json } => shac::train::audit::report::main(&runs, json),
        Command::Train { env, algo, config, seed, epochs, mut overrides, assets, out, resume, stop_after, quiet } => {
            let opts = TrainOptions { stop_after, progress: !quiet };
            overrides.extend(assets.map(|dir| format!("assets={}", toml::Value::String(dir.display().to_string()))));
            report(train(env, algo, config, seed, epochs, overrides, out, resume, &opts))
        }
        Command::Eval { run, episodes, json } => report(eval(run, episodes, json)),
        Command::Plot { runs, out, title } => report(run::plot_runs(&runs, &title, &out).map(|()| println!("wrote {}", out.display())).map_err(Into::into)),
        Command::Render { run, out } => report(shac::render::render_run(&run, &out).map(|steps| println!("wrote {} ({steps} control steps)", out.display())).map_err(Into::into)),
        Command::Sweep(args) => report(shac::sweep::cli::main(args)),
        Command::Summarise(args) => report(shac::summary::cli::main(args)),
        Command::Probe { kind: shac::probe::ProbeKind::Dynamics, model, state } => {
            shac::sim::probe_dynamics::main(model.as_deref(), state.as_deref())
        }
        Command::Probe { kind, .. } => shac::probe::main(kind),
    }
}

fn report(r: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn train(
    env: String,
    algo: String,
    config: Option<PathBuf>,
    seed: Option<u64>,
    epochs: Option<usize>,
    mut overrides: Vec<String>,
    out: PathBuf,
    resume: Option<PathBuf>,
    opts: &TrainOptions,
) -> Result<(), Box<dyn std::error::Error>> {
    let state = if let Some(dir) = resume {
        run::resume(&dir, opts)?
    } else {
        overrides.extend(seed.map(|s| format!("seed={s}")));
        overrides.extend(epochs.map(|e| format!("epochs={e}")));
        let cfg = match config {
            Some(path) => TrainConfig::load(&path, &overrides)?,
            None => {
                let names: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
                let a = Algo::from_name(&algo).ok_or_else(|| format!("unknown --algo {algo:?} ({})", names.join(", ")))?;
                let text = preset(&env, a).ok_or_else(|| format!("no shipped config for --env {env} --algo {algo}; pass --config"))?;
                TrainConfig::from_toml(text, std::path::Path::new(&format!("configs/{env}_{}.toml", algo.replace('-', "_"))), &overrides)?
            }
        };
        run::train(cfg, &out, opts)?
    };
    let last = state.metrics.last();
    println!(
        "epoch {}/{}  env_steps {}  episode_reward {}  wall {:.1}s",
        state.epoch,
        state.config.epochs,
        state.env_steps,
        last.and_then(|m| m.episode_reward).map_or("–".into(), |r| format!("{r:.2}")),
        state.wall_seconds
    );
    Ok(())
}

fn eval(dir: PathBuf, episodes: Option<usize>, json: bool) -> Result<(), Box<dyn std::error::Error>> {
    let episodes = match episodes {
        Some(k) => k,
        None => run::load_checkpoint(&dir)?.config.eval_episodes,
    };
    let r = run::eval(&dir, episodes)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!("mean return {:.3} ± {:.3} over {} episodes", r.mean_return, r.std_return, r.episodes);
    }
    Ok(())
}

fn run_check(seed: u64, trials: usize) -> ExitCode {
    let outcomes = shac::selfcheck::run_all(seed, trials);
    let mut failed = 0;
    for o in &outcomes {
        match &o.result {
            Ok(r) => println!(
                "ok    {:<60} ⟨ȳ,Ju⟩={:+.6e}  |adj−dual|={:.1e}  |fd−dual|={:.1e}",
                o.name,
                r.dual,
                (r.adjoint - r.dual).abs(),
                (r.fd - r.dual).abs()
            ),
            Err(e) => {
                failed += 1;
                println!("FAIL  {}\n{}", o.name, e);
            }
        }
    }
    println!("{} passed, {} failed ({} random trials each, seed {})", outcomes.len() - failed, failed, trials, seed);
    if failed == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE }
}
