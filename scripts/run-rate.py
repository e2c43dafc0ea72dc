#!/usr/bin/env python3
"""run-rate.py RUN: a finished run's environment steps per second over epochs 1 … E−1 of its
metrics.csv (the first epoch, with its start-up, left out)."""
import csv
import sys

rows = list(csv.DictReader(open(f"{sys.argv[1]}/metrics.csv")))
if len(rows) < 2:
    sys.exit(f"{sys.argv[1]}/metrics.csv: needs at least two epochs, has {len(rows)}")
steps = int(rows[-1]["env_steps"]) - int(rows[0]["env_steps"])
print(round(steps / (float(rows[-1]["wall_seconds"]) - float(rows[0]["wall_seconds"]))))
