#!/usr/bin/env bash
# bitcheck.sh BIN_A BIN_B [EPOCHS]: whether two builds train bitwise alike. Trains the muscle
# humanoid (the shipped model, and the reference's 152 muscles when SHAC_REFERENCE_ASSETS holds
# them), Ant, Hopper and Humanoid for EPOCHS (3) on one thread with each binary, and compares
# their metrics.csv without the wall-time columns (metrics-digest.py). Exits 1 if any differ.
set -eu
here=$(dirname "$0")
A=$1 B=$2 E=${3:-3}
specs=("snu_humanoid" "ant" "hopper" "humanoid")
if [ -n "${SHAC_REFERENCE_ASSETS:-}" ] && [ -d "$SHAC_REFERENCE_ASSETS/snu" ]; then
  specs+=("snu_humanoid --assets $SHAC_REFERENCE_ASSETS/snu")
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
status=0
for spec in "${specs[@]}"; do
  digests=()
  for exe in "$A" "$B"; do
    out="$work/run$((${#digests[@]}))"
    rm -rf "$out"
    # shellcheck disable=SC2086 # a spec is the task and its options
    RAYON_NUM_THREADS=1 "$exe" train --env $spec --epochs "$E" --set audit_every=0 --out "$out" --quiet > /dev/null
    digests+=("$(python3 "$here/metrics-digest.py" "$out/metrics.csv")")
  done
  if [ "${digests[0]}" = "${digests[1]}" ]; then
    echo "$spec: identical ${digests[0]}"
  else
    echo "$spec: DIFFER ${digests[0]} ${digests[1]}"
    status=1
  fi
done
exit $status
