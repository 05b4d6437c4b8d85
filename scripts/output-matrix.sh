#!/usr/bin/env bash
# Runs a fixed matrix of short training runs (state and pixels, every rule and architecture,
# both torso updates, the routings, DDPG, TD3, demonstrations, bf16, NCHW, and runs stopped with
# SIGTERM and resumed) with one cdacn binary, so that two builds can be compared byte for byte:
#   scripts/output-matrix.sh OLD_BINARY DIR_A
#   scripts/output-matrix.sh NEW_BINARY DIR_B OLD_BINARY   # resumes DIR_A-style checkpoints of OLD
#   diff -r -x timing.csv -x 'events.out.tfevents.*' -x model.pt -x .lock DIR_A DIR_B
#       # must print nothing (add -x model.pt.sha256 against a build older than the model
#       # checksums; the event file, like timing.csv, holds wall-clock times)
# With a third argument the stopped runs are started (and checkpointed) by that binary and
# resumed by the first: checkpoints written by an older build must still resume.
# A refactor is correct when the two directories hold the same config.toml, metrics.csv and
# episodes.csv (docs/design.md). DIR must not exist.
set -euo pipefail
if [ $# -lt 2 ] || [ $# -gt 3 ]; then
  echo "usage: scripts/output-matrix.sh BINARY DIR [CHECKPOINT_WRITER_BINARY]" >&2
  exit 2
fi
bin=$(realpath "$1") out=$2 writer=$(realpath "${3:-$1}")
if [ -e "$out" ]; then
  echo "output-matrix: $out exists (refusing to overwrite)" >&2
  exit 2
fi
mkdir -p "$out"
out=$(realpath "$out")

short=(--set run.iterations=600 --set run.eval_every=200 --set run.eval_steps=100
       --set agent.warmup=64 --set run.checkpoint_every=0)
pix=(--set run.iterations=160 --set run.eval_every=80 --set run.eval_steps=40
     --set agent.warmup=32 --set agent.replay_capacity=500 --set run.checkpoint_every=0)
base=(--set run.iterations=1600 --set run.eval_every=400 --set run.eval_steps=200
      --set run.checkpoint_every=0)

run() {  # NAME ARGS...: one straight run
  local name=$1; shift
  "$bin" train "$@" --out "$out/$name" > "$out/$name.log" 2>&1 \
    || { echo "output-matrix: $name failed (see $out/$name.log)" >&2; exit 1; }
}

stopped() {  # NAME ITERATION ARGS...: started by the writer, SIGTERM after ITERATION, resumed
  local name=$1 at=$2; shift 2
  local marker="$out/$name.paused"
  CDACN_PAUSE_AT="$at:$marker" "$writer" train "$@" --out "$out/$name" > "$out/$name.log" 2>&1 &
  local pid=$!
  for _ in $(seq 1 6000); do [ -e "$marker" ] && break; sleep 0.02; done
  [ -e "$marker" ] || { echo "output-matrix: $name never reached iteration $at" >&2; exit 1; }
  kill -TERM "$pid"
  wait "$pid" || true
  rm -f "$marker"
  "$bin" train --resume "$out/$name" >> "$out/$name.log" 2>&1 \
    || { echo "output-matrix: resuming $name failed (see $out/$name.log)" >&2; exit 1; }
}

for rule in S TD G H; do
  run "acrobot-C-DACN-$rule" --preset acrobot-state --set agent.rule=$rule "${short[@]}"
  run "acrobot-DACN-$rule" --preset acrobot-state --set agent.rule=$rule \
    --set agent.consolidated=false "${short[@]}"
done
run acrobot-C-DACN-G-summed --preset acrobot-state --set agent.torso_update=summed "${short[@]}"
run acrobot-routing-critic --preset acrobot-state --set agent.routing=critic "${short[@]}"
run acrobot-routing-actor --preset acrobot-state --set agent.routing=actor --set agent.rule=S "${short[@]}"
run bounce-C-DACN-H --preset bounce-state --set agent.rule=H "${short[@]}"
run pendulum-quick --preset quick "${base[@]}"
run pendulum-ddpg --preset ddpg "${base[@]}"
run pendulum-td3 --preset td3 "${base[@]}"

# The teacher file lives at one fixed path, because config.toml records it: two matrices in
# different directories then record the same path.
teacher=/tmp/cdacn-output-matrix/teacher.jsonl
mkdir -p "$(dirname "$teacher")"
rm -f "$teacher"
"$bin" record --env acrobot --teacher scripted --episodes 2 --seed 1000 \
  --out "$teacher" > "$out/teacher.log" 2>&1
run acrobot-demo-prefill --preset acrobot-state --demonstrations "$teacher" "${short[@]}"
run acrobot-demo-mix --preset acrobot-state --demonstrations "$teacher" \
  --set agent.demo_fraction=0.25 "${short[@]}"

run pixels-acrobot-C-DACN-G --preset acrobot-pixels "${pix[@]}"
run pixels-acrobot-DACN-S --preset acrobot-pixels --set agent.rule=S --set agent.consolidated=false "${pix[@]}"
run pixels-acrobot-nchw --preset acrobot-pixels --set run.channels_last=false "${pix[@]}"
run pixels-acrobot-bf16 --preset acrobot-pixels --set run.precision=bf16 "${pix[@]}"
run pixels-bounce-C-DACN-TD-summed --preset bounce-pixels --set agent.rule=TD \
  --set agent.torso_update=summed "${pix[@]}"

stopped resumed-acrobot-C-DACN-G 300 --preset acrobot-state "${short[@]}"
stopped resumed-acrobot-demo-mix 250 --preset acrobot-state --demonstrations "$teacher" \
  --set agent.demo_fraction=0.25 "${short[@]}"
stopped resumed-pendulum-td3 900 --preset td3 "${base[@]}"
stopped resumed-pixels-C-DACN-G 100 --preset acrobot-pixels "${pix[@]}"

for p in $("$bin" train --help | sed -n "s/.*configuration: //p" | sed "s/ (default)//" | tr "," " "); do
  "$bin" train --preset "$p" --print-config > "$out/preset-$p.toml"
done
cp "$teacher" "$out/teacher.jsonl"
rm -rf "$out"/*/checkpoint* "$out"/*.log
find "$out" -name model.pt -delete
echo "output-matrix: $(ls -d "$out"/*/ | wc -l) runs in $out"
