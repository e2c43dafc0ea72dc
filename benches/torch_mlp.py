#!/usr/bin/env python3
"""The baseline of benches/nn.rs: SHAC's actor and critic, forward + backward (gradients with
respect to the observations and every parameter) on a batch of 2048, in PyTorch on the CPU.

Sizes (DiffRL's `examples/cfg/shac/ant.yaml`): Ant obs 37, act 8, actor [128, 64, 32], critic [64, 64];
Humanoid obs 76, act 21, actor [256, 128], critic [128, 128]. The actor step is
y = tanh(mu(obs) + exp(logstd) * eps), y.backward(ybar); the critic step is V(obs).backward(vbar).

    python3 benches/torch_mlp.py            # PyTorch only, prints a table
    python3 benches/torch_mlp.py --compare  # runs `cargo bench --bench nn` too, prints ratios

Both measurements run in the same invocation, one after the other, so they see similar machine
load. Timing: median over `--samples` samples of `--iters` iterations each, after a warm-up, on
the wall clock (1 and 2 threads) and on the process CPU clock (1 thread), like benches/nn.rs.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import torch
import torch.nn as nn

BATCH = 2048
TASKS = {
    "ant": dict(obs=37, act=8, actor=[128, 64, 32], critic=[64, 64]),
    "humanoid": dict(obs=76, act=21, actor=[256, 128], critic=[128, 128]),
}


def mlp(widths):
    layers = []
    for i in range(len(widths) - 2):
        layers += [nn.Linear(widths[i], widths[i + 1]), nn.ELU(), nn.LayerNorm(widths[i + 1])]
    layers.append(nn.Linear(widths[-2], widths[-1]))
    return nn.Sequential(*layers)


def median_time(step, iters, samples, clock):
    """Median over `samples` of the mean time of `iters` steps on `clock` (time.perf_counter for
    the wall clock, time.process_time for the process CPU time, as benches/nn.rs)."""
    for _ in range(max(3, iters)):
        step()
    times = []
    for _ in range(samples):
        t0 = clock()
        for _ in range(iters):
            step()
        times.append((clock() - t0) / iters)
    return statistics.median(times)


def torch_times(dtype, threads, iters, samples, clock):
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    out = {}
    for name, t in TASKS.items():
        actor = mlp([t["obs"]] + t["actor"] + [t["act"]]).to(dtype)
        logstd = torch.full((t["act"],), -1.0, dtype=dtype, requires_grad=True)
        critic = mlp([t["obs"]] + t["critic"] + [1]).to(dtype)
        obs = torch.randn(BATCH, t["obs"], dtype=dtype, requires_grad=True)
        eps = torch.randn(BATCH, t["act"], dtype=dtype)
        ybar = torch.randn(BATCH, t["act"], dtype=dtype)
        vbar = torch.randn(BATCH, 1, dtype=dtype)

        def actor_step():
            actor.zero_grad(set_to_none=True)
            logstd.grad = None
            obs.grad = None
            y = torch.tanh(actor(obs) + torch.exp(logstd) * eps)
            y.backward(ybar)

        def critic_step():
            critic.zero_grad(set_to_none=True)
            obs.grad = None
            critic(obs).backward(vbar)

        out[f"{name}_actor"] = median_time(actor_step, iters, samples, clock)
        out[f"{name}_critic"] = median_time(critic_step, iters, samples, clock)
    return out


def criterion_median(root, bench_id):
    path = os.path.join(root, "target", "criterion", "nn", bench_id, "new", "estimates.json")
    with open(path) as f:
        return json.load(f)["median"]["point_estimate"] * 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--compare", action="store_true", help="also run `cargo bench --bench nn`")
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--samples", type=int, default=15)
    args = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    load_before = os.getloadavg()
    rust = {}
    if args.compare:
        subprocess.run(["nice", "-n", "5", "cargo", "bench", "--bench", "nn"], cwd=root, check=True,
                       stdout=sys.stderr)
    # (suffix of the criterion id, threads, clock)
    modes = [("t1", 1, time.perf_counter), ("t1_cpu", 1, time.process_time), ("t2", 2, time.perf_counter)]
    torch_res = {}
    for dtype in (torch.float32, torch.float64):
        for suffix, threads, clock in modes:
            torch_res[(dtype, suffix)] = torch_times(dtype, threads, args.iters, args.samples, clock)
    load_after = os.getloadavg()

    print(f"torch {torch.__version__}, batch {BATCH}, 1-min load average before {load_before[0]:.2f} "
          f"after {load_after[0]:.2f} (2 cores)")
    print("| network | threads, clock | shac f64 (ms) | torch f64 (ms) | torch f32 (ms) | shac / torch f64 | shac / torch f32 |")
    print("|" + "---|" * 7)
    labels = {"t1": "1, wall", "t1_cpu": "1, CPU", "t2": "2, wall"}
    for name in TASKS:
        for net in ("actor", "critic"):
            for suffix, _, _ in modes:
                key = f"{name}_{net}"
                t64 = torch_res[(torch.float64, suffix)][key]
                t32 = torch_res[(torch.float32, suffix)][key]
                if args.compare:
                    r = criterion_median(root, f"{key}_{suffix}")
                    print(f"| {name} {net} | {labels[suffix]} | {r*1e3:.2f} | {t64*1e3:.2f} | {t32*1e3:.2f} | "
                          f"{r/t64:.2f}× | {r/t32:.2f}× |")
                else:
                    print(f"| {name} {net} | {labels[suffix]} | – | {t64*1e3:.2f} | {t32*1e3:.2f} | – | – |")


if __name__ == "__main__":
    main()
