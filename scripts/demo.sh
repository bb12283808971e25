#!/usr/bin/env bash
# The main job. Today: set-up; the article's pattern and design report and
# the CPU rig's; the CPU-sized demo dataset (simulated) and its inspection;
# the three frequency HSU-Nets and the enhanced U-Net baseline trained with
# configs/cpu-accuracy.yaml (our CPU-scale recipe, docs/accuracy.md); inference on the test split (HSU-Net ensemble, one
# snapshot, MC dropout of a high-frequency network trained with dropout, the enhanced U-Net, FTP), the ensemble and MC
# dropout recalibrated by fits on a recalibration set of 120 more scenes; evaluation and its figures.
# Each stage skips work whose outputs are already there and valid.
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
# The recalibration set: more scenes of the same generator (another seed) that no network trains on, to fit the
# recalibration on. Not the val split's 10: the errors rise and fall together over a scene, so a fit is as
# precise as its number of scenes allows (docs/metrics.md, "Which scenes to fit on").
if ! "$DATA" inspect "$OUT/data/recal.h5" > /dev/null 2>&1; then
  "$DATA" simulate --rig configs/rigs/cpu-128.yaml --scenes configs/scenes/demo.yaml --scene-set count=120 \
    --scene-set seed=13 --out "$OUT/data/recal.h5"
fi
if ! "$DATA" inspect "$OUT/data/sequence.h5" > /dev/null 2>&1; then
  "$DATA" simulate --rig configs/rigs/cpu-128.yaml --scenes configs/scenes/demo.yaml --sequence 27 \
    --out "$OUT/data/sequence.h5"
fi

# A run is this demo's only if today's settings would start it the same way: hsure-train --print-config gives
# the configuration a new run of the same arguments would hold (configs/cpu-accuracy.yaml, its per_frequency
# section, the --set below), compared with the run's config.yaml. A run of other settings (an older recipe) is
# trained again, and the predictions are made again from the runs (the datasets stay).
TRAIN="$BUILD_DIR/src/train/hsure-train"
mkdir -p "$OUT/runs"
# shellcheck source=scripts/run_state.sh
. scripts/run_state.sh
train() {  # run-dir frequency [--set ...]: keeps, continues or (re)trains the run of configs/cpu-accuracy.yaml
  local status=0
  train_run "$TRAIN" "$1" "$OUT/data/demo.h5" "$2" configs/cpu-accuracy.yaml "${@:3}" || status=$?
  if ((status == 3)); then
    echo "demo: $1 was trained with other settings than today's: training it again"
    rm -rf "$1" "$OUT/pred"
    status=0
    train_run "$TRAIN" "$1" "$OUT/data/demo.h5" "$2" configs/cpu-accuracy.yaml "${@:3}" || status=$?
  fi
  return $status
}
for freq in high mid low; do
  for kind in hsunet unet; do
    train "$OUT/runs/$kind-$freq" "$freq" --set model.kind=$kind
  done
done
# MC dropout needs a network trained with dropout, which our recipe is not:
# the high-frequency HSU-Net again with the article's dropout 0.1 (mid and
# low from the recipe's, as in bench/accuracy.sh).
train "$OUT/runs/mc-high" high --set model.dropout=0.1

INFER="$BUILD_DIR/src/infer/hsure-infer"
PRED="$OUT/pred"
mkdir -p "$PRED"
hsu=(--run "$OUT/runs/hsunet-high" --run "$OUT/runs/hsunet-mid" --run "$OUT/runs/hsunet-low")
unet=(--run "$OUT/runs/unet-high" --run "$OUT/runs/unet-mid" --run "$OUT/runs/unet-low")
# A prediction file exists only once complete (written under a temporary name).
infer() {  # output, arguments...
  local out=$1
  shift
  [ -f "$out" ] || "$INFER" measure --data "$OUT/data/demo.h5" --out "$out" "$@"
}
infer "$PRED/hsunet-ensemble.h5" "${hsu[@]}" --name "HSU-Net ensemble" --no-recalibration
infer "$PRED/hsunet-single.h5" "${hsu[@]}" --snapshots last --name "HSU-Net single snapshot" --no-recalibration
mc=(--run "$OUT/runs/mc-high" --run "$OUT/runs/hsunet-mid" --run "$OUT/runs/hsunet-low" --mc-dropout 8)
infer "$PRED/mc-dropout.h5" "${mc[@]}" --name "MC dropout (8 passes)" --no-recalibration
infer "$PRED/unet.h5" "${unet[@]}" --snapshots last --name "enhanced U-Net"
[ -f "$PRED/ftp.h5" ] || "$INFER" ftp --data "$OUT/data/demo.h5" --out "$PRED/ftp.h5" --maps 2
# Beyond the article: the ensemble's recalibration (height-step model and variance map, docs/metrics.md)
# fitted on the recalibration set, then applied. A fit made elsewhere (an earlier demo's, on the val split) or
# without "height_step" is made again, and the predictions made with it are made again too.
unfitted() {  # run-dir prediction-on-the-recalibration-set: whether the run lacks that fit
  ! { grep -qs "\"fitted_on\": \"[^\"]*/$(basename "$2")\"" "$1/recalibration.json" &&
      grep -qs '"height_step"' "$1/recalibration.json"; }
}
fit() { "$BUILD_DIR/src/eval/hsure-eval" --data "$OUT/data/recal.h5" --pred "recal=$1" --fit-recalibration recal; }
[ -f "$PRED/hsunet-ensemble-recal.h5" ] || "$INFER" measure --data "$OUT/data/recal.h5" --split all \
  --out "$PRED/hsunet-ensemble-recal.h5" "${hsu[@]}" --name "HSU-Net ensemble (recalibration set)" --no-recalibration
if unfitted "$OUT/runs/hsunet-high" "$PRED/hsunet-ensemble-recal.h5"; then
  fit "$PRED/hsunet-ensemble-recal.h5"
  rm -f "$PRED/hsunet-ensemble-recalibrated.h5" "$PRED/sequence.h5"
fi
infer "$PRED/hsunet-ensemble-recalibrated.h5" "${hsu[@]}" --name "HSU-Net ensemble, recalibrated" --maps 2
# MC dropout recalibrated the same way, by a fit of its own (kept beside the ensemble's in the mid and low runs).
[ -f "$PRED/mc-dropout-recal.h5" ] || "$INFER" measure --data "$OUT/data/recal.h5" --split all \
  --out "$PRED/mc-dropout-recal.h5" "${mc[@]}" --name "MC dropout (recalibration set)" --no-recalibration
if unfitted "$OUT/runs/mc-high" "$PRED/mc-dropout-recal.h5"; then
  fit "$PRED/mc-dropout-recal.h5"
  rm -f "$PRED/mc-dropout-recalibrated.h5"
fi
infer "$PRED/mc-dropout-recalibrated.h5" "${mc[@]}" --name "MC dropout (8 passes), recalibrated"

"$BUILD_DIR/src/eval/hsure-eval" --data "$OUT/data/demo.h5" --out "$OUT/report" \
  --pred "FTP=$PRED/ftp.h5" --pred "enhanced U-Net=$PRED/unet.h5" \
  --pred "HSU-Net single snapshot=$PRED/hsunet-single.h5" --pred "HSU-Net ensemble=$PRED/hsunet-ensemble.h5" \
  --pred "MC dropout (8 passes)=$PRED/mc-dropout.h5" \
  --pred "HSU-Net ensemble, recalibrated=$PRED/hsunet-ensemble-recalibrated.h5" \
  --pred "MC dropout (8 passes), recalibrated=$PRED/mc-dropout-recalibrated.h5"
/usr/bin/python3 scripts/plot_report.py "$OUT/report" "HSU-Net ensemble, recalibrated"

# The dynamic sequence: one object still, one moving; errors split by object.
[ -f "$PRED/sequence.h5" ] || "$INFER" measure "${hsu[@]}" --data "$OUT/data/sequence.h5" --split all \
  --out "$PRED/sequence.h5" --name "HSU-Net ensemble, recalibrated"
"$BUILD_DIR/src/eval/hsure-eval" --data "$OUT/data/sequence.h5" --out "$OUT/report-sequence" \
  --pred "HSU-Net ensemble, recalibrated=$PRED/sequence.h5" > /dev/null
echo "demo: patterns in $OUT/pattern-*, datasets in $OUT/data, networks in $OUT/runs,"
echo "      predictions in $OUT/pred (maps and point clouds in *_frames/), report in $OUT/report/report.md,
      sequence report (height error of the still and the moving object) in $OUT/report-sequence/report.md"
