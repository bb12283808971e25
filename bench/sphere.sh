#!/usr/bin/env bash
# Spheres of known radius measured through a calibration recovered from board
# captures, by phase shifting and by the networks, beside the same
# measurements through the exact calibration: docs/sphere.md. (The phase
# shifting half is also a test, tests/test_calib.cpp; the networks need a
# training set and networks at the calibration rig's 256 x 256, too slow for
# the test suite.)
#
#   bench/sphere.sh [OUT]        (default out/sphere; resumable: rerun to continue)
#   HSURE_SPHERE_VARIANTS="44 88 matched" bench/sphere.sh   (also networks trained for twice the
#                                  epochs, and on a training set like the part: see below)
#
# The rig is configs/rigs/calib-256.yaml without noise (no read noise, no
# shot noise); 12 board poses tilted by up to 40 degrees are calibrated with
# `--distortion none`, as in the test. Training set: 100 scenes of
# configs/scenes/demo.yaml rendered on the *recovered* calibration (as a user
# does, docs/your-rig.md), one network per frequency with
# configs/cpu-accuracy.yaml at 256 x 256 (seed 1; 80 training images, 44 epochs,
# 64 for the high frequency since commit f62466d; about
# 4 min per network on 2 cores). Measured: 6 scenes of one
# sphere each, rendered by the true rig, imported once with the recovered and
# once with the exact calibration. A network in OUT of other settings than
# today's stops the script (scripts/run_state.sh): give a new OUT after a
# change of the recipe. Run it alone: two heavy jobs on 2 cores slow each
# other several times.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD=${HSURE_BUILD_DIR:-build}
OUT=${1:-out/sphere}
DATA_EXE="$BUILD/src/data/hsure-data"
CALIB_EXE="$BUILD/src/calib/hsure-calib"
TRAIN="$BUILD/src/train/hsure-train"
INFER="$BUILD/src/infer/hsure-infer"
# shellcheck source=bench/accuracy_data.sh
. bench/accuracy_data.sh  # train_or_stop (its RIG is replaced below)
RIG=configs/rigs/calib-256.yaml
BOARD=configs/boards/calib-256.yaml
QUIET=(--set radiometry.read_noise_dn=0 --set radiometry.full_well_e=1e9)
mkdir -p "$OUT"
log() { echo "[sphere $(date +%H:%M:%S)] $*"; }

if [ ! -f "$OUT/calib.yaml" ]; then
  log "board captures and calibration"
  rm -rf "$OUT/board"
  "$DATA_EXE" board --rig "$RIG" "${QUIET[@]}" --set radiometry.supersample=4 --board "$BOARD" --poses 12 --seed 5 \
    --max-tilt-deg 40 --out "$OUT/board" > /dev/null
  "$CALIB_EXE" --captures "$OUT/board" --board "$BOARD" --rig "$RIG" --distortion none --out "$OUT/calib.yaml" \
    > /dev/null
fi
if ! "$DATA_EXE" inspect "$OUT/train.h5" > /dev/null 2>&1; then
  log "training set on the recovered calibration"
  "$DATA_EXE" simulate --quiet --rig "$RIG" "${QUIET[@]}" --calib "$OUT/calib.yaml" --scenes configs/scenes/demo.yaml \
    --scene-set count=100 --scene-set seed=21 --out "$OUT/train.h5"
fi
cat > "$OUT/spheres.yaml" << 'EOF'
count: 6
seed: 31
objects_per_scene: [1, 1]
shape_weights: {freeform: 0, sphere: 1, cylinder: 0, box_steps: 0}
object_size: [0.25, 0.4]
object_height_mm: [4, 8]
max_plane_tilt_deg: 3
EOF
if ! "$DATA_EXE" inspect "$OUT/spheres.h5" > /dev/null 2>&1; then
  log "sphere captures by the true rig"
  rm -rf "$OUT/captures"
  "$DATA_EXE" simulate --quiet --rig "$RIG" "${QUIET[@]}" --scenes "$OUT/spheres.yaml" --out "$OUT/spheres.h5" \
    --dump-frames "$OUT/captures"
fi
for c in recovered exact; do
  if ! "$DATA_EXE" inspect "$OUT/spheres-$c.h5" > /dev/null 2>&1; then
    if [ $c = recovered ]; then cp "$OUT/calib.yaml" "$OUT/captures/calibration.yaml"; fi
    if [ $c = exact ]; then cp "$OUT/board/truth.yaml" "$OUT/captures/calibration.yaml"; fi
    "$DATA_EXE" import --quiet --manifest "$OUT/captures/manifest.yaml" --out "$OUT/spheres-$c.h5"
  fi
done

# The networks of each variant in HSURE_SPHERE_VARIANTS (default "44"; e.g.
# "44 matched"), measured on the same spheres: 44 is the recipe as it is
# (runs/, pred-*.h5); 88 the same recipe with every length doubled: 88
# epochs, a 64-epoch first cycle then 8-epoch cycles, snapshots 64, 72, 80,
# 88, beta warm-up 24 epochs (runs-88/, pred-*-88.h5); matched
# the recipe trained on 100 scenes like the part measured, as docs/your-rig.md
# asks of a user: configs/scenes/demo.yaml with spheres three times as likely
# as each other shape and objects 3-9 mm tall instead of 1-6 mm
# (train-matched.h5, runs-matched/, pred-*-matched.h5).
variant_settings() {
  case $1 in
    44 | matched) ;;
    88) echo "--set train.epochs=88 --set schedule.first_cycle_epochs=64 --set schedule.T_0=8
              --set loss.beta_warmup_epochs=24 --set train.snapshots=[64,72,80,88]
              --set train.early_stopping_patience=88" ;;
    *) echo "sphere.sh: unknown variant '$1' in HSURE_SPHERE_VARIANTS (44, 88 or matched)" >&2; exit 2 ;;
  esac
}
if [[ " ${HSURE_SPHERE_VARIANTS:-44} " = *" matched "* ]] &&
   ! "$DATA_EXE" inspect "$OUT/train-matched.h5" > /dev/null 2>&1; then
  log "training set like the part on the recovered calibration"
  "$DATA_EXE" simulate --quiet --rig "$RIG" "${QUIET[@]}" --calib "$OUT/calib.yaml" --scenes configs/scenes/demo.yaml \
    --scene-set count=100 --scene-set seed=22 \
    --scene-set "shape_weights={freeform: 1, sphere: 3, cylinder: 1, box_steps: 1}" \
    --scene-set "object_height_mm=[3, 9]" --out "$OUT/train-matched.h5"
fi
for variant in ${HSURE_SPHERE_VARIANTS:-44}; do
  settings=$(variant_settings "$variant")
  suffix="" train="$OUT/train.h5"
  [ "$variant" = 44 ] || suffix="-$variant"
  [ "$variant" != matched ] || train="$OUT/train-matched.h5"
  runs=()
  for freq in high mid low; do
    run="$OUT/runs$suffix/$freq"
    runs+=(--run "$run")
    # shellcheck disable=SC2086  # the settings are words
    train_or_stop "$TRAIN" "$run" "$train" $freq configs/cpu-accuracy.yaml --quiet --set train.seed=1 \
      --set "data.input_size=[256, 256]" $settings
  done
  for c in recovered exact; do
    [ -f "$OUT/pred-$c$suffix.h5" ] || "$INFER" measure "${runs[@]}" --data "$OUT/spheres-$c.h5" --split all \
      --out "$OUT/pred-$c$suffix.h5" > /dev/null
  done
done
/usr/bin/python3 bench/sphere_report.py "$OUT" docs/sphere.md
log "wrote docs/sphere.md"
