#!/usr/bin/env bash
# Copies the small files of every finished run of a grid (config.toml, metrics.csv, episodes.csv,
# timing.csv, and learner.txt where the run wrote one; a run is finished when its model.pt exists) into DEST with the grid's layout
# (DEST/<group>/<variant>/seed<K>/), so `cdacn report DEST` rebuilds the figures and the table from
# the repository alone. Models, checkpoints and replay are never copied. A file already in DEST is
# left alone when identical and is an error when it differs (nothing is overwritten).
#   scripts/keep-results.sh runs/acrobot-state results/acrobot-state
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: scripts/keep-results.sh GRID DEST" >&2
  exit 2
fi
grid=$1 dest=$2
if [ ! -d "$grid" ]; then
  echo "keep-results: grid directory '$grid' does not exist" >&2
  exit 2
fi

kept=0 skipped=0
while IFS= read -r -d '' model; do
  run=$(dirname "$model")
  rel=${run#"$grid"/}
  for f in config.toml metrics.csv episodes.csv timing.csv; do
    if [ ! -f "$run/$f" ]; then
      echo "keep-results: $run has no $f" >&2
      exit 2
    fi
    if [ -e "$dest/$rel/$f" ] && ! cmp -s "$run/$f" "$dest/$rel/$f"; then
      echo "keep-results: $dest/$rel/$f exists and differs from $run/$f (not overwritten)" >&2
      exit 2
    fi
  done
  # learner.txt: the update backend the run trained with (runs from before it have none).
  if [ -f "$run/learner.txt" ] && [ -e "$dest/$rel/learner.txt" ] &&
    ! cmp -s "$run/learner.txt" "$dest/$rel/learner.txt"; then
    echo "keep-results: $dest/$rel/learner.txt exists and differs from $run/learner.txt (not overwritten)" >&2
    exit 2
  fi
  mkdir -p "$dest/$rel"
  for f in config.toml metrics.csv episodes.csv timing.csv; do cp "$run/$f" "$dest/$rel/$f"; done
  if [ -f "$run/learner.txt" ]; then cp "$run/learner.txt" "$dest/$rel/learner.txt"; fi
  kept=$((kept + 1))
done < <(find "$grid" -name model.pt -print0 | sort -z)
while IFS= read -r -d '' _; do skipped=$((skipped + 1)); done < <(
  find "$grid" -type d -name 'seed*' -exec sh -c '[ ! -f "$1/model.pt" ]' _ {} \; -print0)
echo "keep-results: kept $kept finished run(s) in $dest; $skipped unfinished left out" >&2
