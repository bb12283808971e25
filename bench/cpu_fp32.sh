#!/usr/bin/env bash
# The figures of a CPU without native bf16 (AVX2 or AVX-512 without
# AVX-512-BF16), where hsure-train's and hsure-infer's `auto` precision is
# fp32; each a ratio of two measurements in this run:
# - why fp32: a training step and the ensemble's inference in bf16 (which
#   such a CPU emulates) against fp32, ours;
# - the ensemble of 12 width-64 networks at 256 x 256 per frame (four
#   frames per pass and one): the article's eager fp32, the skilled PyTorch
#   path in fp32 (BatchNorm folded, pixel shuffle, channels-last) with
#   glibc's malloc and with our jemalloc settings preloaded, the folded
#   networks on ATen, and ours (the float32 oneDNN plans); the fp32
#   roofline (the fastest large fp32 convolution);
# - start-up of those 12 networks (load, fold, first result);
# - training steps (width 16 at 128 x 128, width 32 at 256 x 256, batch 4)
#   against the skilled PyTorch path in fp32, and where our step's time goes.
# Writes the section cpu-<model>-<isa> of docs/performance.md and keeps the
# JSON under <build>/bench/results/cpu_fp32/. Run it alone (about 25
# minutes on 2 AVX2 cores); HSURE_REPORT_ONLY=1 rewrites the section from the
# JSON, HSURE_RESUME=1 keeps the measurements already there.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
TMP="$BUILD/bench/results/cpu_fp32"
mkdir -p "$TMP"
CORES=$(nproc)
JEMALLOC=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
PY_JEMALLOC=(env "LD_PRELOAD=$JEMALLOC" "MALLOC_CONF=thp:always,metadata_thp:auto,dirty_decay_ms:-1,muzzy_decay_ms:-1")
PY=/usr/bin/python3
IB="$BUILD/bench/infer_bench"
TB="$BUILD/bench/train_bench"

# One measurement into NAME.json; with HSURE_RESUME=1 one already there (and
# complete) is kept, so that an interrupted run goes on where it stopped.
measure() {
  local name=$1
  shift
  if [ "${HSURE_RESUME:-0}" = 1 ] && [ -s "$TMP/$name.json" ]; then return; fi
  "$@" > "$TMP/$name.json.partial"
  mv "$TMP/$name.json.partial" "$TMP/$name.json"
}

[ "${HSURE_REPORT_ONLY:-0}" = 1 ] || {
cmake --build "$BUILD" --target infer_bench train_bench > /dev/null
# Why fp32 here: the same work in both precisions.
for p in fp32 bf16; do
  measure train-ours-$p-16 "$TB" --width 16 --size 128 --batch 4 --steps 10 --threads "$CORES" --precision $p
  measure infer-ours-$p-16 "$IB" --startup new --width 16 --size 128 --frames 4 --threads "$CORES" --precision $p
done
# fp32 passes of the 12 width-64 networks take about a minute for four
# frames on 2 AVX2 cores: one process per path, the best of two passes.
for f in 4 1; do
  measure startup-$f "$IB" --startup new --width 64 --size 256 --frames $f --threads "$CORES" --precision fp32
  measure skilled-glibc-$f $PY bench/reference/infer_reference.py --width 64 --size 256 --frames $f \
    --threads "$CORES" --skilled --dtype fp32
  measure skilled-jemalloc-$f "${PY_JEMALLOC[@]}" $PY bench/reference/infer_reference.py --width 64 --size 256 \
    --frames $f --threads "$CORES" --skilled --dtype fp32
done
# The start-up in two more fresh processes: this virtual machine's first
# touches of fresh memory vary several times from one process to the next.
for r in 2 3; do
  measure startup-1-$r "$IB" --startup new --width 64 --size 256 --frames 1 --threads "$CORES" --precision fp32
done
# Eager, ATen, the plans and the roofline in one process, two interleaved
# rounds (the best of each kept: the speed of this VM drifts).
measure paths "$IB" --precision fp32 --width 64 --size 256 --frames 4 --repeats 1 --rounds 2 --threads "$CORES"
# Training twice, ours and the skilled path alternating: this virtual
# machine has slow phases of minutes (up to 1.4x); the best of each is kept.
for round in "" -2; do
for spec in "16 128 20" "32 256 6"; do
  set -- $spec
  measure train-$1$round "$TB" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" --precision fp32
  measure train-skilled-glibc-$1$round $PY bench/reference/train_reference.py speed --width $1 --size $2 --batch 4 \
    --steps $3 --threads "$CORES" --skilled --dtype fp32
  measure train-skilled-jemalloc-$1$round "${PY_JEMALLOC[@]}" $PY bench/reference/train_reference.py speed --width $1 \
    --size $2 --batch 4 --steps $3 --threads "$CORES" --skilled --dtype fp32
  [ -n "$round" ] ||
    measure profile-$1 "$TB" --width $1 --size $2 --batch 4 --steps $3 --threads "$CORES" --precision fp32 --profile
done
done
}
. bench/cpu_id.sh
ISA=$(echo "$FLAGS" | grep -qw avx512f && echo avx512 || echo avx2)
SLUG=$SLUG-$ISA
$PY - "$TMP" "$MODEL" "$FLAGS" "$CORES" "$SLUG" "$(date +%F)" > "$TMP/section.md" <<'PY'
import json, os, sys
tmp, model, flags, cores, slug, day = sys.argv[1:7]
j = lambda name: json.load(open(os.path.join(tmp, name + ".json")))
print(f"<!-- cpu-{slug}:begin -->")
print(f"## {model}, {'AVX-512 without AVX-512-BF16' if 'avx512f' in flags else 'AVX2 only'}\n")
print(f"`bench/cpu_fp32.sh`, {day}, {model}, {cores} threads; ISA flags: {flags.strip() or 'none of avx2/avx512/amx'}. "
      f"No native bf16: `--precision auto` and `precision.cpu: auto` choose fp32 here. "
      f"Allocator of our executables: {j('startup-4')['allocator']}.\n")
print("**Why fp32 on this CPU** (ours, width 16 at 128 x 128, batch 4; bf16 is emulated here):\n")
print("| work | fp32 | bf16 | bf16 / fp32 |")
print("|---|---|---|---|")
t32, t16 = j("train-ours-fp32-16"), j("train-ours-bf16-16")
print(f"| training step (ms) | {t32['ms_per_step']:.0f} | {t16['ms_per_step']:.0f} | "
      f"**{t16['ms_per_step'] / t32['ms_per_step']:.2f}x** |")
i32, i16 = j("infer-ours-fp32-16"), j("infer-ours-bf16-16")
print(f"| 12 networks, ms per frame | {i32['steady_ms_per_frame']:.1f} | {i16['steady_ms_per_frame']:.1f} | "
      f"**{i16['steady_ms_per_frame'] / i32['steady_ms_per_frame']:.2f}x** |")
p = j("paths")
fmt = p["aten_fp32_format"]
other = "channels-last" if fmt == "nchw" else "NCHW"
print(f"\n**Per frame, 12 width-64 networks at 256 x 256 (ms), in one process** (`infer_bench --precision fp32`, "
      f"four frames per pass): the article's eager fp32; the folded networks on ATen in the memory format faster "
      f"on this CPU ({fmt}, hsure's path before the float32 plan) and in the other one ({other}); ours, the float32 "
      f"oneDNN plans (model::DnnlUNet in channel blocks), one network after another with all threads and "
      f"{p['side_by_side_lanes']} side by side (hsure-infer's default, `--lanes 0`):\n")
print(f"| eager fp32 | ATen, {fmt} | ATen, {other} | plan, one after another | plan, side by side | "
      f"ours vs eager | ours vs ATen ({fmt}) |")
print("|---|---|---|---|---|---|---|")
print(f"| {p['eager_fp32_ms_per_frame']:.0f} | {p['aten_fp32_ms_per_frame']:.0f} | "
      f"{p['aten_fp32_other_format_ms_per_frame']:.0f} | {p['plan_fp32_ms_per_frame']:.0f} | "
      f"{p['plan_fp32_side_by_side_ms_per_frame']:.0f} | "
      f"**{p['eager_fp32_ms_per_frame'] / p['hsure_fp32_ms_per_frame']:.2f}x** | "
      f"**{p['aten_fp32_ms_per_frame'] / p['hsure_fp32_ms_per_frame']:.2f}x** |")
print("\n**Against the skilled PyTorch path in fp32** (`bench/reference/infer_reference.py --skilled --dtype fp32`: "
      "BatchNorm folded, pixel shuffle, channels-last), with glibc's malloc and with jemalloc preloaded; ours from "
      "`infer_bench --startup new` (hsure-infer's setup and lanes); one process each (ms per frame):\n")
print("| frames per pass | skilled, glibc | skilled, jemalloc | hsure | lanes | vs the better skilled |")
print("|---|---|---|---|---|---|")
for f in ("4", "1"):
    g, je = j(f"skilled-glibc-{f}"), j(f"skilled-jemalloc-{f}")
    st = j(f"startup-{f}")
    ours = st["steady_ms_per_frame"]
    best = min(g["ms_per_frame"], je["ms_per_frame"])
    print(f"| {f} | {g['ms_per_frame']:.0f} | {je['ms_per_frame']:.0f} | {ours:.0f} | {st['lanes']} | "
          f"**{best / ours:.2f}x** |")
skilled_tflops = p["gflop_per_frame"] / min(j("skilled-glibc-4")["ms_per_frame"], j("skilled-jemalloc-4")["ms_per_frame"])
peak = p["fma_peak_fp32_tflops"]
print(f"\nRoofline: the float32 FMA peak of {cores} threads measured by a register-only loop (12 independent "
      f"chains of {'AVX-512' if 'avx512f' in flags else 'AVX2'} FMAs per thread, `bench/conv_probe.h`): "
      f"**{peak:.3f} TFLOP/s**. The fastest large fp32 3x3 convolution measured in the same process (256 -> 256 "
      f"channels on 4 x 128 x 128, 512 -> 512 on 4 x 32 x 32): {p['roofline_aten_fp32_tflops']:.3f} through ATen in "
      f"either format, {p['roofline_dnnl_blocked_fp32_tflops']:.3f} as a bare oneDNN primitive in its channel "
      f"blocks, {p['roofline_dnnl_nhwc_fp32_tflops']:.3f} on NHWC.\n")
merged = p.get("plan_merged_stages") or []
merged_text = ", ".join("merged" if m else "unmerged" for m in merged) or "all merged"
print(f"Four frames per pass, ours ({p['hsure_path']}): the FLOPs it executes ({p['plan_gflop_per_frame']:.0f} "
      f"GFLOP per frame; decoder stages, the deepest first: {merged_text}, model::DnnlUNet's SubPixelMerge) over its time, "
      f"{p['achieved_executed_fp32_tflops']:.3f} TFLOP/s = "
      f"**{100 * p['achieved_executed_fp32_tflops'] / peak:.0f}% of the FMA peak**; the article network's FLOPs "
      f"({p['gflop_per_frame']:.0f} GFLOP per frame) over the same time, {p['achieved_fp32_tflops']:.3f} TFLOP/s "
      f"({100 * p['achieved_fp32_tflops'] / peak:.0f}%). ATen ({fmt}): {p['achieved_aten_fp32_tflops']:.3f} "
      f"({100 * p['achieved_aten_fp32_tflops'] / peak:.0f}%); the skilled path (its own process): "
      f"{skilled_tflops:.3f} ({100 * skilled_tflops / peak:.0f}%).\n")
print("**Start-up of the 12 networks** (seconds; random weights saved as snapshots):\n")
print("| frames per pass | load 12 snapshots | fold | setup | setup again, same process | first pass | first result after | skilled first result after |")
print("|---|---|---|---|---|---|---|---|")
for f in ("4", "1"):
    rng = lambda k: f"{j(f'startup-{f}')[k]:.2f}"
    sk = min(j(f"skilled-glibc-{f}")["first_result_after_s"], j(f"skilled-jemalloc-{f}")["first_result_after_s"])
    print(f"| {f} | {rng('load_s')} | {rng('fold_s')} | **{rng('setup_s')}** | {rng('setup_again_s')} | "
          f"{rng('first_pass_s')} | {rng('first_result_after_s')} | {sk:.1f} |")
fresh = [j(n) for n in ("startup-1", "startup-1-2", "startup-1-3") if os.path.exists(os.path.join(tmp, n + ".json"))]
if len(fresh) > 1:
    col = lambda k: ", ".join(f"{x[k]:.2f}" for x in fresh)
    print(f"\nOne frame per pass in {len(fresh)} fresh processes: load {col('load_s')} s; setup **{col('setup_s')}** s; "
          f"first result after {col('first_result_after_s')} s.")
print("\nSetup again: the 12 networks folded and prepared once more in the same process after the first ones are "
      "released, into memory the allocator already holds; the difference to the setup is the first touches of fresh "
      "memory (page faults; on a virtual machine also the host's).")
print("\n**Training step** (batch 4, fp32, channels-last, pixel shuffle; ms, the best of two rounds, ours and the "
      "skilled path alternating), against the skilled PyTorch path in fp32 "
      "(`bench/reference/train_reference.py speed --skilled --dtype fp32`):\n")
print("| width, input | skilled, glibc | skilled, jemalloc | hsure | vs the better skilled | vs skilled as installed (glibc) |")
print("|---|---|---|---|---|---|")
step = lambda name: min(j(name + r)["ms_per_step"] for r in ("", "-2") if os.path.exists(os.path.join(tmp, name + r + ".json")))
for w, s in (("16", 128), ("32", 256)):
    g, je, a = step(f"train-skilled-glibc-{w}"), step(f"train-skilled-jemalloc-{w}"), step(f"train-{w}")
    print(f"| {w}, {s}x{s} | {g:.0f} | {je:.0f} | {a:.0f} | **{min(g, je) / a:.2f}x** | {g / a:.2f}x |")
trained = {w: j(f"train-{w}") for w in ("16", "32")}
if all("conv_gflop_per_step" in t for t in trained.values()):
    parts = []
    for w, s in (("16", 128), ("32", 256)):
        g, je = step(f"train-skilled-glibc-{w}"), step(f"train-skilled-jemalloc-{w}")
        gflop = trained[w]["conv_gflop_per_step"]
        parts.append(f"width {w} at {s} x {s}, {gflop:.1f} GFLOP: **{gflop / peak:.0f} ms**, where twice the better "
                     f"skilled path's speed is {min(g, je) / 2:.0f} ms")
    print("\nThe roofline of a step: its convolutions alone (the forward pass's FLOPs and twice them for the "
          "gradients of inputs and weights) at the FMA peak above take " + "; ".join(parts) + ".")
print("\n**Where our training step's time goes** (`train_bench --profile`, ms per step, the profiler's cost included):\n")
rows = sorted({k for w in ("16", "32") for k in j(f"profile-{w}")["profile_ms_per_step"]})
print("| part of the step | 16, 128x128 | 32, 256x256 |")
print("|---|---|---|")
for k in rows:
    print(f"| {k} | " + " | ".join(f"{j(f'profile-{w}')['profile_ms_per_step'].get(k, 0.0):.1f}" for w in ("16", "32")) + " |")
tot = [sum(j(f"profile-{w}")["profile_ms_per_step"].values()) for w in ("16", "32")]
print("| total | " + " | ".join(f"**{c:.1f}**" for c in tot) + " |")
print(f"<!-- cpu-{slug}:end -->")
PY
$PY bench/doc_section.py docs/performance.md "cpu-$SLUG" "$TMP/section.md"
cat "$TMP/section.md"
