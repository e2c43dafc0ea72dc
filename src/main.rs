//! The `shac` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

use clap::{Parser, Subcommand};
use shac::train::config::{Algo, TrainConfig};
use shac::train::run::{self, RunError, TrainOptions};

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
        /// Task (with --algo, selects the shipped preset `configs/<env>_<algo>.toml`).
        /// Default: cartpole.
        #[arg(long)]
        env: Option<String>,
        /// Variant: shac, shac-td, shac-td-seed, aobg-theo, aobg-emp, zobg-theo, zobg-emp. Default:
        /// shac.
        #[arg(long)]
        algo: Option<String>,
        /// A TOML config file instead of the shipped preset; it must name `env`, and every key
        /// it leaves out comes from that env × algo's preset.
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
        /// The run folder (new or empty). Default: runs/run.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Train into a non-empty --out folder (never one holding a checkpoint).
        #[arg(long)]
        force: bool,
        /// Continue the run in this folder from its checkpoint, with its own configuration.
        #[arg(long)]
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
    /// Draw episodes of a run's deterministic policy: `--out walk.html`, a self-contained
    /// interactive 3-D viewer (opens offline in any browser); `--out walk.gif`, the side view.
    Render {
        /// The run folder.
        run: PathBuf,
        /// The file to write; its extension (.html or .gif) chooses the format.
        #[arg(long, default_value = "walk.html")]
        out: PathBuf,
        /// Episodes drawn side by side (HTML only).
        #[arg(long, default_value_t = 1)]
        episodes: usize,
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
        Command::Train { env, algo, config, seed, epochs, mut overrides, assets, out, force, resume, stop_after, quiet } => {
            let opts = TrainOptions { stop_after, progress: !quiet, force, interrupt: None };
            overrides.extend(assets.map(|dir| format!("assets={}", toml::Value::String(dir.display().to_string()))));
            let fresh = FreshRun { env, algo, config, seed, epochs, overrides, out };
            report(train(fresh, resume, opts))
        }
        Command::Eval { run, episodes, json } => report(eval(run, episodes, json)),
        Command::Plot { runs, out, title } => report(run::plot_runs(&runs, &title, &out).map(|()| println!("wrote {}", out.display())).map_err(Into::into)),
        Command::Render { run, out, episodes } => report(render(&run, &out, episodes)),
        Command::Sweep(args) => report(shac::sweep::cli::main(args)),
        Command::Summarise(args) => report(shac::summary::cli::main(args)),
        Command::Probe { kind: shac::probe::ProbeKind::Dynamics, model, state } => {
            shac::sim::probe_dynamics::main(model.as_deref(), state.as_deref())
        }
        Command::Probe { kind, .. } => shac::probe::main(kind),
    }
}

/// Prints the error as a sentence; the exit status is 130/143 for a run stopped by
/// SIGINT/SIGTERM, 1 for any other error.
fn report(r: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.downcast_ref::<RunError>().map_or(1, RunError::exit_code))
        }
    }
}

/// The arguments of `shac train` that start a fresh run (none of them may go with --resume).
struct FreshRun {
    env: Option<String>,
    algo: Option<String>,
    config: Option<PathBuf>,
    seed: Option<u64>,
    epochs: Option<usize>,
    overrides: Vec<String>,
    out: Option<PathBuf>,
}

impl FreshRun {
    /// The flags given, as the command line spells them.
    fn given(&self) -> Vec<&'static str> {
        let flags = [
            ("--env", self.env.is_some()),
            ("--algo", self.algo.is_some()),
            ("--config", self.config.is_some()),
            ("--seed", self.seed.is_some()),
            ("--epochs", self.epochs.is_some()),
            ("--set/--assets", !self.overrides.is_empty()),
            ("--out", self.out.is_some()),
        ];
        flags.iter().filter(|f| f.1).map(|f| f.0).collect()
    }

    /// The resolved configuration: the --config file, or the shipped preset of --env × --algo,
    /// with --seed, --epochs and --set applied.
    fn config(mut self) -> Result<(TrainConfig, PathBuf), Box<dyn std::error::Error>> {
        self.overrides.extend(self.seed.map(|s| format!("seed={s}")));
        self.overrides.extend(self.epochs.map(|e| format!("epochs={e}")));
        let out = self.out.unwrap_or_else(|| PathBuf::from("runs/run"));
        let cfg = match self.config {
            Some(path) => {
                if self.env.is_some() || self.algo.is_some() {
                    return Err("--env and --algo choose a shipped preset, and --config replaces it; put `env` and `algo` in the file (or use --set env=…)".into());
                }
                TrainConfig::load(&path, &self.overrides)?
            }
            None => {
                let (env, algo) = (self.env.unwrap_or_else(|| "cartpole".into()), self.algo.unwrap_or_else(|| "shac".into()));
                if Algo::from_name(&algo).is_none() {
                    let names: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
                    return Err(format!("unknown --algo {algo:?}; choose one of {}", names.join(", ")).into());
                }
                let text = format!("env = {}\nalgo = {}\n", toml::Value::String(env), toml::Value::String(algo));
                TrainConfig::from_toml(&text, Path::new("--env/--algo"), &self.overrides)?
            }
        };
        Ok((cfg, out))
    }
}

/// Installs the SIGINT/SIGTERM handlers: the first signal sets the flag the trainer polls after
/// each epoch (it then checkpoints and exits 130/143); a second one exits at once.
fn interrupt_flag() -> std::io::Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    let (which, pressed) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicBool::new(false)));
    for sig in [SIGINT, SIGTERM] {
        flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&pressed))?;
        flag::register(sig, Arc::clone(&pressed))?;
        flag::register_usize(sig, Arc::clone(&which), sig as usize)?;
    }
    Ok(which)
}

fn train(fresh: FreshRun, resume: Option<PathBuf>, mut opts: TrainOptions) -> Result<(), Box<dyn std::error::Error>> {
    let state = if let Some(dir) = resume {
        let given = fresh.given();
        if !given.is_empty() {
            return Err(format!(
                "--resume continues {} with the configuration and folder stored in its checkpoint, so {} cannot apply; drop {}, or start a new run with --out",
                dir.display(),
                given.join(", "),
                if given.len() == 1 { "it" } else { "them" }
            )
            .into());
        }
        opts.interrupt = Some(interrupt_flag()?);
        run::resume(&dir, &opts)?
    } else {
        let (cfg, out) = fresh.config()?;
        opts.interrupt = Some(interrupt_flag()?);
        run::train(cfg, &out, &opts)?
    };
    let last = state.metrics.last();
    let l = &state.learner;
    println!(
        "epoch {}/{}  env_steps {}  episode_reward {}  wall {:.1}s",
        l.epoch,
        l.config.epochs,
        l.env_steps,
        last.and_then(|m| m.episode_reward).map_or("–".into(), |r| format!("{r:.2}")),
        l.wall_seconds
    );
    Ok(())
}

fn eval(dir: PathBuf, episodes: Option<usize>, json: bool) -> Result<(), Box<dyn std::error::Error>> {
    let episodes = match episodes {
        Some(k) => k,
        None => run::load_checkpoint(&dir)?.learner.config.eval_episodes,
    };
    let r = run::eval(&dir, episodes)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!("mean return {:.3} ± {:.3} over {} episodes", r.mean_return, r.std_return, r.episodes);
    }
    Ok(())
}

fn render(dir: &Path, out: &Path, episodes: usize) -> Result<(), Box<dyn std::error::Error>> {
    let rendered = shac::render::render_run(dir, out, episodes)?;
    println!("wrote {} ({})", out.display(), rendered.summary());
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
