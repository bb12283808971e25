#!/usr/bin/env bash
# The fault suite's long mode, for before a release (docs/reliability.md):
# every hostile-file mutation through every tool (scripts/test.sh runs a
# sample of them), in one process so that the tally covers the whole run.
# Writes out/faults/summary.json (cases, crashes, partial outputs, harmed
# inputs, bad inputs accepted) and fails when any of them is not zero.
#
#   scripts/faults.sh            (as root the disk-full cases run on a tmpfs)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD_DIR=${HSURE_BUILD_DIR:-build}
mkdir -p out/faults
HSURE_FAULTS_LONG=1 HSURE_FAULTS_SUMMARY=out/faults/summary.json "$BUILD_DIR/tests/test_faults" "$@"
/usr/bin/python3 - <<'PY'
import json
s = json.load(open("out/faults/summary.json"))
print("fault suite (long mode): {cases} cases; crashes {crashes}, backtraces {backtraces}, partial outputs "
      "{partial_outputs}, harmed inputs {harmed_inputs}, bad inputs accepted {accepted_bad_inputs}, "
      "unreadable errors {unreadable_errors}".format(**s))
PY
