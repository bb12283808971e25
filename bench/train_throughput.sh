#!/usr/bin/env bash
# Training throughput of hsure-train's loop against the Python reference (the
# article's way: PyTorch eager fp32 with ConvTranspose2d), same machine, same
# run, same network and batch; then the validation loss after a fixed number
# of epochs on the demo dataset, ours fp32 and bf16 against the reference.
# Writes the section between the training markers of docs/performance.md.
# Usage: bench/train_throughput.sh [build-dir] [dataset.h5]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
DATA=${2:-out/demo/data/demo.h5}
BENCH="$BUILD/bench/train_bench"
REF="/usr/bin/python3 bench/reference/train_reference.py"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
CORES=$(nproc)
ms() { /usr/bin/python3 -c 'import json,sys; print(json.loads(sys.stdin.read().strip().splitlines()[-1])["ms_per_step"])'; }

{
  echo "<!-- training:begin -->"
  echo "## Training throughput"
  echo
  echo "\`bench/train_throughput.sh\`, $(date -u +%Y-%m-%d), $(lscpu | sed -n 's/^Model name: *//p'), $CORES threads,"
  echo "batch 4, HSU-Net depth 4, one optimiser step (forward, loss, backward, clipping, AdamW, schedule)."
  echo "Baseline: \`bench/reference/train_reference.py\`, PyTorch $(/usr/bin/python3 -c 'import torch; print(torch.__version__)') eager fp32 with ConvTranspose2d."
  echo
  echo "| width, input | baseline ms/step | ours fp32, transposed conv | ours fp32, pixel shuffle | ours bf16, pixel shuffle, channels-last | bf16 speed-up vs baseline |"
  echo "|---|---|---|---|---|---|"
  for spec in "16 128 10" "64 256 2"; do
    set -- $spec
    base=$($REF speed --width "$1" --size "$2" --steps "$3" --threads "$CORES" | ms)
    tr=$("$BENCH" --width "$1" --size "$2" --steps "$3" --precision fp32 --transposed --no-channels-last | ms)
    ps=$("$BENCH" --width "$1" --size "$2" --steps "$3" --precision fp32 | ms)
    bf=$("$BENCH" --width "$1" --size "$2" --steps "$3" --precision bf16 | ms)
    awk -v w="$1" -v s="$2" -v b="$base" -v t="$tr" -v p="$ps" -v f="$bf" 'BEGIN {
      printf "| %s, %sx%s | %.0f | %.0f (%.2fx) | %.0f (%.2fx) | %.0f (%.2fx) | **%.2fx** |\n", w, s, s, b, t, b / t, p, b / p, f, b / f, b / f }'
  done
  if [ -f "$DATA" ]; then
    echo
    echo "Validation loss (alpha MSE + 0.04 NLL) and MSE on \`$DATA\` (high frequency) at the end of the first"
    echo "cosine cycle (epoch 5) of \`configs/cpu-demo.yaml\` (width 16, 128 x 128), seeds 0 and 1:"
    echo
    echo "| run | seed | val loss | val MSE | images/s |"
    echo "|---|---|---|---|---|"
    row='import json,sys; j=json.loads(sys.stdin.read()); print("| %s | %s | %.5f | %.5f | %.1f |" % (sys.argv[1], sys.argv[2], j["val_loss"], j["val_mse"], j["images_per_second"]))'
    for seed in 0 1; do
      $REF fit --data "$DATA" --freq high --width 16 --epochs 5 --seed $seed --threads "$CORES" | tail -1 |
        /usr/bin/python3 -c "$row" "reference, PyTorch eager fp32" $seed
      for p in fp32 bf16; do
        "$BUILD/src/train/hsure-train" --config configs/cpu-demo.yaml --data "$DATA" --freq high --out "$TMP/$p$seed" \
          --set train.epochs=5 --set train.seed=$seed --set precision.cpu=$p --quiet > /dev/null 2>&1
        tail -1 "$TMP/$p$seed/metrics.jsonl" | /usr/bin/python3 -c "$row" "hsure-train $p" $seed
      done
    done
  fi
  echo "<!-- training:end -->"
} > "$TMP/section.md"
/usr/bin/python3 bench/doc_section.py docs/performance.md training "$TMP/section.md"
cat "$TMP/section.md"
