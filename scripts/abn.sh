#!/usr/bin/env bash
# abn.sh ROUNDS EPOCHS TASK "BIN1 BIN2 …" [train args…]: interleaved A/B rounds of builds. Each
# round runs `BIN train --env TASK --epochs EPOCHS --set audit_every=0` with each binary in turn
# on 2 threads and prints its env-steps/s over epochs 1 … E−1 (run-rate.py). Set AB_PAUSE to
# pause your other jobs meanwhile (ab-pause.sh).
set -eu
here=$(dirname "$0")
R=$1 E=$2 T=$3 BINS=$4; shift 4
. "$here/ab-pause.sh"
for r in $(seq "$R"); do
  line="round $r"
  for exe in $BINS; do
    out=$(mktemp -d)/run
    RAYON_NUM_THREADS=2 "$exe" train --env "$T" --epochs "$E" --set audit_every=0 --out "$out" --quiet "$@" > /dev/null
    line="$line $(basename "$exe")=$(python3 "$here/run-rate.py" "$out")"
    rm -rf "$(dirname "$out")"
  done
  echo "$line"
done
