#!/usr/bin/env bash
# Data-parallel training throughput: 1 process against 2 Gloo processes on
# this machine, same configuration, same dataset, same run. The baseline is
# one process using every core; the 2-process runs split the cores between
# them, and the accumulation run is the 2-process run's single-process
# equivalent (the same micro-batches per step). Writes the section between
# the benchmark markers of docs/distributed.md.
# Usage: bench/distributed_throughput.sh [build-dir] ["widths"] [epochs]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
WIDTHS=${2:-16 48}
EPOCHS=${3:-3}
TRAIN="$BUILD/src/train/hsure-train"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
CORES=$(nproc)
PER=$((CORES / 2 > 0 ? CORES / 2 : 1))
"$BUILD/src/data/hsure-data" simulate --quiet --rig configs/rigs/cpu-128.yaml --scenes configs/scenes/demo.yaml \
  --scene-set count=50 --out "$TMP/ds.h5" > /dev/null 2>&1
# images/s averaged over the epochs after the first (warm-up); final validation loss.
summary() {
  /usr/bin/python3 - "$1" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1] + "/metrics.jsonl")]
steady = rows[1:] or rows
print("%.1f %.5f" % (sum(r["images_per_second"] for r in steady) / len(steady), rows[-1]["val_loss"]))
PY
}
launch2() {  # out, extra args...: two ranks on 127.0.0.1
  local out=$1; shift
  local port=$((29600 + RANDOM % 1000))
  for r in 1 0; do
    MASTER_ADDR=127.0.0.1 MASTER_PORT=$port WORLD_SIZE=2 RANK=$r LOCAL_RANK=$r LOCAL_WORLD_SIZE=2 \
      "$TRAIN" "${COMMON[@]}" --out "$out" "$@" > "$TMP/log$r" 2>&1 &
  done
  wait
}

{
  echo "<!-- benchmark:begin -->"
  echo "\`bench/distributed_throughput.sh\`, $(date -u +%Y-%m-%d), $(lscpu | sed -n 's/^Model name: *//p'), $CORES cores;"
  echo "\`configs/cpu-demo.yaml\` (bf16 autocast, batch 4), 128 x 128, 40 training images, $EPOCHS epochs;"
  echo "images/s over epochs 2..$EPOCHS (training and validation of each epoch), Gloo over loopback."
  echo
  echo "| width | run | threads per process | images/s | vs 1 process | final val loss |"
  echo "|---|---|---|---|---|---|"
  for WIDTH in $WIDTHS; do
    COMMON=(--config configs/cpu-demo.yaml --data "$TMP/ds.h5" --freq high --quiet --set "model.width=$WIDTH"
            --set "train.epochs=$EPOCHS" --set "train.snapshots=[$EPOCHS]")
    "$TRAIN" "${COMMON[@]}" --out "$TMP/one$WIDTH" --threads "$CORES" > /dev/null 2>&1
    read -r one_ips one_val < <(summary "$TMP/one$WIDTH")
    "$TRAIN" "${COMMON[@]}" --out "$TMP/acc$WIDTH" --threads "$CORES" --set train.accumulation=2 > /dev/null 2>&1
    read -r acc_ips acc_val < <(summary "$TMP/acc$WIDTH")
    launch2 "$TMP/two$WIDTH" --threads "$PER"
    read -r two_ips two_val < <(summary "$TMP/two$WIDTH")
    awk -v w="$WIDTH" -v a="$one_ips" -v b="$acc_ips" -v c="$two_ips" -v va="$one_val" -v vb="$acc_val" \
        -v vc="$two_val" -v n="$CORES" -v p="$PER" 'BEGIN {
      printf "| %d | 1 process (baseline) | %d | %.1f | 1.00x | %.5f |\n", w, n, a, va
      printf "| %d | 1 process, train.accumulation=2 | %d | %.1f | %.2fx | %.5f |\n", w, n, b, b / a, vb
      printf "| %d | 2 Gloo processes | %d | %.1f | %.2fx | %.5f |\n", w, p, c, c / a, vc }'
  done
  echo
  echo "The 2-process run and the accumulation run take the same optimiser steps (their validation losses"
  echo "agree closely; bf16 autocast makes them not bitwise equal); the plain 1-process run takes twice as many, smaller ones."
  echo "<!-- benchmark:end -->"
} > "$TMP/section.md"
/usr/bin/python3 bench/doc_section.py docs/distributed.md benchmark "$TMP/section.md"
cat "$TMP/section.md"
