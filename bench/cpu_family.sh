#!/usr/bin/env bash
# One CPU family's figures, each a ratio of two measurements in this run:
# the one-time start-up of the 12-network ensemble (3 frequencies x 4
# width-64 snapshots at 256 x 256) before and after this change, per-frame
# network time against the skilled PyTorch path and the bf16 roofline, and
# training steps against the previous build and the skilled PyTorch path.
# "Before" is the same code built without jemalloc (HSURE_JEMALLOC=OFF, in
# build-glibc/) and run with glibc's default malloc, and the previous
# start-up (infer_bench --startup old); the Python paths run with glibc's
# malloc as installed and with the executables' jemalloc settings preloaded
# (a skilled user may do that too). Writes the section cpu-<family> of
# docs/performance.md (one per CPU family) and keeps the JSON under
# <build>/bench/results/cpu_family/. HSURE_PREVIOUS_BUILD, a build folder of
# an earlier commit (its train_bench built), adds that commit's training
# steps and profile beside them: what the changes since then bought.
# About 15 minutes on 2 cores; run it alone.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
BEFORE=${HSURE_BEFORE_BUILD:-build-glibc}
PREVIOUS=${HSURE_PREVIOUS_BUILD:-}
# The raw measurements stay there; HSURE_REPORT_ONLY=1 rewrites the section from them.
TMP="$BUILD/bench/results/cpu_family"
mkdir -p "$TMP"
CORES=$(nproc)
GLIBC_DEFAULTS=(env GLIBC_TUNABLES=glibc.malloc.check=0)  # any malloc tunable: configure_allocator steps aside
JEMALLOC=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
PY_JEMALLOC=(env "LD_PRELOAD=$JEMALLOC" "MALLOC_CONF=thp:always,metadata_thp:auto,dirty_decay_ms:-1,muzzy_decay_ms:-1")
PY=/usr/bin/python3
# shellcheck source=bench/cpu_id.sh
. bench/cpu_id.sh

[ "${HSURE_REPORT_ONLY:-0}" = 1 ] || {
[ -f "$BEFORE/build.ninja" ] ||
  cmake -S . -B "$BEFORE" -G Ninja -DCMAKE_BUILD_TYPE=Release -DHSURE_JEMALLOC=OFF > /dev/null
cmake --build "$BEFORE" --target infer_bench train_bench > /dev/null
cmake --build "$BUILD" --target infer_bench train_bench > /dev/null
for f in 4 1; do
  "${GLIBC_DEFAULTS[@]}" "$BEFORE/bench/infer_bench" --startup old --width 64 --size 256 --frames $f --threads "$CORES" \
    > "$TMP/startup-before-$f.json"
  # Three times: first touches of memory new to a virtual machine cost more
  # than of memory it had before, which moves these figures by up to 2x.
  for r in 1 2 3; do
    "$BUILD/bench/infer_bench" --startup new --width 64 --size 256 --frames $f --threads "$CORES" \
      > "$TMP/startup-after-$f-$r.json"
  done
  $PY bench/reference/infer_reference.py --width 64 --size 256 --frames $f --threads "$CORES" --skilled \
    > "$TMP/skilled-glibc-$f.json"
  "${PY_JEMALLOC[@]}" $PY bench/reference/infer_reference.py --width 64 --size 256 --frames $f --threads "$CORES" \
    --skilled > "$TMP/skilled-jemalloc-$f.json"
done
# The roofline and our plan's per-frame time in one process (bench/infer_throughput.sh has the full table).
"$BUILD/bench/infer_bench" --plans-only --with-aten --width 64 --size 256 --frames 4 --repeats 1 --threads "$CORES" \
  > "$TMP/plans.json"
[ -z "$PREVIOUS" ] || build_commit "$PREVIOUS/bench/train_bench" > "$TMP/previous-commit.txt"
for spec in "16 128 20" "32 256 6"; do
  set -- $spec
  "${GLIBC_DEFAULTS[@]}" "$BEFORE/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" \
    > "$TMP/train-before-$1.json"
  "$BUILD/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" > "$TMP/train-after-$1.json"
  rm -f "$TMP/train-previous-$1.json" "$TMP/profile-previous-$1.json"
  [ -z "$PREVIOUS" ] || "$PREVIOUS/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" \
    > "$TMP/train-previous-$1.json"
  $PY bench/reference/train_reference.py speed --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" --skilled \
    > "$TMP/train-skilled-glibc-$1.json"
  "${PY_JEMALLOC[@]}" $PY bench/reference/train_reference.py speed --width $1 --size $2 --batch 4 --steps $3 \
    --threads "$CORES" --skilled > "$TMP/train-skilled-jemalloc-$1.json"
  # Where the time goes, in separate runs (the profiler costs time itself).
  "${GLIBC_DEFAULTS[@]}" "$BEFORE/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" \
    --profile > "$TMP/profile-before-$1.json"
  "$BUILD/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" --profile \
    > "$TMP/profile-after-$1.json"
  [ -z "$PREVIOUS" ] || "$PREVIOUS/bench/train_bench" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" \
    --profile > "$TMP/profile-previous-$1.json"
done
}
$PY - "$TMP" "$MODEL" "$FLAGS" "$CORES" "$SLUG" "$(date +%F)" > "$TMP/section.md" <<'PY'
import json, os, sys
tmp, model, flags, cores, slug, day = sys.argv[1:7]
j = lambda name: json.load(open(os.path.join(tmp, name + ".json")))
print(f"<!-- cpu-{slug}:begin -->")
print(f"## {model}\n")
print(f"`bench/cpu_family.sh`, {day}, {model}, {cores} threads; ISA flags: {flags.strip() or 'none of avx2/avx512/amx'}. "
      f"Allocator of our executables: {j('startup-after-4-1')['allocator']}; before: glibc malloc, its defaults.\n")
print("**Start-up of 12 width-64 networks at 256 x 256** (random weights saved as snapshots; seconds). Before: "
      "folding one network after another, then two ensemble passes each way to choose the lanes, glibc's malloc. "
      "After: folding two at a time, oneDNN primitives, reordered weights and buffers prepared without a pass, "
      "jemalloc with huge pages.\n")
print("| frames per pass | | load 12 snapshots | fold | prepare | setup (fold + prepare) | first pass | first result after | per frame after that (ms) |")
print("|---|---|---|---|---|---|---|---|---|")
keys = ("load_s", "fold_s", "prepare_s", "setup_s", "first_pass_s", "first_result_after_s", "steady_ms_per_frame")
for f in ("4", "1"):
    b = j(f"startup-before-{f}")
    after = [j(f"startup-after-{f}-{r}") for r in (1, 2, 3)]
    lo = {k: min(a[k] for a in after) for k in keys}
    hi = {k: max(a[k] for a in after) for k in keys}
    cell = lambda k, bold=False: (lambda t: f"**{t}**" if bold else t)(
        f"{lo[k]:.0f}-{hi[k]:.0f}" if k.startswith("steady") else f"{lo[k]:.2f}-{hi[k]:.2f}")
    print(f"| {f} | before | {b['load_s']:.2f} | {b['fold_s']:.2f} | {b['prepare_s']:.2f} | **{b['setup_s']:.2f}** | "
          f"{b['first_pass_s']:.2f} | {b['first_result_after_s']:.2f} | {b['steady_ms_per_frame']:.0f} |")
    print(f"| {f} | after (3 runs) | {cell('load_s')} | {cell('fold_s')} | {cell('prepare_s')} | {cell('setup_s', True)} | "
          f"{cell('first_pass_s')} | {cell('first_result_after_s')} | {cell('steady_ms_per_frame')} |")
    print(f"| {f} | before / after (worst run) | {b['load_s'] / hi['load_s']:.1f}x | {b['fold_s'] / hi['fold_s']:.1f}x | "
          f"{b['prepare_s'] / hi['prepare_s']:.1f}x | **{b['setup_s'] / hi['setup_s']:.1f}x** | | "
          f"{b['first_result_after_s'] / hi['first_result_after_s']:.1f}x | |")
print("\n**Per frame, 12 networks (ms)**, against the skilled PyTorch path (BatchNorm folded, pixel shuffle, bf16 "
      "weights, channels-last; `bench/reference/infer_reference.py --skilled`), with glibc's malloc and with "
      "jemalloc preloaded:\n")
print("| frames per pass | skilled PyTorch, glibc | skilled PyTorch, jemalloc | hsure (oneDNN plans) | vs the better skilled | skilled first result after (s) |")
print("|---|---|---|---|---|---|")
for f in ("4", "1"):
    g, je = j(f"skilled-glibc-{f}"), j(f"skilled-jemalloc-{f}")
    ours = min(j(f"startup-after-{f}-{r}")["steady_ms_per_frame"] for r in (1, 2, 3))
    best = min(g["ms_per_frame"], je["ms_per_frame"])
    print(f"| {f} | {g['ms_per_frame']:.0f} | {je['ms_per_frame']:.0f} | {ours:.0f} | "
          f"**{best / ours:.2f}x** | {min(g['first_result_after_s'], je['first_result_after_s']):.1f} |")
p = j("plans")
skilled_tflops = p["gflop_per_frame"] / min(j("skilled-glibc-4")["ms_per_frame"], j("skilled-jemalloc-4")["ms_per_frame"])
peak = p.get("dot_peak_bf16_tflops", 0.0)
if p.get("folded_bf16_aten_ms_per_frame") is not None:
    print(f"\nThe same folded networks on ATen's bf16 convolutions (channels-last), in the process of the roofline "
          f"below, four frames per pass: {p['folded_bf16_aten_ms_per_frame']:.0f} ms per frame against the plans' "
          f"{p['folded_bf16_ms_per_frame']:.0f}: the plans are **{p['folded_bf16_aten_ms_per_frame'] / p['folded_bf16_ms_per_frame']:.2f}x** "
          f"faster, and `--precision auto` runs them on this CPU.")
print(f"\nRoofline (one large bf16 3x3 convolution as a bare oneDNN primitive, this run): "
      f"{p['roofline_bf16_tflops']:.3f} TFLOP/s. Four frames per pass, the network's FLOPs over the time: hsure "
      f"{p['achieved_bf16_tflops']:.3f} TFLOP/s (**{100 * p['achieved_bf16_tflops'] / p['roofline_bf16_tflops']:.0f}%**, "
      f"{p['folded_bf16_ms_per_frame']:.0f} ms per frame in that process), the skilled path "
      f"{skilled_tflops:.3f} TFLOP/s ({100 * skilled_tflops / p['roofline_bf16_tflops']:.0f}%).\n")
if peak > 0:
    print(f"The bf16 dot-product peak of these {cores} threads (24 register chains of AVX-512-BF16 dot products, "
          f"`bench/conv_probe.h`, same process): **{peak:.3f} TFLOP/s**; against it the large convolution reaches "
          f"{100 * p['roofline_bf16_tflops'] / peak:.0f}%, hsure's plan {100 * p['plan_executed_bf16_tflops'] / peak:.0f}% "
          f"(the FLOPs it executes, {p['plan_gflop_per_frame']:.0f} GFLOP per frame; "
          f"{100 * p['achieved_bf16_tflops'] / peak:.0f}% counting the article network's "
          f"{p['gflop_per_frame']:.0f}), the skilled path {100 * skilled_tflops / peak:.0f}%: no kernel can run more "
          f"than {peak / skilled_tflops:.2f}x the skilled path's FLOP rate here.\n")
have_previous = os.path.exists(os.path.join(tmp, "train-previous-16.json"))
previous = open(os.path.join(tmp, "previous-commit.txt")).read().strip() if have_previous else ""
print("**Training step** (batch 4, bf16, channels-last, pixel shuffle; ms; minor page faults per step)"
      + (f"; *commit {previous}*: the same step built from that earlier commit, with jemalloc" if have_previous else "")
      + ":\n")
print("| width, input | skilled PyTorch, glibc | skilled PyTorch, jemalloc | hsure before (glibc) | faults/step |"
      + (f" commit {previous} |" if have_previous else "") + " hsure after | faults/step | after vs before |"
      + (f" after vs {previous} |" if have_previous else "") + " vs the better skilled |")
print("|---" * (9 + 2 * have_previous) + "|")
best_skilled = lambda w: min(j(f"train-skilled-glibc-{w}")["ms_per_step"], j(f"train-skilled-jemalloc-{w}")["ms_per_step"])
for w, s in (("16", 128), ("32", 256)):
    g, je = j(f"train-skilled-glibc-{w}"), j(f"train-skilled-jemalloc-{w}")
    b, a = j(f"train-before-{w}"), j(f"train-after-{w}")
    best = best_skilled(w)
    pv = j(f"train-previous-{w}")["ms_per_step"] if have_previous else None
    print(f"| {w}, {s}x{s} | {g['ms_per_step']:.0f} | {je['ms_per_step']:.0f} | {b['ms_per_step']:.0f} | "
          f"{b['page_faults_per_step']:.0f} | " + (f"{pv:.0f} | " if have_previous else "")
          + f"{a['ms_per_step']:.0f} | {a['page_faults_per_step']:.0f} | "
          f"**{b['ms_per_step'] / a['ms_per_step']:.2f}x** | "
          + (f"**{pv / a['ms_per_step']:.2f}x** | " if have_previous else "") + f"{best / a['ms_per_step']:.2f}x |")
if peak > 0:
    bound = {w: j(f"train-after-{w}")["conv_gflop_per_step"] / peak for w in ("16", "32")}
    twice = {w: best_skilled(w) / 2 for w in ("16", "32")}
    print(f"\nThe roofline of a step: its convolutions alone (the forward pass's FLOPs and twice them for the "
          f"gradients of inputs and weights) at the bf16 dot-product peak above take width 16 at 128 x 128, "
          f"{j('train-after-16')['conv_gflop_per_step']:.1f} GFLOP: **{bound['16']:.0f} ms**, where twice the better "
          f"skilled path's speed is {twice['16']:.0f} ms; width 32 at 256 x 256, "
          f"{j('train-after-32')['conv_gflop_per_step']:.1f} GFLOP: **{bound['32']:.0f} ms**, where twice the better "
          f"skilled path's speed is {twice['32']:.0f} ms.")
print("\n**Where a training step's time goes** (`train_bench --profile`: LibTorch's profiler, each operator's own "
      "time grouped by the trainer's scopes; ms per step, the profiler's cost included; the page faults fall inside "
      "the operators that first touch new memory):\n")
kinds = ("before", "previous", "after") if have_previous else ("before", "after")
label = {"before": "before", "previous": f"commit {previous}", "after": "after"}
rows = sorted({k for w in ("16", "32") for t in kinds for k in j(f"profile-{t}-{w}")["profile_ms_per_step"]})
print("| part of the step | " + " | ".join(f"{w} {label[t]}" for w in ("16, 128x128", "32, 256x256") for t in kinds) + " |")
print("|---" * (1 + 2 * len(kinds)) + "|")
for k in rows:
    cells = [j(f"profile-{t}-{w}")["profile_ms_per_step"].get(k, 0.0) for w in ("16", "32") for t in kinds]
    print(f"| {k} | " + " | ".join(f"{c:.1f}" for c in cells) + " |")
tot = [sum(j(f"profile-{t}-{w}")["profile_ms_per_step"].values()) for w in ("16", "32") for t in kinds]
print("| total | " + " | ".join(f"**{c:.1f}**" for c in tot) + " |")
print("\nThe costliest operators of the width-16 step after (ms per step, the profiler's cost included):\n")
print("| scope and operator | ms |")
print("|---|---|")
for name, ms in j("profile-after-16").get("profile_operators_ms_per_step", [])[:12]:
    print(f"| {name} | {ms:.2f} |")
print(f"<!-- cpu-{slug}:end -->")
PY
$PY bench/doc_section.py docs/performance.md "cpu-$SLUG" "$TMP/section.md"
cat "$TMP/section.md"
