#!/usr/bin/env bash
# The 3-D viewer in a real browser: trains tiny runs (2 epochs) of ant, humanoid and
# snu_humanoid, renders each to one HTML page (and the Ant as 3 episodes side by side), checks
# their sizes, and checks the pages in headless Chromium (scripts/browser_check.py: no
# JavaScript error, not blank, the body moves). Installs Debian's chromium if it is missing.
#
# usage: scripts/browser_test.sh [DIR]   (DIR: keep the pages and screenshots there)
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null 2>&1; then
  echo "chromium not found: installing Debian's chromium"
  start=$(date +%s)
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  echo "installed chromium in $(($(date +%s) - start)) s"
fi
chromium --version 2>/dev/null | grep -v "unexpected operator" || true

cargo build --bin shac
shac=target/debug/shac

if [ $# -ge 1 ]; then work=$1; mkdir -p "$work"; else work=$(mktemp -d); trap 'rm -rf "$work"' EXIT; fi
for env in ant humanoid snu_humanoid; do
  "$shac" train --env "$env" --algo shac --epochs 2 --set num_envs=8 --set horizon=16 --out "$work/runs/$env" --quiet >/dev/null
  "$shac" render "$work/runs/$env" --out "$work/$env.html"
done
"$shac" render "$work/runs/ant" --out "$work/ant_3_episodes.html" --episodes 3

# Size: the library (~1 MB as base64) plus float32 poses; a 1,000-step Ant episode is ~1.4 MB.
limit=3000000
for page in "$work"/*.html; do
  bytes=$(stat -c %s "$page")
  echo "$(basename "$page"): $bytes bytes"
  if [ "$bytes" -gt "$limit" ]; then echo "$page is larger than $limit bytes" >&2; exit 1; fi
done

python3 scripts/browser_check.py --save "$work/screenshots" "$work"/*.html
