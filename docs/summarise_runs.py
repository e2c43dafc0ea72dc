#!/usr/bin/env python3
"""Summarises training runs: per task and variant, the final episode reward (mean ± sample std
over seeds), the budget in environment steps and the wall time per run.

Usage: python3 docs/summarise_runs.py RUNS_DIR
RUNS_DIR holds run folders named <task>_<algo>_s<seed> (each with metrics.csv from `shac train`).
The final reward is the last epoch's `episode_reward` (the mean return of the last 100 finished
training episodes, as the reference logs it). The wall time is the sum of the epochs' wall
times, with any epoch longer than 5× the run's median counted as the median: the runs were
paused (SIGSTOP) while benchmarks measured the machine, and such an epoch holds the pause.
If RUNS_DIR/evals.txt exists (lines `RUN {json of shac eval --json}`), the deterministic
policies' evaluation returns are added (mean ± std over seeds of each run's mean).
Prints a Markdown table.
"""
import csv, json, os, re, statistics, sys
from collections import defaultdict


def read_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def wall_without_pauses(rows):
    times = [0.0] + [float(r["wall_seconds"]) for r in rows]
    deltas = [b - a for a, b in zip(times, times[1:])]
    median = statistics.median(deltas)
    return sum(min(d, 5 * median) for d in deltas)


def read_evals(root):
    path = os.path.join(root, "evals.txt")
    if not os.path.isfile(path):
        return {}
    out = {}
    with open(path) as f:
        for line in f:
            name, _, js = line.strip().partition(" ")
            if js:
                out[name] = json.loads(js)["mean_return"]
    return out


def mean_std(xs):
    return statistics.mean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def main(root):
    evals = read_evals(root)
    groups = defaultdict(list)
    for name in sorted(os.listdir(root)):
        m = re.fullmatch(r"(.+)_(shac|shac-td|aobg-theo|aobg-emp|zobg-theo|zobg-emp)_s(\d+)", name)
        metrics = os.path.join(root, name, "metrics.csv")
        if not m or not os.path.isfile(os.path.join(root, name, "done")):
            continue
        rows = read_rows(metrics)
        row = dict(rows[-1], wall_seconds=wall_without_pauses(rows))
        row["eval"] = evals.get(name)
        groups[(m.group(1), m.group(2))].append((int(m.group(3)), row))
    print("| task | variant | seeds | env steps | final training reward (mean ± std) | per seed | deterministic eval | wall per run |")
    print("|---|---|---|---|---|---|---|---|")
    for (task, algo), runs in sorted(groups.items()):
        rewards = [float(r["episode_reward"]) for _, r in runs]
        walls = [float(r["wall_seconds"]) for _, r in runs]
        steps = int(runs[0][1]["env_steps"])
        mean, std = mean_std(rewards)
        per_seed = ", ".join(f"{x:.0f}" for x in rewards)
        ev = [r["eval"] for _, r in runs if r["eval"] is not None]
        ev_text = "{:.0f} ± {:.0f}".format(*mean_std(ev)) if ev else "–"
        print(f"| {task} | {algo} | {len(runs)} | {steps/1e6:.2f}M | {mean:.0f} ± {std:.0f} | {per_seed} | {ev_text} | "
              f"{statistics.mean(walls)/60:.1f} min |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs")
