//! `shac sweep --emit slurm`: the sweep as one Slurm job array (`DIR/sweep.sbatch`), one array
//! task per run. Each task calls `shac train --resume` when its run folder holds a checkpoint
//! and a fresh `shac train` otherwise, so a requeued or resubmitted task continues where it
//! stopped (`#SBATCH --requeue` is safe), and a finished run costs one checkpoint read.

use std::fmt::Write as _;
use std::path::Path;

use super::spec::{resume_args, RunSpec, SweepSpec};
use super::EVAL_FILE;
use crate::train::checkpoint::FILE_NAME as CHECKPOINT;

/// The scheduler settings of the array.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmOptions {
    /// `--time`, Slurm's time limit per array task (e.g. `02:00:00`).
    pub time: String,
    /// `--cpus-per-task`; also each run's rayon thread count.
    pub cpus_per_task: usize,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// `--array=…%K`: at most K array tasks at a time, if given.
    pub max_parallel: Option<usize>,
    /// The `shac` binary the tasks call (an absolute path).
    pub shac: String,
}

/// `s` quoted for bash: in single quotes, each `'` written as `'\''`.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn command_line(shac: &str, args: &[String]) -> String {
    std::iter::once(shac.to_string()).chain(args.iter().cloned()).map(|a| shell_quote(&a)).collect::<Vec<_>>().join(" ")
}

/// The text of `sweep.sbatch` for `runs` (of `spec`, at least one) under `out` (an absolute
/// path, so that the script works from any directory).
pub fn sbatch_script(spec: &SweepSpec, runs: &[RunSpec], out: &Path, opts: &SlurmOptions) -> String {
    let out_s = out.display().to_string();
    let mut s = String::new();
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(s, "# Written by `shac sweep --emit slurm`: {} runs, one array task each.", runs.len());
    let _ = writeln!(s, "#SBATCH --job-name=shac-sweep");
    let limit = opts.max_parallel.map_or(String::new(), |k| format!("%{k}"));
    let _ = writeln!(s, "#SBATCH --array=0-{}{limit}", runs.len() - 1);
    let _ = writeln!(s, "#SBATCH --time={}", opts.time);
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", opts.cpus_per_task);
    if let Some(p) = &opts.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(s, "#SBATCH --output={}", shell_quote(&format!("{out_s}/slurm-%A_%a.out")));
    let _ = writeln!(s, "set -euo pipefail");
    let _ = writeln!(s, "export RAYON_NUM_THREADS=\"${{SLURM_CPUS_PER_TASK:-{}}}\"", opts.cpus_per_task);
    let _ = writeln!(s, "case \"${{SLURM_ARRAY_TASK_ID:?not run as an array task}}\" in");
    for (i, run) in runs.iter().enumerate() {
        let dir = out.join(&run.name);
        let _ = writeln!(s, "  {i})");
        let _ = writeln!(s, "    run={}", shell_quote(&dir.display().to_string()));
        let _ = writeln!(s, "    fresh=({})", command_line(&opts.shac, &run.train_args(&dir)));
        let _ = writeln!(s, "    ;;");
    }
    let _ = writeln!(s, "  *) echo \"no run for array task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;");
    let _ = writeln!(s, "esac");
    let _ = writeln!(s, "mkdir -p \"$run\"");
    let resume = command_line(&opts.shac, &resume_args(Path::new("RUN")));
    let resume = resume.replace(" RUN ", " \"$run\" ");
    let _ = writeln!(s, "if [ -f \"$run/{CHECKPOINT}\" ]; then");
    let _ = writeln!(s, "  {resume} >> \"$run/train.log\" 2>&1");
    let _ = writeln!(s, "else");
    let _ = writeln!(s, "  \"${{fresh[@]}}\" >> \"$run/train.log\" 2>&1");
    let _ = writeln!(s, "fi");
    if let Some(k) = spec.eval_episodes {
        let eval = command_line(&opts.shac, &["eval".into(), "RUN".into(), "--episodes".into(), k.to_string(), "--json".into()]);
        let eval = eval.replace(" RUN ", " \"$run\" ");
        let _ = writeln!(s, "{eval} > \"$run/{EVAL_FILE}.tmp\" && mv \"$run/{EVAL_FILE}.tmp\" \"$run/{EVAL_FILE}\"");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_survives_bash_metacharacters() {
        assert_eq!(shell_quote("seed=3"), "seed=3");
        assert_eq!(shell_quote("actor_hidden=[8, 4]"), "'actor_hidden=[8, 4]'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    /// One array task per run, the flags as given, each task's fresh command the run's
    /// `shac train` arguments, and the resume branch on the checkpoint.
    #[test]
    fn script_has_one_task_per_run() {
        let spec = SweepSpec::parse("tasks = [\"cartpole\"]\nalgos = [\"shac\", \"shac-td\"]\nseeds = [0, 1]\nepochs = 3\neval_episodes = 2\n", Path::new("s")).unwrap();
        let opts = SlurmOptions { time: "00:10:00".into(), cpus_per_task: 2, partition: Some("debug".into()), max_parallel: Some(2), shac: "/opt/shac".into() };
        let text = sbatch_script(&spec, &spec.runs(), Path::new("/data/sw"), &opts);
        for line in ["#SBATCH --array=0-3%2", "#SBATCH --time=00:10:00", "#SBATCH --cpus-per-task=2", "#SBATCH --partition=debug", "#SBATCH --requeue"] {
            assert!(text.contains(line), "missing {line}:\n{text}");
        }
        assert!(text.contains("  3)\n    run=/data/sw/cartpole_shac-td_s1\n    fresh=(/opt/shac train --env cartpole --algo shac-td --set seed=1 --set epochs=3 --out /data/sw/cartpole_shac-td_s1 --force --quiet)"), "{text}");
        assert!(text.contains("if [ -f \"$run/checkpoint.json\" ]; then\n  /opt/shac train --resume \"$run\" --quiet"), "{text}");
        assert!(text.contains("/opt/shac eval \"$run\" --episodes 2 --json > \"$run/eval.json.tmp\""), "{text}");
    }
}
