# Sourced by abn.sh and abp.sh: pauses (SIGSTOP) the processes matching $AB_PAUSE, a `pgrep -f`
# pattern (e.g. your own training runs), until the script exits, and prints the 1-minute load.
if [ -n "${AB_PAUSE:-}" ]; then
  paused=$(pgrep -f "$AB_PAUSE" | tr '\n' ' ')
  [ -n "$paused" ] && kill -STOP $paused
  trap '[ -n "$paused" ] && kill -CONT $paused; echo "load after: $(cut -d" " -f1 /proc/loadavg)"' EXIT
  sleep 5
else
  trap 'echo "load after: $(cut -d" " -f1 /proc/loadavg)"' EXIT
fi
echo "load before: $(cut -d' ' -f1 /proc/loadavg)"
