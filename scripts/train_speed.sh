#!/usr/bin/env bash
# Measures full training iterations/s (act with pi at batch 1, step, store, sample 32, critic +
# actor update, target copy every 512) for a preset at 1 and 2 torch threads.
# Epsilon is 0 so every iteration acts with the network; one evaluation of one step at the end.
# Usage: scripts/train_speed.sh PRESET ITERATIONS
set -euo pipefail
preset=${1:?usage: scripts/train_speed.sh PRESET ITERATIONS}
iters=${2:?usage: scripts/train_speed.sh PRESET ITERATIONS}
bin="$(dirname "$0")/../build/cdacn"
tmp=$(mktemp -d)
for threads in 1 2; do
  for variant in "true" "false"; do
    out="$tmp/t$threads-$variant"
    "$bin" train --preset "$preset" --set run.iterations="$iters" --set run.eval_every="$iters" \
      --set run.eval_steps=1 --set agent.eps_start=0 --set agent.eps_end=0 --set agent.warmup=32 \
      --set agent.batch_size=32 --set agent.consolidated=$variant --set run.threads=$threads \
      --out "$out" 2>/dev/null
    secs=$(tail -1 "$out/timing.csv" | cut -d, -f2)
    name=$([ "$variant" = true ] && echo C-DACN-G || echo DACN-G)
    awk -v p="$preset" -v n="$name" -v t="$threads" -v i="$iters" -v s="$secs" \
      'BEGIN { printf "%s %s threads=%d: %d iterations in %.2f s = %.1f it/s\n", p, n, t, i, s, i / s }'
  done
done
rm -rf "$tmp"
