#!/usr/bin/env bash
# clang-tidy (.clang-tidy: the bugprone and performance checks) over every
# source that does not include LibTorch; any finding fails the run. CI runs
# it after the sanitizer build. (LibTorch's headers would make each file a
# 30 s parse; its users are left to the compiler's warnings.)
#
#   scripts/tidy.sh          (compile database: build-tidy, or HSURE_TIDY_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD_DIR=${HSURE_TIDY_BUILD_DIR:-build-tidy}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_EXPORT_COMPILE_COMMANDS=ON > /dev/null
FILES=()
for f in src/util/*.cpp src/fpp/*.cpp src/data/*.cpp src/calib/*.cpp src/eval/*.cpp \
         src/infer/{measure,prediction,reconstruct,recalibration}.cpp src/model/{run_info,run_directory}.cpp; do
  [ "$f" = src/data/torch_dataset.cpp ] || FILES+=("$f")
done
if printf '%s\n' "${FILES[@]}" | xargs -P "$(nproc)" -n 4 clang-tidy-14 -p "$BUILD_DIR" --quiet \
     > "$BUILD_DIR/tidy.log" 2>&1; then
  echo "tidy: ${#FILES[@]} files clean (.clang-tidy)"
else
  grep -v 'warnings generated\|^Suppressed \|^Use -header-filter' "$BUILD_DIR/tidy.log" >&2 || true
  echo "tidy: findings above (.clang-tidy)" >&2
  exit 1
fi
