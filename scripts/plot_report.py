#!/usr/bin/python3
"""Figures of an hsure-eval report: reliability diagrams, sparsification
curves, error-vs-uncertainty density, error and uncertainty maps side by side,
and training curves from the runs' metrics.jsonl.

usage: /usr/bin/python3 scripts/plot_report.py REPORT_DIR [METHOD]
METHOD (default: the first method with uncertainty) is the one whose maps and
density are drawn.
"""
import json
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

out = sys.argv[1]
report = json.load(open(os.path.join(out, "report.json")))
methods = [m for m in report["methods"] if "uncertainty" in m["frequencies"][0]]
if len(sys.argv) > 2:
    methods = [m for m in report["methods"] if m["name"] == sys.argv[2]]
if not methods:
    sys.exit("no method with uncertainty in the report")
names = [f["name"] for f in methods[0]["frequencies"]]

fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 4))
for ax, k in zip(np.atleast_1d(axes), range(len(names))):
    for m in methods:
        u = m["frequencies"][k]["uncertainty"]["phi"]["reliability"]
        ax.plot(u["expected"], u["observed"], marker="o", ms=3, label=m["name"])
    ax.plot([0, 1], [0, 1], "k--", lw=1)
    ax.set(title=f"reliability, phi {names[k]}", xlabel="expected coverage", ylabel="observed coverage")
    ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(out, "reliability.png"), dpi=100)

fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 4))
for ax, k in zip(np.atleast_1d(axes), range(len(names))):
    for m in methods:
        s = m["frequencies"][k]["uncertainty"]["phi"]["sparsification"]
        ax.plot(s["fraction_removed"], s["model"], label=f'{m["name"]} (AUSE {m["frequencies"][k]["uncertainty"]["phi"]["ause"]:.3f})')
    ax.plot(s["fraction_removed"], s["oracle"], "k--", label="oracle")
    ax.set(title=f"sparsification, phi {names[k]}", xlabel="fraction removed", ylabel="relative MAE")
    ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(out, "sparsification.png"), dpi=100)

m = methods[0]
pred = h5py.File(m["file"], "r")
data = h5py.File(report["dataset"], "r")
truth = "truth/phase" if "truth" in data else "phase_psp"
rows = range(pred["scene_index"].shape[0])
err, sig = [], []
for r in rows:
    s = pred["scene_index"][r]
    mask = data["mask"][s] > 0
    e = np.angle(np.exp(1j * (pred["phase_wrapped"][r, 0] - data[truth][s, 0])))
    ok = mask & np.isfinite(e)
    err.append(np.abs(e[ok]))
    sig.append(np.sqrt(pred["s2_phi"][r, 0][ok]))
err, sig = np.concatenate(err), np.concatenate(sig)
fig, ax = plt.subplots(figsize=(5, 4.5))
hb = ax.hexbin(np.log10(sig + 1e-9), np.log10(err + 1e-9), gridsize=60, bins="log", cmap="viridis")
lim = [min(np.log10(sig.min() + 1e-9), np.log10(err.min() + 1e-9)), max(np.log10(sig.max()), np.log10(err.max()))]
ax.plot(lim, lim, "w--", lw=1)
ax.set(title=f'{m["name"]}: |error| vs s_phi (high)', xlabel="log10 s_phi (rad)", ylabel="log10 |wrapped error| (rad)")
fig.colorbar(hb, label="pixels")
fig.tight_layout()
fig.savefig(os.path.join(out, "error_vs_uncertainty.png"), dpi=100)

s = pred["scene_index"][0]
mask = data["mask"][s] > 0
fig, axes = plt.subplots(len(names), 2, figsize=(8, 3.6 * len(names)))
for k in range(len(names)):
    e = np.abs(np.angle(np.exp(1j * (pred["phase_wrapped"][0, k] - data[truth][s, k]))))
    sp = np.sqrt(pred["s2_phi"][0, k])
    e[~mask], sp[~mask] = np.nan, np.nan
    hi = np.nanpercentile(np.concatenate([e[mask], sp[mask]]), 99)
    for ax, img, title in ((axes[k, 0], e, "|wrapped error|"), (axes[k, 1], sp, "s_phi")):
        im = ax.imshow(img, vmin=0, vmax=hi, cmap="magma")
        ax.set_title(f"{title}, {names[k]} (rad)")
        ax.axis("off")
        fig.colorbar(im, ax=ax, fraction=0.046)
fig.suptitle(f'{m["name"]}, test scene {s}')
fig.tight_layout()
fig.savefig(os.path.join(out, "error_and_uncertainty_maps.png"), dpi=100)

fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for run in m["attributes"].get("runs", []):
    path = os.path.join(run["dir"], "metrics.jsonl")
    if not os.path.exists(path):
        continue
    rec = [json.loads(line) for line in open(path)]
    label = os.path.basename(run["dir"].rstrip("/"))
    ep = [r["epoch"] for r in rec]
    axes[0].plot(ep, [r["loss"] for r in rec], label=f"{label} train")
    axes[0].plot(ep, [r["val_loss"] for r in rec], "--", label=f"{label} val")
    axes[1].semilogy(ep, [r["mse"] for r in rec], label=f"{label} train")
    axes[1].semilogy(ep, [r["val_mse"] for r in rec], "--", label=f"{label} val")
axes[0].set(title="total loss (MSE + beta NLL)", xlabel="epoch")
axes[1].set(title="MSE", xlabel="epoch")
for ax in axes:
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(os.path.join(out, "training_curves.png"), dpi=100)
print("figures in", out)
