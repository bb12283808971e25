#!/usr/bin/env bash
# The main job. For now: set-up, then the article's pattern and its design
# report, and the CPU rig's pattern and report.
# Later stages (simulate, train, infer, evaluate) join as they land.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${HSURE_BUILD_DIR:-build}
OUT=${HSURE_DEMO_OUT:-out/demo}
mkdir -p "$OUT"
"$BUILD_DIR/src/data/hsure-data" pattern --rig configs/rigs/paper.yaml --out "$OUT/pattern-paper"
"$BUILD_DIR/src/data/hsure-data" pattern --rig configs/rigs/cpu-128.yaml --out "$OUT/pattern-cpu-128"
echo "demo: patterns and design reports in $OUT/pattern-paper and $OUT/pattern-cpu-128"
