#!/usr/bin/env bash
# Equal validation loss at the faster step: hsure-train built from an
# earlier commit (a build folder, $1 or HSURE_PREVIOUS_BUILD) and from this
# one train the demo's recipe (configs/cpu-accuracy.yaml, high frequency,
# the whole schedule) on the demo dataset with seeds 0, 1 and 2, one run at
# a time; per run the validation loss and MSE at the first snapshot and at
# the end, and the training images per second. Writes the section
# training-equivalence of docs/performance.md; keeps the runs under
# <build>/bench/results/train_equivalence/. About 15 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
PREVIOUS=${1:-${HSURE_PREVIOUS_BUILD:?usage: bench/train_equivalence.sh PREVIOUS_BUILD [BUILD]}}
BUILD=${2:-build}
DATA=out/demo/data/demo.h5
TMP="$BUILD/bench/results/train_equivalence"
mkdir -p "$TMP"
cmake --build "$BUILD" --target hsure-train hsure-data > /dev/null
[ -f "$DATA" ] || "$BUILD/src/data/hsure-data" simulate --rig configs/rigs/cpu-128.yaml \
  --scenes configs/scenes/demo.yaml --out "$DATA" > /dev/null
for seed in 0 1 2; do
  for which in previous current; do
    bin="$BUILD/src/train/hsure-train"
    [ "$which" = current ] || bin="$PREVIOUS/src/train/hsure-train"
    rm -rf "$TMP/$which-$seed"
    "$bin" --config configs/cpu-accuracy.yaml --data "$DATA" --freq high --out "$TMP/$which-$seed" \
      --set train.seed=$seed --quiet > /dev/null 2>&1
  done
done
# shellcheck source=bench/cpu_id.sh
. bench/cpu_id.sh
/usr/bin/python3 - "$TMP" "$MODEL" "$FLAGS" "$(nproc)" "$(date +%F)" "$(build_commit "$PREVIOUS/src/train/hsure-train")" \
  "$(build_commit "$BUILD/src/train/hsure-train")" > "$TMP/section.md" <<'PY'
import json, os, statistics, sys
tmp, model, flags, cores, day, prev, cur = sys.argv[1:8]
def run(which, seed):
    rows = [json.loads(l) for l in open(os.path.join(tmp, f"{which}-{seed}", "metrics.jsonl"))]
    rows = [r for r in rows if "val_loss" in r]
    snapshot = json.load(open(os.path.join(tmp, f"{which}-{seed}", "run.json")))["snapshots"][0]
    first = int(snapshot.rsplit("_", 1)[1].split(".")[0])  # snapshots/epoch_0032.pt
    at = {r["epoch"]: r for r in rows}
    return at[first], rows[-1], statistics.median(r["images_per_second"] for r in rows)
print("<!-- training-equivalence:begin -->")
print("## Training: the same validation loss at the faster step\n")
print(f"`bench/train_equivalence.sh`, {day}, {model}, {cores} threads; ISA flags: {flags.strip()}. "
      f"`hsure-train` of commit {prev} (before) and of commit {cur} (after), `configs/cpu-accuracy.yaml` "
      "(width 16, 128 x 128, 44 epochs, `precision.cpu: auto`, so bf16 here), high frequency, the demo dataset, "
      "one run at a time. Validation loss (alpha MSE + beta NLL) and MSE at the first snapshot's epoch and at the "
      "last; images per second, the median over epochs.\n")
print("| seed | first snapshot: loss before | after | MSE before | after | last epoch: loss before | after | MSE before | after | images/s before | after | speed-up |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
diffs, spread_prev, speed = [], [], []
for seed in (0, 1, 2):
    (pf, pl, pi), (cf, cl, ci) = run("previous", seed), run("current", seed)
    diffs.append((cl["val_loss"] - pl["val_loss"], cl["val_mse"] - pl["val_mse"]))
    spread_prev.append((pl["val_loss"], pl["val_mse"]))
    speed.append(ci / pi)
    print(f"| {seed} | {pf['val_loss']:.5f} | {cf['val_loss']:.5f} | {pf['val_mse']:.5f} | {cf['val_mse']:.5f} | "
          f"{pl['val_loss']:.5f} | {cl['val_loss']:.5f} | {pl['val_mse']:.5f} | {cl['val_mse']:.5f} | "
          f"{pi:.1f} | {ci:.1f} | **{ci / pi:.2f}x** |")
spread = [max(x[k] for x in spread_prev) - min(x[k] for x in spread_prev) for k in (0, 1)]
print(f"\nLast epoch, after - before: validation loss {', '.join(f'{d[0]:+.5f}' for d in diffs)} "
      f"(the spread over the seeds before: {spread[0]:.5f}), validation MSE {', '.join(f'{d[1]:+.5f}' for d in diffs)} "
      f"(spread {spread[1]:.5f}). Training images per second after / before: {min(speed):.2f}-{max(speed):.2f}x "
      "(whole epochs: steps, validation, records).")
print("<!-- training-equivalence:end -->")
PY
/usr/bin/python3 bench/doc_section.py docs/performance.md training-equivalence "$TMP/section.md"
cat "$TMP/section.md"
