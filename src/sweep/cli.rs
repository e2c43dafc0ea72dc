//! The `shac sweep` command line.

use std::path::PathBuf;

use super::local::{run_local, LocalOptions, Outcome};
use super::slurm::{sbatch_script, SlurmOptions};
use super::SweepSpec;

/// What `--emit` writes instead of running.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// DIR/sweep.sbatch, a Slurm job array.
    Slurm,
}

/// `shac sweep SPEC.toml --out DIR [--set KEY=VALUE …] [--jobs N | --emit slurm …]`.
#[derive(Clone, Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep spec (tasks, algos, seeds, set, task_set, epochs, eval_episodes).
    pub spec: PathBuf,
    /// The sweep folder; each run is `DIR/<task>_<algo>_s<seed>/`.
    #[arg(long)]
    pub out: PathBuf,
    /// A `key=value` override for every run, after the spec's own `set` (repeatable; e.g.
    /// `--set assets=DIR` for the reference's muscle model).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Runs at a time (local).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// rayon threads per run (local; Slurm uses --cpus-per-task).
    #[arg(long, default_value_t = 1)]
    pub threads_per_run: usize,
    /// Write a scheduler script instead of running.
    #[arg(long, value_enum)]
    pub emit: Option<Emit>,
    /// Slurm: time limit per array task.
    #[arg(long, default_value = "04:00:00")]
    pub time: String,
    /// Slurm: CPUs per array task (and rayon threads per run).
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// Slurm: partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm: at most this many array tasks at a time.
    #[arg(long)]
    pub max_parallel: Option<usize>,
    /// The shac binary the runs call (default: this one).
    #[arg(long)]
    pub shac: Option<PathBuf>,
    /// A results folder of collected evidence (`scripts/collect-evidence.sh`): runs whose
    /// `RESULTS/<run>/` holds their config, every epoch's metrics and their eval are left out, so
    /// a sweep restarted where the run folders are gone redoes only what RESULTS lacks.
    #[arg(long, value_name = "RESULTS")]
    pub collected: Option<PathBuf>,
}

/// Runs `shac sweep`.
pub fn main(args: SweepArgs) -> Result<(), Box<dyn std::error::Error>> {
    let spec = SweepSpec::load(&args.spec)?.with_overrides(&args.set, &args.spec)?;
    if args.jobs == 0 || args.threads_per_run == 0 || args.cpus_per_task == 0 {
        return Err("--jobs, --threads-per-run and --cpus-per-task must be at least 1".into());
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let out = std::fs::canonicalize(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let shac = match args.shac {
        Some(p) => p,
        None => std::env::current_exe()?,
    };
    let mut runs = spec.runs();
    if let Some(results) = &args.collected {
        let mut left = Vec::new();
        for run in runs {
            if super::is_collected(&run, results, spec.eval_episodes.is_some())? {
                println!("skipped  {} (collected in {})", run.name, results.display());
            } else {
                left.push(run);
            }
        }
        runs = left;
    }
    if runs.is_empty() {
        println!("nothing to run: every run of {} is collected", args.spec.display());
        return Ok(());
    }
    // The spec beside its runs, for the record: the file itself, or with `--set` the spec the
    // runs were made from.
    let record = out.join("sweep.toml");
    let written = if args.set.is_empty() {
        std::fs::copy(&args.spec, &record).map(|_| ())
    } else {
        let header = format!("# {} with --set {}\n", args.spec.display(), args.set.join(" --set "));
        std::fs::write(&record, header + &toml::to_string(&spec)?)
    };
    written.map_err(|e| format!("{}: {e}", record.display()))?;
    match args.emit {
        Some(Emit::Slurm) => {
            let opts = SlurmOptions {
                time: args.time,
                cpus_per_task: args.cpus_per_task,
                partition: args.partition,
                max_parallel: args.max_parallel,
                shac: shac.display().to_string(),
            };
            let path = out.join("sweep.sbatch");
            std::fs::write(&path, sbatch_script(&spec, &runs, &out, &opts)).map_err(|e| format!("{}: {e}", path.display()))?;
            println!("wrote {} ({} array tasks); submit with: sbatch {}", path.display(), runs.len(), path.display());
            Ok(())
        }
        None => {
            let opts = LocalOptions { jobs: args.jobs, threads_per_run: args.threads_per_run, shac };
            let results = run_local(&spec, &runs, &out, &opts)?;
            let mut failed = 0;
            for (name, outcome) in &results {
                match outcome {
                    Outcome::Skipped => println!("skipped  {name} (finished)"),
                    Outcome::Ran => println!("finished {name}"),
                    Outcome::Failed(e) => {
                        failed += 1;
                        println!("FAILED   {name}: {e}");
                    }
                }
            }
            if failed > 0 {
                return Err(format!("{failed} of {} runs failed", results.len()).into());
            }
            Ok(())
        }
    }
}
