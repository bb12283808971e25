#!/usr/bin/env bash
# ASan + UBSan build of every target that does not link LibTorch (the
# physics, the simulator, the dataset and prediction readers, the metrics and
# hsure-data), then their tests and the replay of the fuzz corpus
# (tests/fuzz); any report fails the run. CI runs it after the suite. LibTorch is not
# built with the sanitizers, so its users are left to the normal suite.
#
#   scripts/sanitize.sh          (build folder: build-sanitize, or HSURE_SANITIZE_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD_DIR=${HSURE_SANITIZE_BUILD_DIR:-build-sanitize}
TESTS=(test_pattern test_design test_psp test_tpu test_uncertainty test_ftp test_calibration test_triangulation
       test_io test_simulator test_dataset test_metrics)
REPLAYS=(dataset prediction files)
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  # Not with HSURE_WERROR: under the sanitizers GCC 12 reports
  # -Wmaybe-uninitialized inside libstdc++'s own <regex>.
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHSURE_SANITIZE=address,undefined > /dev/null
fi
cmake --build "$BUILD_DIR" -j "$(nproc)" --target hsure-data "${TESTS[@]}" "${REPLAYS[@]/#/replay_}"
# Leak checking needs ptrace, which containers often forbid; the rest does not.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
failed=()
for t in "${TESTS[@]}"; do
  if ! (cd "$BUILD_DIR/tests" && "./$t" --gtest_brief=1 > "$t.sanitize.log" 2>&1); then
    failed+=("$t")
    tail -40 "$BUILD_DIR/tests/$t.sanitize.log"
  fi
done
for h in "${REPLAYS[@]}"; do
  if ! "$BUILD_DIR/tests/replay_$h" "tests/fuzz/corpus/$h" > "$BUILD_DIR/tests/replay_$h.sanitize.log" 2>&1; then
    failed+=("replay_$h")
    tail -40 "$BUILD_DIR/tests/replay_$h.sanitize.log"
  fi
done
total=$((${#TESTS[@]} + ${#REPLAYS[@]}))
if ((${#failed[@]})); then
  echo "sanitize: ${#failed[@]} of $total programs failed under ASan+UBSan: ${failed[*]}" >&2
  exit 1
fi
echo "sanitize: $total programs clean under ASan+UBSan (${#TESTS[@]} test programs, ${#REPLAYS[@]} fuzz corpus replays)"
