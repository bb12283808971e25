#!/usr/bin/env bash
# Where the time of one width-64 bf16 network pass on 256 x 256 goes, one
# frame and four frames per pass, on one thread (hsure-infer runs one
# network per core): each step of the oneDNN plan inside passes of twelve
# networks against the same convolution alone, hot and with cold weights
# (bench/pass_profile.cpp). Writes the "profile" section of docs/performance.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
for frames in 1 4; do
  "$BUILD/bench/pass_profile" --width 64 --size 256 --frames "$frames" --threads 1 --passes $((48 / frames)) > "$TMP/profile-$frames.json"
done
/usr/bin/python3 - "$TMP" "$(lscpu | sed -n 's/^Model name: *//p')" > "$TMP/section.md" <<'PY'
import json, os, sys
tmp, cpu = sys.argv[1:3]
runs = [json.load(open(os.path.join(tmp, f"profile-{f}.json"))) for f in (1, 4)]
print("<!-- profile:begin -->")
print("## One pass, step by step\n")
print(f"`bench/pass_profile.sh`, {cpu}, one thread (hsure-infer runs one network per core), width 64, 256 x 256, random")
print("weights: each step of the bf16 oneDNN plan (`model::DnnlUNet::forward` with a profile: every step waited for")
print("and timed), mean over passes of the twelve networks in turn (each pass reads its own weights), against the same")
print("convolution alone as a bare oneDNN primitive (median of 15; hot: its weights and activations in the cache;")
print("cold: its weights from memory). ms per pass; the sub-pixel row is its four 2x2 convolutions; dec_a includes the")
print("sum post-op, which the bare convolution does not. The last columns: the step's FLOP/s in the pass over the")
print("roofline of the same run (one large convolution, 256 -> 256 channels, 4 x 128 x 128, median, one thread).\n")
print("| step, level | GFLOP/frame | " + " | ".join(f"{r['frames']} frame{'s' if r['frames'] > 1 else ''}: in pass | alone | alone, cold weights | of roofline" for r in runs) + " |")
print("|---|---|" + "---|---|---|---|" * len(runs))
totals = [{"conv": [0.0, 0.0, 0.0], "memory": 0.0, "gflop": 0.0} for _ in runs]
for i, step in enumerate(runs[0]["steps"]):
    cells = [f"{step['name']}, {step['level']}", f"{step['gflop']:.2f}" if "gflop" in step else ""]
    for r, t in zip(runs, totals):
        s = r["steps"][i]
        assert (s["name"], s["level"]) == (step["name"], step["level"])
        if "gflop" in s:
            fraction = s["gflop"] / s["in_pass_ms"] / r["roofline_bf16_tflops"]  # GFLOP/ms = TFLOP/s
            cells += [f"{s['in_pass_ms']:.2f}", f"{s['alone_ms']:.2f}", f"{s['alone_cold_weights_ms']:.2f}", f"{100 * fraction:.0f}%"]
            t["conv"] = [t["conv"][0] + s["in_pass_ms"], t["conv"][1] + s["alone_ms"], t["conv"][2] + s["alone_cold_weights_ms"]]
            t["gflop"] += s["gflop"]
        else:
            cells += [f"{s['in_pass_ms']:.2f}", "", "", ""]
            t["memory"] += s["in_pass_ms"]
    print("| " + " | ".join(cells) + " |")
row = ["**convolutions**", f"{totals[0]['gflop'] / runs[0]['frames']:.1f}"]
for r, t in zip(runs, totals):
    c = t["conv"]
    row += [f"**{c[0]:.1f}**", f"**{c[1]:.1f}** ({100 * t['gflop'] / c[1] / r['roofline_bf16_tflops']:.0f}%)",
            f"**{c[2]:.1f}** ({100 * t['gflop'] / c[2] / r['roofline_bf16_tflops']:.0f}%)",
            f"**{100 * t['gflop'] / c[0] / r['roofline_bf16_tflops']:.0f}%**"]
print("| " + " | ".join(row) + " |")
row = ["**copies and pooling**", ""]
for t in totals:
    row += [f"**{t['memory']:.1f}**", "", "", ""]
print("| " + " | ".join(row) + " |")
row = ["**pass** (not waited between steps)", ""]
for r, t in zip(runs, totals):
    row += [f"**{r['pass_ms']:.1f}**", "", "", f"**{100 * t['gflop'] / r['pass_ms'] / r['roofline_bf16_tflops']:.0f}%**"]
print("| " + " | ".join(row) + " |")
print(f"\nRoofline: {runs[0]['roofline_bf16_tflops']:.2f} and {runs[1]['roofline_bf16_tflops']:.2f} TFLOP/s on one thread in the two runs.")
print("<!-- profile:end -->")
PY
/usr/bin/python3 bench/doc_section.py docs/performance.md profile "$TMP/section.md"
mkdir -p "$BUILD/bench/results"
cp "$TMP"/*.json "$BUILD/bench/results/"
cat "$TMP/section.md"
