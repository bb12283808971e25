#!/usr/bin/env bash
# Levers of our recipe measured at the demo's scale, where bench/accuracy.sh
# (about 100 minutes with bf16, several hours on an fp32-only CPU) does not
# fit: each lever against configs/cpu-accuracy.yaml on all three frequencies,
# seeds 1, 2, 3, every figure the mean and the range over seeds; results in
# docs/accuracy-levers.md (bench/accuracy_levers_report.py).
#
#   bench/accuracy_levers.sh [OUT]   (default out/accuracy-levers; resumable: rerun to continue)
#
# Data: the demo's dataset (100 scenes of configs/rigs/cpu-128.yaml and
# configs/scenes/demo.yaml, 80 train, 10 val, 10 test, as scripts/demo.sh
# simulates it) and the shifted test set of bench/accuracy.sh (30 scenes:
# projector gamma 1.2, more sensor noise, no free-form surfaces, taller
# objects), never seen in training.
# Levers (HSURE_LEVERS, default "channels"):
#   phase     loss.nll_residual=phase: the NLL of the residual across the
#             predicted phasor only (the component that moves the phase)
#   channels  loss.nll_residual=channels: the article's NLL of N and D each
#   restartS  schedule.restart_lr_scale=S (e.g. restart0.2): the short cycles
#             after the long first one restart at S x optim.lr
# docs/accuracy-levers.md: HSURE_LEVERS="channels restart0.2 restart0.5".
# Its ours and channels networks are those of an earlier invocation, made
# with HSURE_LEVERS=phase while ours still had the article's NLL (then
# "phase" and "ours"; their effective configs are those of ours and channels
# now), their folders renamed; the restart levers were trained after.
# Per seed: ours and each lever as an ensemble (raw, and with the variance
# map fitted on the val split) and each of its snapshots alone (raw); and, unless
# HSURE_LEVERS_UNET=0, the enhanced U-Net (ours with model.kind=unet, its
# last snapshot; the levers leave it unchanged).
# A run in OUT of other settings than today's (configs/cpu-accuracy.yaml has
# changed since, or a lever's meaning) stops the script (scripts/run_state.sh):
# its figures would not be today's recipe. Give a new OUT after such a change.
# Run it alone: two heavy jobs on 2 cores slow each other several times.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD=${HSURE_BUILD_DIR:-build}
OUT=${1:-out/accuracy-levers}
SEEDS=${HSURE_ACCURACY_SEEDS:-"1 2 3"}
LEVERS=${HSURE_LEVERS:-channels}
DATA_EXE="$BUILD/src/data/hsure-data"
TRAIN="$BUILD/src/train/hsure-train"
INFER="$BUILD/src/infer/hsure-infer"
EVAL="$BUILD/src/eval/hsure-eval"
mkdir -p "$OUT/data" "$OUT/runs" "$OUT/pred" "$OUT/report"
# shellcheck source=bench/cpu_id.sh
. bench/cpu_id.sh
echo "$MODEL ($FLAGS)" >> "$OUT/report/cpu_per_invocation"
log() { echo "[levers $(date +%H:%M:%S)] $*"; }
start_s=$(date +%s)

# shellcheck source=bench/accuracy_data.sh
. bench/accuracy_data.sh
ID="$OUT/data/demo.h5"
SHIFTED="$OUT/data/shifted.h5"
simulate_missing "$ID"
simulate_missing "$SHIFTED" "${shifted_set_args[@]}"
"$DATA_EXE" inspect --json "$ID" > "$OUT/data/demo.inspect.json"

lever_settings() {
  case $1 in
    ours) ;;
    phase) echo "--set loss.nll_residual=phase" ;;
    channels) echo "--set loss.nll_residual=channels" ;;
    restart*) echo "--set schedule.restart_lr_scale=${1#restart}" ;;
    *) echo "unknown lever '$1' (known: phase, channels, restart<scale>)" >&2; exit 2 ;;
  esac
}
train() {  # run-dir freq seed [--set ...]
  local run=$1 freq=$2 seed=$3
  shift 3
  train_or_stop "$TRAIN" "$run" "$ID" "$freq" configs/cpu-accuracy.yaml --quiet --set train.seed="$seed" "$@"
}

for seed in $SEEDS; do
  R="$OUT/runs/s$seed"
  P="$OUT/pred/s$seed"
  mkdir -p "$R" "$P"
  for recipe in ours $LEVERS; do
    for freq in high mid low; do
      # shellcheck disable=SC2046  # the settings are words
      train "$R/$recipe-$freq" $freq $seed $(lever_settings $recipe)
    done
  done
  if [ "${HSURE_LEVERS_UNET:-1}" = 1 ]; then
    # One U-Net per seed: it has no variance and so no NLL, which is all the levers change.
    for freq in high mid low; do train "$R/unet-$freq" $freq $seed --set model.kind=unet; done
  fi
  log "predictions of seed $seed"
  for recipe in ours $LEVERS; do
    runs=(--run "$R/$recipe-high" --run "$R/$recipe-mid" --run "$R/$recipe-low")
    measure "$P/val-$recipe.h5" "$ID" val "${runs[@]}" --no-recalibration
    grep -qs '"fitted_for"' "$R/$recipe-high/recalibration.json" ||
      "$EVAL" --data "$ID" --pred "val=$P/val-$recipe.h5" --fit-recalibration val > /dev/null
  done
  for set in test shifted; do
    data=$ID split=test
    [ $set = shifted ] && data=$SHIFTED split=all
    preds=()
    for recipe in ours $LEVERS; do
      runs=(--run "$R/$recipe-high" --run "$R/$recipe-mid" --run "$R/$recipe-low")
      measure "$P/$set-$recipe-raw.h5" "$data" $split "${runs[@]}" --no-recalibration
      measure "$P/$set-$recipe.h5" "$data" $split "${runs[@]}"
      preds+=(--pred "$recipe-raw=$P/$set-$recipe-raw.h5" --pred "$recipe=$P/$set-$recipe.h5")
      for k in 1 2 3 4; do
        measure "$P/$set-$recipe-only$k.h5" "$data" $split "${runs[@]}" --snapshots only:$k --no-recalibration
        preds+=(--pred "$recipe-only$k=$P/$set-$recipe-only$k.h5")
      done
    done
    if [ "${HSURE_LEVERS_UNET:-1}" = 1 ]; then
      measure "$P/$set-unet.h5" "$data" $split --run "$R/unet-high" --run "$R/unet-mid" --run "$R/unet-low" \
        --snapshots last
      preds+=(--pred "unet=$P/$set-unet.h5")
    fi
    report="$OUT/report/s$seed-$set"
    [ -f "$report/report.json" ] || "$EVAL" --data "$data" --out "$report" "${preds[@]}" > /dev/null
  done
  log "seed $seed done after $(( ($(date +%s) - start_s) / 60 )) min"
done
echo $(( $(date +%s) - start_s )) >> "$OUT/report/seconds_per_invocation"
/usr/bin/python3 bench/accuracy_levers_report.py "$OUT" docs/accuracy-levers.md $LEVERS
log "wrote docs/accuracy-levers.md"
