#!/usr/bin/env bash
# cdacn beside Stable-Baselines3 on Pendulum-v1, and the PyTorch-Python reference with a current
# PyTorch (docs/benchmarks.md, "Beside Stable-Baselines3" and "Current PyTorch").
# Makes its own venv (.venv-bench: Debian's python3 with its site packages, so Debian's numpy
# stays, plus the pins of bench/sb3/requirements.txt: Stable-Baselines3 and a current PyTorch,
# which shadows Debian's 1.13 there only), then runs bench/sb3/compare.py. Not part of the tests.
#   bench/sb3/run.sh OUT [compare.py options]     e.g. bench/sb3/run.sh /tmp/sb3 --seeds 5
# Needs the build (scripts/setup.sh): the cdacn binary and build/python for cdacn/Pendulum-v1.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -ge 1 ] || { echo "usage: bench/sb3/run.sh OUT [compare.py options]" >&2; exit 2; }
OUT=$1; shift
[ -x build/cdacn ] || { echo "bench/sb3/run.sh: no build/cdacn: run scripts/setup.sh first" >&2; exit 1; }
VENV=.venv-bench
[ -x "$VENV/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$VENV"
if ! "$VENV/bin/python" scripts/requirements-met.py bench/sb3/requirements.txt; then
  echo "bench/sb3/run.sh: installing bench/sb3/requirements.txt into $VENV (PyTorch: ~3 GB)" >&2
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r bench/sb3/requirements.txt >&2
fi
PYTHONPATH="$PWD/build/python" OMP_NUM_THREADS=1 exec "$VENV/bin/python" bench/sb3/compare.py \
  --cdacn build/cdacn --out "$OUT" "$@"
