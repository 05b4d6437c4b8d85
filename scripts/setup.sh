#!/usr/bin/env bash
# Installs what is missing (Debian 12 packages, by name) and builds cdacn into build/.
# Safe to run again: apt is skipped when every package is present, cmake rebuilds incrementally.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  g++ cmake make pkg-config
  ccache                # reuses compiled objects across builds of this tree and its copies
  libtorch-dev          # neural-network engine (LibTorch 1.13, CPU)
  libopenblas0-openmp   # fast BLAS for libtorch (otherwise reference BLAS, ~4x slower)
  libcli11-dev          # command-line parsing
  libtomlplusplus-dev   # config files (TOML)
  nlohmann-json3-dev    # JSON
  libpng-dev libgif-dev # images: PNG frames, GIF videos
  libssl-dev            # SHA-256 checksums of checkpoints and models (OpenSSL)
  libeigen3-dev         # the fused state learner's matrix products (src/nn/dense_avx512.cpp)
  libdnnl-dev           # oneDNN: the fused learner's convolutions and products (src/nn/conv_stack.cpp)
  libgtest-dev          # tests
  clang-format          # the format check (scripts/check-format.sh, a test)
  libbenchmark-dev      # micro-benchmarks
  gnuplot-nox           # cdacn report: figures (PNG)
  python3-torch         # cdacn bench: the PyTorch-Python reference (bench/reference.py)
  pybind11-dev python3-dev  # the Python module (import cdacn; docs/python.md)
  python3-numpy python3-pytest  # its arrays and its tests (python/tests)
  python3-venv          # .venv: the pinned packages from the package index (python/requirements.txt)
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

# ccache: a source compiled before with the same flags comes from .ccache/ (after `rm -rf build`,
# and in the `pip install .` test's build of a copy of this tree: python/tests/test_pip_install.py).
# Paths are taken relative to the tree (BASEDIR), so a copy elsewhere hits the same entries.
LAUNCHER="env;CCACHE_DIR=$PWD/.ccache;CCACHE_BASEDIR=$PWD;CCACHE_NOHASHDIR=1;ccache"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER="$LAUNCHER" >/dev/null
if ! cmake --build build -j "$(nproc)" >build/build.log 2>&1; then
  grep -E 'error|Error' build/build.log | head -40 >&2
  echo "setup: build failed (full log: build/build.log)" >&2
  exit 1
fi

# The project's virtual environment: Debian's python3 with its site packages (numpy, PyTorch,
# pytest) plus the pinned packages of python/requirements.txt (Gymnasium, TensorBoard,
# scikit-build-core). pip is asked only when the pins are not all installed already.
VENV=.venv
if [ ! -x "$VENV/bin/python" ]; then
  /usr/bin/python3 -m venv --system-site-packages "$VENV"
fi
if ! "$VENV/bin/python" scripts/requirements-met.py python/requirements.txt; then
  echo "setup: installing python/requirements.txt into $VENV" >&2
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r python/requirements.txt >&2
fi
