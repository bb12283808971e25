#!/usr/bin/env bash
# The main job. Today: set-up; the article's pattern and design report and
# the CPU rig's; the CPU-sized demo dataset (simulated) and its inspection.
# Later stages (train, infer, evaluate) join as they land. Each stage skips
# work whose outputs are already there and valid.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${HSURE_BUILD_DIR:-build}
OUT=${HSURE_DEMO_OUT:-out/demo}
DATA="$BUILD_DIR/src/data/hsure-data"
mkdir -p "$OUT"

for rig in paper cpu-128; do
  if [ ! -f "$OUT/pattern-$rig/hfcf.png" ]; then
    "$DATA" pattern --rig "configs/rigs/$rig.yaml" --out "$OUT/pattern-$rig"
  fi
done

# A dataset that inspect can read is complete (it is renamed into place only when written).
if ! "$DATA" inspect "$OUT/data/demo.h5" > /dev/null 2>&1; then
  "$DATA" simulate --rig configs/rigs/cpu-128.yaml --scenes configs/scenes/demo.yaml --out "$OUT/data/demo.h5"
fi
"$DATA" inspect "$OUT/data/demo.h5" | tee "$OUT/data/demo.inspect.txt"
if ! "$DATA" inspect "$OUT/data/sequence.h5" > /dev/null 2>&1; then
  "$DATA" simulate --rig configs/rigs/cpu-128.yaml --scenes configs/scenes/demo.yaml --sequence 27 \
    --out "$OUT/data/sequence.h5"
fi
echo "demo: patterns in $OUT/pattern-*, datasets in $OUT/data (demo.h5: 100 scenes; sequence.h5: 27 frames)"
