#!/usr/bin/env bash
# collect-evidence.sh SWEEP RESULTS: copy the evidence of every finished run of a sweep folder
# into RESULTS/<run>/, for committing: metrics.csv, config.toml, provenance.json, eval.json,
# audit.jsonl, and the report of `shac audit` (audit_report.md, run first, so the
# run's checkpoint, config hash and every gradient audit are verified before anything is
# copied). Never a checkpoint. A run is finished when the sweep has written its eval.json (the
# sweep evaluates a run after its last epoch). Runs already collected are refreshed.
# Environment: SHAC, the shac binary (default: target/release/shac, else `shac` on PATH).
set -euo pipefail
if [ $# -ne 2 ]; then echo "usage: $0 SWEEP RESULTS" >&2; exit 2; fi
sweep=$1 results=$2
shac=${SHAC:-target/release/shac}
[ -x "$shac" ] || shac=shac
[ -d "$sweep" ] || { echo "$0: $sweep: not a folder" >&2; exit 2; }
status=0
for run in "$sweep"/*/; do
  run=${run%/}; name=$(basename "$run")
  [ -f "$run/eval.json" ] || continue
  if ! "$shac" audit "$run" > /dev/null; then
    echo "$name: shac audit failed; not collected (see $run/audit_report.md)" >&2
    status=1; continue
  fi
  mkdir -p "$results/$name"
  for f in metrics.csv config.toml provenance.json eval.json audit.jsonl audit_report.md; do
    [ -f "$run/$f" ] && cp "$run/$f" "$results/$name/$f"
  done
  echo "$name"
done
exit $status
