#!/usr/bin/env bash
# The GPU check, for a machine with a CUDA PyTorch wheel and nothing else
# (no Debian packages, no network): builds the LibTorch-only targets
# (-DHSURE_GPU_CHECK=ON: networks, training and inference cores, gpu/gpu_check)
# against the wheel's LibTorch, with nlohmann-json and CLI11 headers unpacked
# from Debian .deb files fetched beforehand on a machine with apt
# (scripts/gpu_check.sh --fetch-debs writes them to gpu/debs/), then runs
# gpu_check on CUDA: fp16 training steps with the GradScaler, the folded fp16
# inference network against fp32, and the time of the article's 12 passes
# at 912 x 912 against our eager fp32 and the PyTorch reference.
# Extra arguments go to gpu_check.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--fetch-debs" ]; then
  mkdir -p gpu/debs
  (cd gpu/debs && apt-get download nlohmann-json3-dev libcli11-dev)
  exit 0
fi
BUILD=${HSURE_GPU_BUILD:-build-gpu}
PY=${PYTHON:-python3}
PREFIX=$("$PY" -c 'import torch; print(torch.utils.cmake_prefix_path)')
HEADERS="$PWD/$BUILD/headers/usr/include"
if [ ! -d "$HEADERS/nlohmann" ]; then
  ls gpu/debs/*.deb > /dev/null 2>&1 || { echo "gpu_check: no gpu/debs/*.deb: run scripts/gpu_check.sh --fetch-debs where apt works" >&2; exit 1; }
  for deb in gpu/debs/*.deb; do dpkg -x "$deb" "$BUILD/headers"; done
fi
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DHSURE_GPU_CHECK=ON -DCMAKE_PREFIX_PATH="$PREFIX" \
  -DHSURE_HEADERS="$HEADERS"
cmake --build "$BUILD" -j "$(nproc)"
# The benchmark at the article's 912 x 912 (HSURE_GPU_SIZE to change it):
# gpu_check's folded fp16 and eager fp32 passes, then the article's way
# (bench/reference/infer_reference.py, PyTorch eager fp32) on the same GPU.
SIZE=${HSURE_GPU_SIZE:-912}
"$BUILD/gpu/gpu_check" --device cuda --size "$SIZE" "$@"
"$PY" bench/reference/infer_reference.py --device cuda --width 64 --size "$SIZE"
