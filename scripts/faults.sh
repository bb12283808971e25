#!/usr/bin/env bash
# The fault suite's long mode, for before a release (docs/reliability.md):
# 1. every hostile-file mutation through every tool (scripts/test.sh runs a
#    sample of them), in one process so that the tally covers the whole run:
#    out/faults/summary.json (cases, crashes, partial outputs, harmed inputs,
#    bad inputs accepted), failing when any of them is not zero;
# 2. libFuzzer over the readers (tests/fuzz: datasets, predictions with the
#    evaluation, images, calibration, rig and scene files), built with clang,
#    ASan and UBSan, HSURE_FUZZ_SECONDS per harness (default 120). Inputs that
#    reach new code are merged into tests/fuzz/corpus (commit them: the suite
#    replays that corpus on every run); a crash is saved under
#    out/faults/fuzz/ and fails the run.
#
#   scripts/faults.sh [--no-fuzz] [test_faults options]
#                     (as root the disk-full cases run on a tmpfs, and clang is
#                     installed when missing)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD_DIR=${HSURE_BUILD_DIR:-build}
FUZZ=1
if [ "${1:-}" = "--no-fuzz" ]; then FUZZ=0; shift; fi
mkdir -p out/faults
HSURE_FAULTS_LONG=1 HSURE_FAULTS_SUMMARY=out/faults/summary.json "$BUILD_DIR/tests/test_faults" "$@"
/usr/bin/python3 - <<'PY'
import json
s = json.load(open("out/faults/summary.json"))
print("fault suite (long mode): {cases} cases; crashes {crashes}, backtraces {backtraces}, partial outputs "
      "{partial_outputs}, harmed inputs {harmed_inputs}, bad inputs accepted {accepted_bad_inputs}, "
      "unreadable errors {unreadable_errors}".format(**s))
PY
((FUZZ)) || exit 0

# clang-14 and its runtimes (libFuzzer, ASan, UBSan): only this mode needs them.
FUZZ_PACKAGES=(clang-14 libclang-rt-14-dev)
missing=()
for p in "${FUZZ_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  if [ "$(id -u)" -ne 0 ]; then
    echo "faults: the fuzzers need ${missing[*]} (run as root, or install them; --no-fuzz skips this part)" >&2
    exit 1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
FUZZ_BUILD=${HSURE_FUZZ_BUILD_DIR:-build-fuzz}
if [ ! -f "$FUZZ_BUILD/build.ninja" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$FUZZ_BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DHSURE_SANITIZE=address,undefined -DHSURE_FUZZ=ON > /dev/null
fi
HARNESSES=(dataset prediction files)
cmake --build "$FUZZ_BUILD" -j "$(nproc)" --target "${HARNESSES[@]/#/fuzz_}"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
SECONDS_EACH=${HSURE_FUZZ_SECONDS:-120}
failed=()
for h in "${HARNESSES[@]}"; do
  work=out/faults/fuzz/$h
  rm -rf "$work"
  mkdir -p "$work/new"
  echo "faults: fuzzing the $h readers for $SECONDS_EACH s"
  if ! "$FUZZ_BUILD/tests/fuzz_$h" -max_total_time="$SECONDS_EACH" -timeout=30 -rss_limit_mb=4096 \
      -artifact_prefix="$work/" -print_final_stats=1 "$work/new" "tests/fuzz/corpus/$h" > "$work/log.txt" 2>&1; then
    failed+=("$h")
    grep -A30 "ERROR\|==ERROR\|deadly signal\|uncaught" "$work/log.txt" | head -60 >&2 || tail -40 "$work/log.txt" >&2
  fi
  grep -E "stat::number_of_executed_units|cov:" "$work/log.txt" | tail -2
  # Keep what reached new code (libFuzzer's merge adds only those inputs).
  "$FUZZ_BUILD/tests/fuzz_$h" -merge=1 "tests/fuzz/corpus/$h" "$work/new" > "$work/merge.txt" 2>&1 || true
  echo "faults: tests/fuzz/corpus/$h holds $(find "tests/fuzz/corpus/$h" -type f | wc -l) inputs"
done
if ((${#failed[@]})); then
  echo "faults: the fuzzers found crashes in: ${failed[*]} (inputs under out/faults/fuzz/<harness>/crash-*;" \
       "replay one with build/tests/replay_<harness> FILE)" >&2
  exit 1
fi
echo "faults: ${#HARNESSES[@]} fuzz harnesses ran $SECONDS_EACH s each without a finding"
