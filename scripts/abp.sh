#!/usr/bin/env bash
# abp.sh ROUNDS EPOCHS TASK BIN "ARGS_A" "ARGS_B": interleaved A/B rounds of two settings of one
# build, as abn.sh does for builds: `BIN train --env TASK --epochs EPOCHS --set audit_every=0
# ARGS`, 2 threads, env-steps/s over epochs 1 … E−1. Set AB_PAUSE to pause your other jobs.
set -eu
here=$(dirname "$0")
R=$1 E=$2 T=$3 BIN=$4 A=$5 B=$6
. "$here/ab-pause.sh"
for r in $(seq "$R"); do
  line="round $r"
  for args in "$A" "$B"; do
    out=$(mktemp -d)/run
    # shellcheck disable=SC2086 # ARGS are several words
    RAYON_NUM_THREADS=2 "$BIN" train --env "$T" --epochs "$E" --set audit_every=0 --out "$out" --quiet $args > /dev/null
    line="$line [$args]=$(python3 "$here/run-rate.py" "$out")"
    rm -rf "$(dirname "$out")"
  done
  echo "$line"
done
