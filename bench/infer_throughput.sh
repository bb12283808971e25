#!/usr/bin/env bash
# The 12-network ensemble (3 frequencies x 4 snapshots) per frame: the
# article's way (PyTorch eager fp32 with ConvTranspose2d, bench/reference),
# our eager fp32 path, the BatchNorm-folded fp32 and bf16 channels-last
# paths (the oneDNN plans one after another and side by side, as
# hsure-infer runs them), and the bf16 convolution roofline of this machine, all in one run
# with random weights (cost does not depend on them); then the snapshots of
# one frequency run one after another against stacked into grouped
# convolutions (bench/reference/grouped_snapshots.py, the same ATen kernels).
# Writes the "ensemble" and "grouping" sections of docs/performance.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
CORES=$(nproc)
for spec in "16 128 1 3" "16 128 4 3" "64 256 1 2" "64 256 4 1"; do
  set -- $spec
  "$BUILD/bench/infer_bench" --width "$1" --size "$2" --frames "$3" --repeats "$4" --threads "$CORES" > "$TMP/ours-$1-$2-$3.json"
  /usr/bin/python3 bench/reference/infer_reference.py --width "$1" --size "$2" --frames "$3" --threads "$CORES" > "$TMP/ref-$1-$2-$3.json"
  if [ "$1-$2-$3" != 64-256-4 ]; then
    /usr/bin/python3 bench/reference/grouped_snapshots.py --width "$1" --size "$2" --frames "$3" --threads "$CORES" \
      --repeats "$4" > "$TMP/grouped-$1-$2-$3.json"
  fi
done
/usr/bin/python3 - "$TMP" "$(lscpu | sed -n 's/^Model name: *//p')" "$CORES" > "$TMP/section.md" <<'PY'
import glob, json, os, sys
tmp, cpu, cores = sys.argv[1:4]
print("<!-- ensemble:begin -->")
print("## Ensemble inference (12 network passes per frame)\n")
print(f"`bench/infer_throughput.sh`, {cpu}, {cores} threads, depth 4, random weights. Baseline: the article's way,")
print("`bench/reference/infer_reference.py` (PyTorch eager fp32, ConvTranspose2d). Roofline: the bf16 FLOP/s of one")
print("large channels-last 3x3 convolution (256 -> 256 channels, 4 x 128 x 128) measured in the same run as a bare oneDNN")
print("primitive (buffers allocated once, weights reordered once); the same convolution through ATen's `conv2d` is in")
print("the second table. One-time setup (folding, oneDNN primitives and weight reorders of the input size) is not in the")
print("per-frame figures; it is in the setup column, for the 12 networks and both ways of running them.\n")
specs = ("16-128-1", "16-128-4", "64-256-1", "64-256-4")
runs = {spec: (json.load(open(os.path.join(tmp, f"ours-{spec}.json"))), json.load(open(os.path.join(tmp, f"ref-{spec}.json"))))
        for spec in specs}
print("| width, input, frames per pass | baseline ms/frame | ours eager fp32 | folded fp32 | folded bf16, ATen | oneDNN plans one after another | side by side | hsure-infer vs baseline | vs our eager fp32 | bf16 setup ms |")
print("|---|---|---|---|---|---|---|---|---|---|")
for spec in specs:
    o, r = runs[spec]
    b = r["ms_per_frame"]
    # hsure-infer's bf16 path: the oneDNN plans where the build has the shared oneDNN (else ATen's), one after
    # another or side by side, whichever its setup finds faster: here the faster (in bold) of the two measurements.
    seq, side = o['folded_bf16_sequential_ms_per_frame'], o['folded_bf16_side_by_side_ms_per_frame']
    cell = lambda v: f"**{v:.0f}**" if v == min(seq, side) else f"{v:.0f}"
    if not o['dnnl_plan']:
        cell = lambda v: "n/a"
    best = o['folded_bf16_ms_per_frame']
    print(f"| {o['width']}, {o['size']}x{o['size']}, {o['frames']} | {b:.0f} | {o['eager_fp32_ms_per_frame']:.0f} | "
          f"{o['folded_fp32_ms_per_frame']:.0f} | {o['folded_bf16_aten_ms_per_frame']:.0f} | {cell(seq)} | {cell(side)} | "
          f"**{b / best:.1f}x** | {o['eager_fp32_ms_per_frame'] / best:.1f}x | "
          f"{o['bf16_setup_and_first_passes_ms'] - (seq + side) * o['frames']:.0f} |")
print("\nThe same runs against the roofline (the best of five measurements spread over the run), achieved by hsure-infer's")
print("path (the faster of the two above): the network's FLOPs (the article's network) over the time, and the FLOPs the")
print("plan executes over the time (fewer: it merges each upsampling into the convolution of its output, see below).")
print("Per pass of one network: side by side (frame time / 12, one network per")
print("core), the plans one after another (each on both cores), the")
print("first network 12 times (its weights warm in the cache), and the sum of its convolutions each timed alone as a bare")
print("primitive on both cores (weights and activations hot; then with the weights cold: each run reads the next of")
print("enough copies of them, over 512 MB, to come from memory). Outputs side by side against one after another:")
print("largest absolute difference.\n")
print("| width, input, frames per pass | GFLOP/frame: network | plan | achieved TFLOP/s | roofline (bare oneDNN) | fraction | executed TFLOP/s | fraction | ATen conv TFLOP/s | ms/pass: side by side | one after another | one network x 12 | convolutions alone | alone, cold weights | side by side vs one after another |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for spec in specs:
    o, _ = runs[spec]
    achieved = o['gflop_per_frame'] / o['folded_bf16_ms_per_frame']
    executed = o['plan_gflop_per_frame'] / o['folded_bf16_ms_per_frame']
    print(f"| {o['width']}, {o['size']}x{o['size']}, {o['frames']} | {o['gflop_per_frame']:.0f} | {o['plan_gflop_per_frame']:.0f} | "
          f"{achieved:.2f} | {o['roofline_bf16_tflops']:.2f} | **{100 * achieved / o['roofline_bf16_tflops']:.0f}%** | "
          f"{executed:.2f} | {100 * executed / o['roofline_bf16_tflops']:.0f}% | "
          f"{o['roofline_aten_bf16_tflops']:.2f} | {o['bf16_side_by_side_ms_per_pass']:.1f} | {o['bf16_sequential_ms_per_pass']:.1f} | "
          f"{o['bf16_one_network_ms_per_pass']:.1f} | {o['bare_layers_ms_per_pass']:.1f} | "
          f"{o['bare_layers_cold_weights_ms_per_pass']:.1f} | {o['side_by_side_max_abs_difference']:.1e} |")
print("<!-- ensemble:end -->")
PY
/usr/bin/python3 - "$TMP" "$CORES" > "$TMP/grouping.md" <<'PY'
import json, os, sys
tmp, cores = sys.argv[1:3]
print("<!-- grouping:begin -->")
print("## Snapshots together: grouped convolutions against one network after another\n")
print(f"`bench/infer_throughput.sh` (`bench/reference/grouped_snapshots.py`), {cores} threads: the 4 snapshots of one")
print("frequency as 4 folded bf16 channels-last networks in turn, against one network whose convolutions stack the")
print("4 snapshots' weights (first convolution: 4 x width outputs from the shared input; later ones groups = 4;")
print("the skip concatenation interleaved per snapshot). Same ATen/oneDNN kernels as LibTorch; random weights.\n")
print("| width, input, frames per pass | one after another ms/frame | grouped ms/frame | grouped / separate | max relative output difference |")
print("|---|---|---|---|---|")
for spec in ("16-128-1", "16-128-4", "64-256-1"):
    g = json.load(open(os.path.join(tmp, f"grouped-{spec}.json")))
    print(f"| {g['width']}, {g['size']}x{g['size']}, {g['frames']} | {g['separate_ms_per_frame']:.1f} | "
          f"{g['grouped_ms_per_frame']:.1f} | {g['grouped_ms_per_frame'] / g['separate_ms_per_frame']:.2f} | "
          f"{g['max_relative_difference']:.1e} |")
print("<!-- grouping:end -->")
PY
/usr/bin/python3 bench/doc_section.py docs/performance.md grouping "$TMP/grouping.md"
cat "$TMP/grouping.md"
/usr/bin/python3 bench/doc_section.py docs/performance.md ensemble "$TMP/section.md"
# The raw measurements, for whoever wants other columns.
mkdir -p "$BUILD/bench/results"
cp "$TMP"/*.json "$BUILD/bench/results/"
cat "$TMP/section.md"
