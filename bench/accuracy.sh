#!/usr/bin/env bash
# The accuracy benchmark behind docs/accuracy.md: do the article's claims
# hold at CPU scale, and what does each of our deviations buy?
#
#   bench/accuracy.sh [OUT]        (default out/accuracy; resumable: rerun to continue)
#
# Data: 180 simulated scenes (configs/rigs/cpu-128.yaml, configs/scenes/demo.yaml
# with its own seed; 144 train, 18 val, 18 test) and a shifted test set of 30
# scenes the networks never see: projector gamma 1.2 instead of 1.0, more
# sensor noise (read noise 1.5 DN, full well 4000 e-), no free-form surfaces
# (spheres, cylinders and stepped boxes only) and taller objects (4-9 mm
# instead of 1-6 mm). Two more sets of the training data's generator that no
# network trains on, 120 scenes each: the recalibration set, on which every
# recalibration is fitted, and the judging set, on which the targets are
# judged again on more scenes than the test split's 18.
# Networks, each for seeds 1, 2, 3 (every figure is reported as the mean and
# the range over seeds):
#   ours     configs/cpu-accuracy.yaml, the three frequencies (the high
#            frequency's network 64 epochs, the others 44: its per_frequency section)
#   unet     the enhanced U-Net, same recipe, data, budget and seed
#   article  the article's recipe (configs/cpu-demo.yaml) at the same budget:
#            44 epochs, four 11-epoch cycles, beta warm-up 16 epochs (the
#            high frequency: 64 epochs, four 16-epoch cycles, warm-up 24)
#   levers   ours with one setting changed (on one frequency, the others
#            from ours, or on all three): dropout 0.1 on the high frequency
#            (the article's, and our recipe's until commit bbc76ff; its
#            network also gives the MC dropout rows)
# Predictions: ours as an ensemble (raw and recalibrated on the
# recalibration set), the ensemble of its last two snapshots, the ensemble
# weighted by its snapshots' precision (raw; test split and judging set
# only), each of its snapshots alone, MC dropout (8 passes of the
# dropout-0.1 high-frequency network; ours, without dropout, for mid and
# low; raw and recalibrated), the U-Net, the article recipe's ensemble (raw
# and recalibrated), the levers, FTP; on the test split and on the shifted
# set; ours, its snapshots, the U-Net and the levers on the judging set.
# Then bench/accuracy_report.py writes docs/accuracy.md
# (with HSURE_ACCURACY_EARLIER=DIR, the OUT of an earlier run at a smaller
# budget, its figures beside this run's: of this script, or of
# bench/accuracy_levers.sh, the same recipe on the demo's 80 training scenes).
# Run it alone: two heavy jobs on 2 cores slow each other several times.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
BUILD=${HSURE_BUILD_DIR:-build}
OUT=${1:-out/accuracy}
SEEDS=${HSURE_ACCURACY_SEEDS:-"1 2 3"}
DATA_EXE="$BUILD/src/data/hsure-data"
TRAIN="$BUILD/src/train/hsure-train"
INFER="$BUILD/src/infer/hsure-infer"
EVAL="$BUILD/src/eval/hsure-eval"
mkdir -p "$OUT/data" "$OUT/runs" "$OUT/pred" "$OUT/report"
log() { echo "[accuracy $(date +%H:%M:%S)] $*"; }
start_s=$(date +%s)

# shellcheck source=bench/accuracy_data.sh
. bench/accuracy_data.sh
ID="$OUT/data/test.h5"
SHIFTED="$OUT/data/shifted.h5"
simulate_missing "$ID" --scene-set count=180 --scene-set seed=11
simulate_missing "$SHIFTED" "${shifted_set_args[@]}"
# The recalibration set: scenes of the training data's generator that no
# network trains on, only to fit the recalibration. Not the val split's 18:
# the low frequency's errors are correlated over a scene, so its coverage
# on 18 scenes is uncertain by several times the targets' width
# (docs/accuracy.md, "How many scenes a recalibration needs").
RECAL="$OUT/data/recal.h5"
simulate_missing "$RECAL" --scene-set count=120 --scene-set seed=13
# The judging set: 120 more such scenes, to judge the targets on more scenes
# than the test split has, for the same reason.
JUDGE="$OUT/data/judge.h5"
simulate_missing "$JUDGE" --scene-set count=120 --scene-set seed=14
"$DATA_EXE" inspect --json "$RECAL" > "$OUT/data/recal.inspect.json"
"$DATA_EXE" inspect --json "$JUDGE" > "$OUT/data/judge.inspect.json"
"$DATA_EXE" inspect --json "$ID" > "$OUT/data/test.inspect.json"
"$DATA_EXE" inspect --json "$SHIFTED" > "$OUT/data/shifted.inspect.json"

train() {  # run-dir freq seed config [--set ...]
  local run=$1 freq=$2 seed=$3 config=$4
  shift 4
  # A run of other settings than today's (a changed recipe or lever) cannot
  # be reused, and the predictions made from it are not today's either.
  train_or_stop "$TRAIN" "$run" "$ID" "$freq" "$config" --quiet --set train.seed="$seed" "$@"
  training_s=$((training_s + train_run_s))
}
training_s=0  # this invocation's seconds in train(): the report separates them from the rest
# Levers, each one setting of ours changed on one frequency's network (the
# other two from ours), named NAME-FREQUENCY (FREQUENCY "all": on the three):
# dropout01-high: dropout 0.1, which our recipe dropped after the run of
#   commit bbc76ff (does it still cost accuracy, and how wide does it make
#   the raw variance?; the network also gives the MC dropout row);
# The levers of the earlier runs (the previous recipe's rates and the
# log-variance rows 100x faster, on all three frequencies: the run of commit
# c3a8a79, dropped from the run to keep it within 100 minutes; twice the
# epochs on all three frequencies,
# learning rates 1e-3, 2e-3 and 8e-3 on the high frequency, width 24 for half
# the epochs, log-variance rate x10 and x1, detached-mean
# NLL on the high and the low frequency, beta-NLL on the high and the low,
# logvar_init 0, uniform cycles, the flip along the fringes) are kept in
# docs/accuracy.md; those of the demo's scale in docs/accuracy-levers.md, and
# 1.5x the epochs on the high frequency (the lever epochs66-high of the run
# of commit 294f043) joined the recipe.
LEVERS="dropout01-high"
lever_settings() {
  case $1 in
    dropout01-high) echo "--set model.dropout=0.1" ;;
  esac
}
# The frequencies a lever changes.
lever_frequencies() { if [ "${1##*-}" = all ]; then echo high mid low; else echo "${1##*-}"; fi; }
# The runs of a lever's prediction: the lever's on its frequencies, ours on the others.
lever_runs() {  # runs-dir lever
  local freq
  for freq in high mid low; do
    if [[ " $(lever_frequencies "$2") " = *" $freq "* ]]; then echo "--run $1/lever-${2%-*}-$freq"
    else echo "--run $1/ours-$freq"; fi
  done
}
# The article's recipe at the budget of ours on each frequency: the paper's 80 epochs, 20-epoch cycles and
# 30-epoch warm-up scaled to 44 epochs (64 on the high frequency, as ours).
article_settings() {  # frequency
  if [ "$1" = high ]; then
    echo "--set train.epochs=64 --set schedule.T_0=16 --set loss.beta_warmup_epochs=24
          --set train.snapshots=[16,32,48,64] --set train.early_stopping_patience=64"
  else
    echo "--set train.epochs=44 --set schedule.T_0=11 --set loss.beta_warmup_epochs=16
          --set train.snapshots=[11,22,33,44] --set train.early_stopping_patience=44"
  fi
}
# The dataset and split of a test set (test: the test split; shifted, judge: all of that set) into data, split.
test_set() {
  data=$ID split=test
  if [ "$1" = shifted ]; then data=$SHIFTED split=all; fi
  if [ "$1" = judge ]; then data=$JUDGE split=all; fi
}
recalibrate() {  # prediction-on-the-recalibration-set  (writes recalibration.json into its runs)
  "$EVAL" --data "$RECAL" --pred "recal=$1" --fit-recalibration recal > /dev/null
}
# Whether a run's recalibration.json holds a fit on the recalibration set
# made with the height-step model (earlier fits: on the val split, or without it).
fitted() {  # run-dir prediction-name
  grep -qs "\"fitted_on\": \"[^\"]*/$2\"" "$1/recalibration.json" && grep -qs '"height_step"' "$1/recalibration.json"
}

for seed in $SEEDS; do
  R="$OUT/runs/s$seed"
  P="$OUT/pred/s$seed"
  mkdir -p "$R" "$P"
  for freq in high mid low; do
    train "$R/ours-$freq" $freq $seed configs/cpu-accuracy.yaml
    train "$R/unet-$freq" $freq $seed configs/cpu-accuracy.yaml --set model.kind=unet
    # shellcheck disable=SC2046  # the settings are words
    train "$R/article-$freq" $freq $seed configs/cpu-demo.yaml $(article_settings $freq)
  done
  for lever in $LEVERS; do
    for freq in $(lever_frequencies $lever); do
      # shellcheck disable=SC2046  # the settings are words
      train "$R/lever-${lever%-*}-$freq" $freq $seed configs/cpu-accuracy.yaml $(lever_settings $lever)
    done
  done

  ours=(--run "$R/ours-high" --run "$R/ours-mid" --run "$R/ours-low")
  unet=(--run "$R/unet-high" --run "$R/unet-mid" --run "$R/unet-low")
  article=(--run "$R/article-high" --run "$R/article-mid" --run "$R/article-low")
  log "predictions of seed $seed"
  # Raw predictions first: the recalibration is fitted on the recalibration
  # set's raw predictions of each ensemble; the val split's are read by
  # accuracy_report.py, which fits there too to compare.
  measure "$P/ours-val.h5" "$ID" val "${ours[@]}" --no-recalibration
  measure "$P/recalset-ours-raw.h5" "$RECAL" all "${ours[@]}" --no-recalibration
  fitted "$R/ours-high" recalset-ours-raw.h5 || recalibrate "$P/recalset-ours-raw.h5"
  measure "$P/recalset-article-raw.h5" "$RECAL" all "${article[@]}" --no-recalibration
  fitted "$R/article-high" recalset-article-raw.h5 || recalibrate "$P/recalset-article-raw.h5"
  # MC dropout's own fit (added after the first full runs), kept beside the ensemble's in the same files.
  mc=(--run "$R/lever-dropout01-high" --run "$R/ours-mid" --run "$R/ours-low" --mc-dropout 8)
  measure "$P/recalset-ours-mc.h5" "$RECAL" all "${mc[@]}" --no-recalibration
  fitted "$R/lever-dropout01-high" recalset-ours-mc.h5 || recalibrate "$P/recalset-ours-mc.h5"
  for set in test shifted; do
    test_set $set
    measure "$P/$set-ours.h5" "$data" $split "${ours[@]}"
    measure "$P/$set-ours-raw.h5" "$data" $split "${ours[@]}" --no-recalibration
    # Raw, like the ensembles they are compared with in the snapshot table.
    for k in 1 2 3 4; do
      measure "$P/$set-ours-only$k.h5" "$data" $split "${ours[@]}" --snapshots only:$k --no-recalibration
    done
    measure "$P/$set-ours-mc.h5" "$data" $split "${mc[@]}" --no-recalibration
    measure "$P/$set-unet.h5" "$data" $split "${unet[@]}" --snapshots last
    measure "$P/$set-article.h5" "$data" $split "${article[@]}"
    measure "$P/$set-article-raw.h5" "$data" $split "${article[@]}" --no-recalibration
    measure "$P/$set-article-single.h5" "$data" $split "${article[@]}" --snapshots last --no-recalibration
    for lever in $LEVERS; do
      # shellcheck disable=SC2046  # the runs are words
      measure "$P/$set-lever-${lever%-*}.h5" "$data" $split $(lever_runs "$R" $lever) --no-recalibration
    done
    [ -f "$OUT/pred/$set-ftp.h5" ] || "$INFER" ftp --data "$data" --split $split --out "$OUT/pred/$set-ftp.h5" > /dev/null
    report="$OUT/report/s$seed-$set"
    if [ ! -f "$report/report.json" ]; then
      preds=(--pred "ours=$P/$set-ours.h5" --pred "ours-raw=$P/$set-ours-raw.h5" --pred "ours-mc=$P/$set-ours-mc.h5"
             --pred "unet=$P/$set-unet.h5" --pred "article=$P/$set-article.h5"
             --pred "article-raw=$P/$set-article-raw.h5" --pred "article-single=$P/$set-article-single.h5"
             --pred "ftp=$OUT/pred/$set-ftp.h5")
      for k in 1 2 3 4; do preds+=(--pred "ours-only$k=$P/$set-ours-only$k.h5"); done
      for lever in $LEVERS; do preds+=(--pred "lever-${lever%-*}=$P/$set-lever-${lever%-*}.h5"); done
      "$EVAL" --data "$data" --out "$report" "${preds[@]}" > /dev/null
    fi
  done
  # Added after the first full runs, each in a report of its own that
  # accuracy_report.py joins to the seed's: the ensemble of the last two
  # snapshots only (40 and 44), and MC dropout with its own recalibration.
  for set in test shifted; do
    test_set $set
    measure "$P/$set-ours-last2.h5" "$data" $split "${ours[@]}" --snapshots 2 --no-recalibration
    extra="$OUT/report/s$seed-$set.last2"
    [ -f "$extra/report.json" ] || "$EVAL" --data "$data" --out "$extra" --pred "ours-last2=$P/$set-ours-last2.h5" \
      > /dev/null
    measure "$P/$set-ours-mc-recal.h5" "$data" $split "${mc[@]}"
    extra="$OUT/report/s$seed-$set.mc"
    [ -f "$extra/report.json" ] || "$EVAL" --data "$data" --out "$extra" --pred "ours-mc-recal=$P/$set-ours-mc-recal.h5" \
      > /dev/null
  done
  # The snapshots weighted by their own precision (hsure-infer measure
  # --ensemble-weights precision, raw; added after the clean run of commit c5c0c71),
  # on the test split and the judging set, in reports of their own.
  for set in test judge; do
    test_set $set
    measure "$P/$set-ours-precision.h5" "$data" $split "${ours[@]}" --ensemble-weights precision --no-recalibration
    extra="$OUT/report/s$seed-$set.precision"
    [ -f "$extra/report.json" ] ||
      "$EVAL" --data "$data" --out "$extra" --pred "ours-precision=$P/$set-ours-precision.h5" > /dev/null
  done
  # The judging set: ours (raw, recalibrated, each snapshot alone, the last
  # two) and the U-Net, for the targets (added after the first full runs).
  test_set judge
  measure "$P/judge-ours.h5" "$data" $split "${ours[@]}"
  measure "$P/judge-ours-raw.h5" "$data" $split "${ours[@]}" --no-recalibration
  measure "$P/judge-ours-last2.h5" "$data" $split "${ours[@]}" --snapshots 2 --no-recalibration
  for k in 1 2 3 4; do
    measure "$P/judge-ours-only$k.h5" "$data" $split "${ours[@]}" --snapshots only:$k --no-recalibration
  done
  measure "$P/judge-unet.h5" "$data" $split "${unet[@]}" --snapshots last
  for lever in $LEVERS; do
    # shellcheck disable=SC2046  # the runs are words
    measure "$P/judge-lever-${lever%-*}.h5" "$data" $split $(lever_runs "$R" $lever) --no-recalibration
  done
  report="$OUT/report/s$seed-judge"
  if [ ! -f "$report/report.json" ]; then
    preds=(--pred "ours=$P/judge-ours.h5" --pred "ours-raw=$P/judge-ours-raw.h5" --pred "ours-last2=$P/judge-ours-last2.h5"
           --pred "unet=$P/judge-unet.h5")
    for k in 1 2 3 4; do preds+=(--pred "ours-only$k=$P/judge-ours-only$k.h5"); done
    for lever in $LEVERS; do preds+=(--pred "lever-${lever%-*}=$P/judge-lever-${lever%-*}.h5"); done
    "$EVAL" --data "$data" --out "$report" "${preds[@]}" > /dev/null
  fi
  log "seed $seed done after $(( ($(date +%s) - start_s) / 60 )) min"
done
# One line per invocation: a resumed benchmark reports the sum; beside it,
# the seconds each invocation spent training.
echo $(( $(date +%s) - start_s )) >> "$OUT/report/seconds_per_invocation"
echo "$training_s" >> "$OUT/report/training_seconds_per_invocation"
# HSURE_ACCURACY_EARLIER: the OUT of an earlier run at a smaller budget, set beside this one.
/usr/bin/python3 bench/accuracy_report.py "$OUT" docs/accuracy.md ${HSURE_ACCURACY_EARLIER:+"$HSURE_ACCURACY_EARLIER"}
log "wrote docs/accuracy.md"
