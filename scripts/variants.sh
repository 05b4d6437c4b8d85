#!/usr/bin/env bash
# Trains all 8 thesis variants (rules S, TD, G, H x consolidated yes/no) of one preset, one
# after another, into OUT/<variant>/. Usage: scripts/variants.sh PRESET OUT [--set k=v ...]
# (Until the grid command lands, this is how docs/results.md's runs are made.)
set -euo pipefail
preset=${1:?usage: scripts/variants.sh PRESET OUT [--set k=v ...]}
out=${2:?usage: scripts/variants.sh PRESET OUT [--set k=v ...]}
shift 2
bin="$(dirname "$0")/../build/cdacn"
for consolidated in true false; do
  for rule in S TD G H; do
    name=$([ "$consolidated" = true ] && echo C-DACN || echo DACN)-$rule
    if [ -f "$out/$name/model.pt" ]; then echo "skip $name (done)"; continue; fi
    rm -rf "$out/$name.partial"
    "$bin" train --preset "$preset" --set agent.rule=$rule --set agent.consolidated=$consolidated \
      "$@" --out "$out/$name.partial" 2>&1 | grep -v '^eval @' || true
    [ -f "$out/$name.partial/model.pt" ] && mv "$out/$name.partial" "$out/$name"
  done
done
