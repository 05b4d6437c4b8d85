#!/usr/bin/env bash
# Sends SIGTERM to `cdacn train --preset quick` (pendulum, state, the fused learner on oneDNN's
# matmul) at a random moment 0.1-3 s in, N times (default 90), and counts the runs that did not
# stop with their checkpoint (exit 143) or finish (0). Before the stop signals were blocked
# during a run, 5 of about 90 died of SIGABRT (docs/training.md, "When a run crashes").
# Usage: scripts/stop-signal-check.sh [N]   (writes only inside a temporary folder it makes)
set -u
cd "$(dirname "$0")/.."
n=${1:-90}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
bad=0
for i in $(seq 1 "$n"); do
  build/cdacn train --preset quick --set run.threads=1 --out "$tmp/r$i" > "$tmp/log$i" 2>&1 &
  p=$!
  sleep "$((RANDOM % 3)).$((RANDOM % 9 + 1))"
  kill -TERM $p 2>/dev/null
  wait $p
  rc=$?
  if [ $rc -ne 143 ] && [ $rc -ne 0 ]; then
    bad=$((bad + 1))
    echo "run $i: exit $rc"
    tail -n 5 "$tmp/log$i"
  fi
  rm -rf "$tmp/r$i" "$tmp/log$i"
done
echo "stop-signal-check: $bad of $n runs did not stop cleanly"
[ $bad -eq 0 ]
