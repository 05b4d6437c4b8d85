#!/usr/bin/env bash
# Builds the C++ tree against the LibTorch inside .venv-bench's current PyTorch (its CMake prefix,
# torch.utils.cmake_prefix_path) into BUILD (default build-torch-current/), for the side-by-side
# figures in docs/benchmarks.md ("Current PyTorch"). Run bench/sb3/run.sh once first (it makes
# .venv-bench). The index's Linux wheel is a CUDA build: TORCH_CUDA_ARCH_LIST spares its CMake
# config the GPU probe (none here), and -rpath-link points the linker at the wheel's own NCCL
# and CUDA runtime, not at a system copy of another version. Everything runs on the CPU.
#   bench/sb3/build-with-current-torch.sh [BUILD]     then: ctest --test-dir BUILD -j 2
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build-torch-current}
PY=.venv-bench/bin/python
[ -x "$PY" ] || { echo "build-with-current-torch: no $PY: run bench/sb3/run.sh first" >&2; exit 1; }
PREFIX=$("$PY" -c "import torch.utils; print(torch.utils.cmake_prefix_path)")
NV=$("$PY" -c "import os, torch; print(os.path.join(os.path.dirname(torch.__file__), '..', 'nvidia'))")
LINK=""
for d in nccl/lib cu13/lib cudnn/lib nvshmem/lib cusparselt/lib; do
  [ -d "$NV/$d" ] && LINK="$LINK:$(cd "$NV/$d" && pwd)"
done
LINK=${LINK#:}
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-8.0}
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$PREFIX" \
  -DCDACN_BUILD_PYTHON=OFF \
  ${LINK:+-DCMAKE_EXE_LINKER_FLAGS="-Wl,-rpath-link,$LINK" -DCMAKE_SHARED_LINKER_FLAGS="-Wl,-rpath-link,$LINK"} \
  >/dev/null
cmake --build "$BUILD" -j "$(nproc)"
echo "build-with-current-torch: $BUILD/cdacn against $("$PY" -c 'import torch; print(torch.__version__)')"
