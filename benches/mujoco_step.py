#!/usr/bin/env python3
"""MuJoCo's mj_step on one of our model files at a given timestep, timed; the baseline of
benches/step.rs, which runs this script in the same run (pip install mujoco==4.0.1).

usage: mujoco_step.py MODEL.xml TIMESTEP SETTLE_STEPS ITERATIONS
Prints one JSON line: {"mujoco_version", "timestep", "ns_per_step"} (median of 7 rounds).
"""
import json
import sys
import time

import mujoco


def main():
    path, timestep, settle, iterations = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    model = mujoco.MjModel.from_xml_path(path)
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=settle)
    rounds = []
    for _ in range(7):
        start = time.perf_counter_ns()
        mujoco.mj_step(model, data, nstep=iterations)  # the loop runs in C
        rounds.append((time.perf_counter_ns() - start) / iterations)
    rounds.sort()
    print(json.dumps({"mujoco_version": mujoco.__version__, "timestep": timestep, "ns_per_step": rounds[3]}))


if __name__ == "__main__":
    main()
