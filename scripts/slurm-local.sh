#!/usr/bin/env bash
# A real Slurm on this machine, to test `shac sweep --emit slurm`:
#   1. installs Debian's slurm-wlm and munge (as root, apt-get);
#   2. configures one node on localhost (every CPU, one partition `local`) and starts munged,
#      slurmctld and slurmd;
#   3. writes a 4-run CartPole sweep (shac, shac-td × seeds 0, 1; a few short epochs), emits its
#      job array with `shac sweep --emit slurm`, submits it and waits;
#   4. checks the four run folders (finished checkpoint, metrics, eval.json), summarises them,
#      then submits the same array again: every task resumes a finished run, and the metrics
#      must stay byte-identical (what makes `#SBATCH --requeue` safe);
#   5. collects the runs' evidence (scripts/collect-evidence.sh), drops one run's, and emits the
#      sweep again into a new folder with `--collected`, as on a machine where the run folders
#      are gone: a 1-task array that re-runs only that run, bit for bit the same;
#   6. stops the daemons it started.
# Usage: scripts/slurm-local.sh [WORK_DIR]   (default /tmp/shac-slurm); SHAC=path/to/shac to
# skip `cargo build --release`. Exit status 0 iff every check passed.
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-/tmp/shac-slurm}"
started=()      # the pids of the daemons this script started, stopped on exit
cleanup() {
  for pid in "${started[@]}"; do kill "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
say() { printf '[%s] %s\n' "$(date -u +%H:%M:%S)" "$*"; }

say "1. install slurm-wlm and munge"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y slurm-wlm munge
fi
slurmctld -V

say "2. configure one node on localhost and start the daemons"
host="$(hostname -s)"
cpus="$(nproc)"
mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge
chmod 0700 /etc/munge /var/lib/munge /var/log/munge
chmod 0755 /run/munge
chmod 0400 /etc/munge/munge.key
cat > /etc/slurm/slurm.conf <<CONF
# One node on localhost (written by scripts/slurm-local.sh).
ClusterName=shaclocal
SlurmctldHost=${host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=1024 State=UNKNOWN
PartitionName=local Nodes=${host} Default=YES MaxTime=INFINITE State=UP
CONF
if ! pgrep -x munged >/dev/null; then
  runuser -u munge -- /usr/sbin/munged
  sleep 1
  started+=("$(cat /run/munge/munged.pid)")
fi
munge -n | unmunge | grep -q 'STATUS:.*Success'
if ! pgrep -x slurmctld >/dev/null; then
  slurmctld -D -i >/var/log/slurm/slurmctld.stdout 2>&1 &
  started+=("$!")
fi
if ! pgrep -x slurmd >/dev/null; then
  slurmd -D >/var/log/slurm/slurmd.stdout 2>&1 &
  started+=("$!")
fi
for _ in $(seq 60); do
  state="$(sinfo -h -n "$host" -o %t 2>/dev/null || true)"
  [ "$state" = "idle" ] && break
  sleep 1
done
sinfo
[ "$(sinfo -h -n "$host" -o %t)" = "idle" ] || { echo "node $host is not idle" >&2; tail -20 /var/log/slurm/*.log >&2; exit 1; }

say "3. emit the sweep's job array and submit it"
if [ -z "${SHAC:-}" ]; then
  cargo build --release --quiet
  SHAC="$PWD/target/release/shac"
fi
rm -rf "$work"
mkdir -p "$work"
cat > "$work/spec.toml" <<SPEC
tasks = ["cartpole"]
algos = ["shac", "shac-td"]
seeds = [0, 1]
epochs = 8
set = ["num_envs=8", "save_interval=2", "actor_hidden=[16]", "critic_hidden=[16]"]
eval_episodes = 2
SPEC
"$SHAC" sweep "$work/spec.toml" --out "$work/sweep" --emit slurm --time 00:10:00 --cpus-per-task 1 --partition local
cat "$work/sweep/sweep.sbatch"
sbatch --wait "$work/sweep/sweep.sbatch"

say "4. check the four run folders"
runs=(cartpole_shac_s0 cartpole_shac_s1 cartpole_shac-td_s0 cartpole_shac-td_s1)
for r in "${runs[@]}"; do
  d="$work/sweep/$r"
  for f in config.toml metrics.csv checkpoint.json eval.json; do
    [ -s "$d/$f" ] || { echo "$d/$f missing" >&2; cat "$work"/sweep/slurm-*.out >&2 || true; exit 1; }
  done
  rows=$(($(wc -l < "$d/metrics.csv") - 1))
  [ "$rows" = 8 ] || { echo "$d: $rows epochs, expected 8" >&2; exit 1; }
  echo "ok  $r: 8 epochs, $(cat "$d/eval.json")"
done
"$SHAC" summarise "$work/sweep" --no-plots
sha_before="$(cat "$work"/sweep/*/metrics.csv | sha256sum)"
say "   resubmit: every task resumes its finished run"
sbatch --wait "$work/sweep/sweep.sbatch"
sha_after="$(cat "$work"/sweep/*/metrics.csv | sha256sum)"
[ "$sha_before" = "$sha_after" ] || { echo "a resubmitted finished run changed its metrics" >&2; exit 1; }
echo "ok  resubmission left every run's metrics unchanged"

say "5. on a machine without the run folders: only what the collected results lack runs"
SHAC="$SHAC" scripts/collect-evidence.sh "$work/sweep" "$work/results"
rm -r "$work/results/cartpole_shac-td_s1"
"$SHAC" sweep "$work/spec.toml" --out "$work/sweep2" --collected "$work/results" --emit slurm \
    --time 00:10:00 --cpus-per-task 1 --partition local
grep -q -- "--array=0-0" "$work/sweep2/sweep.sbatch" || { echo "expected a 1-task array" >&2; exit 1; }
sbatch --wait "$work/sweep2/sweep.sbatch"
left=$(cd "$work/sweep2" && ls -d cartpole_* | tr '\n' ' ')
[ "$left" = "cartpole_shac-td_s1 " ] || { echo "ran: $left; expected only cartpole_shac-td_s1" >&2; exit 1; }
cmp <(cut -d, -f1-3,5- "$work/sweep/cartpole_shac-td_s1/metrics.csv") \
    <(cut -d, -f1-3,5- "$work/sweep2/cartpole_shac-td_s1/metrics.csv") \
  || { echo "the re-run differs from the first run (wall time aside)" >&2; exit 1; }
echo "ok  only the uncollected run ran again, bit for bit the same (wall time aside)"
say "PASSED: a local Slurm ran the 4-task array to completion"
