#!/usr/bin/env bash
# The main job. Today: set-up; the article's pattern and design report and
# the CPU rig's; the CPU-sized demo dataset (simulated) and its inspection;
# the three frequency HSU-Nets and the enhanced U-Net baseline trained with
# configs/cpu-demo.yaml. Inference and evaluation join as they land. Each
# stage skips work whose outputs are already there and valid.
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

# A run is complete when its run.json says so.
completed() { [ -f "$1/run.json" ] && grep -q '"status": "\(completed\|early_stopped\)"' "$1/run.json"; }
for freq in high mid low; do
  for kind in hsunet unet; do
    run="$OUT/runs/$kind-$freq"
    completed "$run" && continue
    resume=()
    [ -f "$run/checkpoints/last.pt" ] && resume=(--resume)
    "$BUILD_DIR/src/train/hsure-train" --config configs/cpu-demo.yaml --data "$OUT/data/demo.h5" --freq "$freq" \
      --out "$run" --set model.kind=$kind "${resume[@]}"
  done
done
echo "demo: patterns in $OUT/pattern-*, datasets in $OUT/data (demo.h5: 100 scenes; sequence.h5: 27 frames),"
echo "      trained networks in $OUT/runs/{hsunet,unet}-{high,mid,low} (snapshots/, metrics.csv)"
