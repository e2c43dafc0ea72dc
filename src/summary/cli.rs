//! The `shac summarise` command line.

use std::path::PathBuf;

use super::{find_runs, plot_tasks, summarise};

/// `shac summarise DIR [--json] [--baseline ALGO] [--at-env-steps N] [--out FOLDER]`.
#[derive(Clone, Debug, clap::Args)]
pub struct SummariseArgs {
    /// A folder of run folders (any depth).
    pub dir: PathBuf,
    /// Print the summary as JSON instead of the Markdown table.
    #[arg(long)]
    pub json: bool,
    /// The algo the others are tested against.
    #[arg(long, default_value = "shac")]
    pub baseline: String,
    /// Compare at an equal budget: read every run only up to its last epoch with at most N
    /// training steps (runs cut short lose their final-policy evaluation).
    #[arg(long, value_name = "N")]
    pub at_env_steps: Option<u64>,
    /// Where summary.md and the plots go (default DIR/summary, or `DIR/summary-at-<N>` with
    /// `--at-env-steps N`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// Runs `shac summarise`.
pub fn main(args: SummariseArgs) -> Result<(), Box<dyn std::error::Error>> {
    let mut runs = find_runs(&args.dir)?;
    if let Some(n) = args.at_env_steps {
        runs = runs.into_iter().map(|r| r.cut_at_env_steps(n)).collect();
    }
    let summary = summarise(&runs, &args.baseline);
    let default_out = match args.at_env_steps {
        Some(n) => format!("summary-at-{n}"),
        None => "summary".into(),
    };
    let out = args.out.unwrap_or_else(|| args.dir.join(default_out));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let table = summary.markdown();
    let md = out.join("summary.md");
    std::fs::write(&md, &table).map_err(|e| format!("{}: {e}", md.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{table}");
    }
    for dir in &summary.without_reward {
        eprintln!("left out {}: no episode finished by its last epoch", dir.display());
    }
    if !args.no_plots {
        for p in plot_tasks(&runs, &out)? {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}
