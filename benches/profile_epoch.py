#!/usr/bin/env python3
"""Where a SHAC epoch's time goes, per task: simulation forward, simulation VJP, actor, critic.

Runs `shac train --env TASK --epochs N` on one thread under `perf record --call-graph dwarf`
and reads the inclusive (children) share of CPU samples of:
  sim forward  <Task>::dynamics_taped        (the rollout's control steps, with their tapes)
  sim VJP      <Task>::step_vjp_taped        (the reverse sweep's control steps, incl. the
                                              per-substep recomputation and obs/reward VJPs)
  actor        Actor::forward + Actor::vjp (+ the per-env replays of the estimators)
  critic       Mlp::forward + Mlp::vjp minus the actor's share (target-critic values in the
               rollout and sweep, and the critic fit)
The rest (normaliser, loss, Adam, bookkeeping, samples perf could not unwind) is "other".

Usage: python3 benches/profile_epoch.py [--epochs N] TASK...   (needs `perf` and a release
build: cargo build --release; the release profile keeps debug info for the unwinder)
"""
import argparse, os, re, subprocess, tempfile

PATTERNS = {
    "sim_forward": r"as shac::envs::task::Task>::dynamics_taped$",
    "sim_vjp": r"as shac::envs::task::Task>::step_vjp_taped$",
    "actor_fwd": r"^shac::nn::actor::Actor::forward$",
    "actor_vjp": r"^shac::nn::actor::Actor::vjp$",
    "mlp_fwd": r"^shac::nn::mlp::Mlp::forward$",
    "mlp_vjp": r"^shac::nn::mlp::Mlp::vjp$",
}


def profile(task, epochs, binary):
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        subprocess.run(["perf", "record", "-q", "--call-graph", "dwarf,16384", "-F", "499", "-o", data,
                        binary, "train", "--env", task, "--epochs", str(epochs), "--out",
                        os.path.join(tmp, "run"), "--quiet"], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rep = subprocess.run(["perf", "report", "-i", data, "--children", "--stdio", "-g", "none",
                              "--percent-limit", "0.05"], capture_output=True, text=True, check=True).stdout
    share = {k: 0.0 for k in PATTERNS}
    for line in rep.splitlines():
        m = re.match(r"\s+([\d.]+)%\s+[\d.]+%\s+\S+\s+\S+\s+\[\.\]\s+(.*?)\s*$", line)
        if not m:
            continue
        sym = re.sub(r"\s*\(inlined\)$", "", m.group(2))
        for k, pat in PATTERNS.items():
            if re.search(pat, sym):
                share[k] = max(share[k], float(m.group(1)))
    actor = share["actor_fwd"] + share["actor_vjp"]
    critic = max(0.0, share["mlp_fwd"] + share["mlp_vjp"] - actor)
    out = {"sim forward": share["sim_forward"], "sim VJP": share["sim_vjp"], "actor": actor, "critic": critic}
    out["other"] = max(0.0, 100.0 - sum(out.values()))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tasks", nargs="+")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--binary", default="target/release/shac")
    a = ap.parse_args()
    print("| task | sim forward | sim VJP | actor | critic | other |")
    print("|---|---|---|---|---|---|")
    for t in a.tasks:
        p = profile(t, a.epochs, a.binary)
        print(f"| {t} | " + " | ".join(f"{p[k]:.1f}%" for k in ["sim forward", "sim VJP", "actor", "critic", "other"]) + " |", flush=True)


if __name__ == "__main__":
    main()
