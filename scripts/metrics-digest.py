#!/usr/bin/env python3
"""metrics-digest.py METRICS_CSV: a short SHA-256 digest of a run's metrics without its wall-time
columns, so that two runs can be compared for bitwise-identical results."""
import csv
import hashlib
import sys

rows = list(csv.reader(open(sys.argv[1])))
keep = [j for j, name in enumerate(rows[0]) if "wall" not in name]
print(hashlib.sha256(repr([[r[j] for j in keep] for r in rows]).encode()).hexdigest()[:16])
