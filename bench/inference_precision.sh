#!/usr/bin/env bash
# Inference paths on the demo test split, same machine, same run, same weights
# and frames: the training networks in eval mode (eager fp32, the reference),
# the BatchNorm-folded inference networks in fp32 and in bf16; network time
# per frame and the accuracy change against the reference. Needs the demo's
# runs (scripts/demo.sh). Writes the inference section of docs/performance.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
OUT=${2:-out/demo}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
runs=(--run "$OUT/runs/hsunet-high" --run "$OUT/runs/hsunet-mid" --run "$OUT/runs/hsunet-low")
for spec in "eager --eager --precision fp32" "fp32 --precision fp32" "bf16 --precision bf16"; do
  set -- $spec
  name=$1
  shift
  "$BUILD/src/infer/hsure-infer" measure "${runs[@]}" --data "$OUT/data/demo.h5" --out "$TMP/$name.h5" \
    --no-recalibration "$@" > /dev/null 2>&1
done
"$BUILD/src/eval/hsure-eval" --data "$OUT/data/demo.h5" --pred "eager=$TMP/eager.h5" --pred "fp32=$TMP/fp32.h5" \
  --pred "bf16=$TMP/bf16.h5" --out "$TMP/report" > /dev/null
/usr/bin/python3 - "$TMP" "$(lscpu | sed -n 's/^Model name: *//p')" > "$TMP/section.md" <<'PY'
import json, sys, h5py, numpy as np
tmp, cpu = sys.argv[1], sys.argv[2]
r = {m["name"]: m for m in json.load(open(f"{tmp}/report/report.json"))["methods"]}
ref = h5py.File(f"{tmp}/eager.h5", "r")
print("<!-- inference:begin -->")
print("## Inference paths\n")
print(f"`bench/inference_precision.sh`, {cpu}: the demo's three HSU-Nets (width 16, 4 snapshots each, 12 passes")
print("per frame) on its 10 test frames of 128 x 128, batch 4. Reference: the training networks in eval mode, fp32.\n")
print("| path | network ms/frame | speed-up | wrapped MAE high change (rad) | order-error rate change (pp) | median relative change of s_phi high |")
print("|---|---|---|---|---|---|")
base = r["eager"]
for name, label in (("eager", "eager fp32 (reference)"), ("fp32", "folded fp32"), ("bf16", "folded bf16 (oneDNN plan where built)")):
    m = r[name]
    p = h5py.File(f"{tmp}/{name}.h5", "r")
    a, b = np.sqrt(ref["s2_phi"][:, 0]), np.sqrt(p["s2_phi"][:, 0])
    rel = np.nanmedian(np.abs(b - a) / a)
    dw = m["frequencies"][0]["wrapped_phase_mae_rad"] - base["frequencies"][0]["wrapped_phase_mae_rad"]
    do = 100 * (m["fringe_order_error_rate"] - base["fringe_order_error_rate"])
    print(f"| {label} | {m['network_ms_per_frame']:.1f} | {base['network_ms_per_frame'] / m['network_ms_per_frame']:.2f}x "
          f"| {dw:+.5f} | {do:+.3f} | {100 * rel:.2f}% |")
print("<!-- inference:end -->")
PY
/usr/bin/python3 bench/doc_section.py docs/performance.md inference "$TMP/section.md"
cat "$TMP/section.md"
