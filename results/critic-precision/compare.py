#!/usr/bin/env python3
"""The critic fit in f32 against f64: five seeds per task at the study's budgets.

For each task, reads `<task>/<precision>/s<seed>/metrics.csv` (and `eval.json` where present)
in this folder (`humanoid/f64/s<seed>` link to the study's own runs,
`../seed-claims/humanoid_shac_s<seed>`, whose configuration the f32 runs share but for
`critic_precision`) and prints, per precision, the mean ± sample std over seeds of
- the final training reward (mean of the last 100 training episodes at the last epoch),
- the mean training reward over the last 10 % of epochs,
- the area under the training curve (mean reward over all epochs),
- the deterministic policy's evaluation return,
with Welch's two-sided p-value (scipy.stats.ttest_ind, equal_var=False) for f32 against f64.
Writes summary.md beside itself.

    python3 results/critic-precision/compare.py
    shac plot results/critic-precision/hopper/f64 results/critic-precision/hopper/f32 --out results/critic-precision/hopper.png
"""
import csv
import json
import statistics
from pathlib import Path

from scipy.stats import ttest_ind

HERE = Path(__file__).resolve().parent
TASKS = ["hopper", "ant", "snu_humanoid", "humanoid"]
PRECISIONS = ["f64", "f32"]


def rewards(run):
    with open(run / "metrics.csv") as f:
        return [float(r["episode_reward"]) for r in csv.DictReader(f) if r["episode_reward"]]


def measures(run):
    r = rewards(run)
    tail = r[-max(1, len(r) // 10):]
    out = {"final": r[-1], "last 10 %": statistics.mean(tail), "curve mean": statistics.mean(r)}
    ev = run / "eval.json"
    if ev.exists():
        out["eval"] = json.loads(ev.read_text())["mean_return"]
    return out


def main():
    lines = ["# Critic fit in f32 against f64", "",
             "Five seeds (0–4) per task, the study's budgets; mean ± sample std over seeds, "
             "Welch's two-sided p for f32 against f64. Produced by `compare.py`.", ""]
    for task in TASKS:
        groups = {p: [measures(d) for d in sorted((HERE / task / p).glob("s*"))] for p in PRECISIONS}
        if not all(groups.values()):
            continue
        lines += [f"## {task}", "", "| measure | f64 | f32 | Welch p |", "|---|---|---|---|"]
        for key in groups["f64"][0]:
            a = [m[key] for m in groups["f64"] if key in m]
            b = [m[key] for m in groups["f32"] if key in m]
            if len(a) < 2 or len(b) < 2:
                continue
            p = ttest_ind(b, a, equal_var=False).pvalue
            fmt = lambda v: f"{statistics.mean(v):.1f} ± {statistics.stdev(v):.1f} (n = {len(v)})"
            lines.append(f"| {key} | {fmt(a)} | {fmt(b)} | {p:.2f} |")
        lines.append("")
    text = "\n".join(lines)
    (HERE / "summary.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
