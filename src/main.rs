//! The `shac` command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    },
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
        Command::Check { seed, trials } => run_check(seed, trials),
        Command::Probe { kind: shac::probe::ProbeKind::Dynamics, model, state } => {
            shac::sim::probe_dynamics::main(model.as_deref(), state.as_deref())
        }
        Command::Probe { kind, .. } => shac::probe::main(kind),
    }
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
