#!/usr/bin/env bash
# Simulator throughput (scenes per minute) at both shipped rig sizes, with 1
# thread and with all cores in the same run, written into docs/performance.md
# between the simulator markers. Usage: bench/simulator_throughput.sh [build-dir]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
EXE="$BUILD/src/data/hsure-data"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
CORES=$(nproc)
row() {  # rig scenes threads
  local start end
  start=$(date +%s.%N)
  "$EXE" --threads "$3" simulate --rig "configs/rigs/$1.yaml" --scenes configs/scenes/demo.yaml \
    --scene-set "count=$2" --out "$TMP/$1-$3.h5" --quiet > /dev/null
  end=$(date +%s.%N)
  awk -v a="$start" -v b="$end" 'BEGIN { print b - a }'
}
{
  echo "<!-- simulator:begin -->"
  echo "## Simulator throughput"
  echo
  echo "\`bench/simulator_throughput.sh\`, $(date -u +%Y-%m-%d), $(lscpu | sed -n 's/^Model name: *//p'), $CORES cores."
  echo "Scenes of \`configs/scenes/demo.yaml\`: HFCF + 21 PSP frames each, labels, TPU, triangulation, HDF5 write."
  echo
  echo "| rig | output | sensor | scenes | threads | s/scene | scenes/min | speed-up vs 1 thread |"
  echo "|---|---|---|---|---|---|---|---|"
  for spec in "cpu-128 128 256 20" "paper 912 3648 2"; do
    set -- $spec
    t1=$(row "$1" "$4" 1)
    tn=$(row "$1" "$4" "$CORES")
    for pair in "1 $t1" "$CORES $tn"; do
      set -- $spec $pair
      awk -v rig="$1" -v o="$2" -v s="$3" -v n="$4" -v th="$5" -v t="$6" -v t1="$t1" 'BEGIN {
        printf "| %s | %s x %s | %s x %s | %s | %s | %.2f | %.1f | %.2f |\n", rig, o, o, s, s, n, th, t / n, 60 * n / t, t1 / t }'
    done
  done
  echo "<!-- simulator:end -->"
} > "$TMP/section.md"
/usr/bin/python3 bench/doc_section.py docs/performance.md simulator "$TMP/section.md"
cat "$TMP/section.md"
