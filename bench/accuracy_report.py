"""Writes docs/accuracy.md from the reports of bench/accuracy.sh.

Usage: accuracy_report.py OUT DOC [EARLIER]

Reads OUT/report/s<seed>-<set>/report.json (set: test, shifted), the
inspections of the two datasets and the effective config of each run
(OUT/runs/s<seed>/<run>/config.yaml); every figure is the mean over the seeds
found, with the range [min, max] beside it. The verdicts are computed here,
from the same numbers, per seed where the target says "every seed". EARLIER,
when given, is the OUT folder of an earlier run of the benchmark: its
figures are set beside this run's (what the changes between the runs buy).
"""
import functools
import glob
import json
import os
import platform
import re
import subprocess
import sys
import time

FREQS = ["high", "mid", "low"]


def run_config(out, run):
    """The effective config of a run of seed 1 (the seeds differ only in train.seed), as nested dicts."""
    import yaml
    for path in sorted(glob.glob(os.path.join(out, "runs", "s*", run, "config.yaml"))):
        return yaml.safe_load(open(path))
    return None


def recipe(out, run):
    """The budget and schedule of a run in words, from its effective config."""
    c = run_config(out, run)
    if not c:
        return "(not run)"
    t, sch = c["train"], c["schedule"]
    first = sch.get("first_cycle_epochs", 0) or sch["T_0"]
    cycles = f"one {first}-epoch cycle then {sch['T_0']}-epoch cycles" if first != sch["T_0"] else \
        f"{sch['T_0']}-epoch cycles"
    return (f"width {c['model']['width']}, {t['epochs']} epochs, {cycles}, snapshots "
            + ", ".join(str(e) for e in t["snapshots"]) + f", dropout {c['model']['dropout']:g}, "
            f"beta warm-up {c['loss']['beta_warmup_epochs']} epochs, learning rate {c['optim']['lr']:g}")


def per_frequency_recipe(out, name):
    """recipe() of a network kind's high-frequency run, and of its mid and low runs where they differ."""
    high, rest = recipe(out, f"{name}-high"), recipe(out, f"{name}-mid")
    return high if high == rest else f"high frequency: {high}; mid and low: {rest}"


# Why the high frequency's networks train longer (configs/cpu-accuracy.yaml's per_frequency section), from the
# run that measured it as a lever before it joined the recipe.
LONGER_HIGH = (" The high frequency's longer training joined the recipe after the run of commit 294f043, where it "
               "was a lever (66 epochs, a 54-epoch first cycle, on the high frequency only, 3 seeds): x0.89 the "
               "high-frequency wrapped MAE and x0.92 the height MAE on the test split, lower on every seed; on the "
               "judging set 4.9x / 4.8x / 5.4x the label floor against 5.4x / 5.3x / 6.1x, and the ensemble's "
               "wrapped MAE high 0.998 / 0.994 / 0.996 of its best snapshot's (44 epochs: 0.993 / 1.001 / 1.058; "
               "measured afterwards on that run's networks, `hsure-infer measure --snapshots only:k`). "
               "The U-Net and the article recipe train as long on each frequency, so that every comparison stays at "
               "the same budget.")


def load(out):
    reports = {}
    extras = []
    for path in sorted(glob.glob(os.path.join(out, "report", "s*-*", "report.json"))):
        m = re.match(r"s(\d+)-(\w+)(\.\w+)?$", os.path.basename(os.path.dirname(path)))
        if not m:
            continue
        seed, dataset = int(m.group(1)), m.group(2)
        r = json.load(open(path))
        if m.group(3):  # a later addition (s1-test.last2): its methods join the seed's report
            extras.append((dataset, seed, r))
        else:
            reports.setdefault(dataset, {})[seed] = r
    for dataset, seed, r in extras:
        if seed in reports.get(dataset, {}):
            reports[dataset][seed]["methods"] += r["methods"]
    return reports


def method(report, name):
    for m in report["methods"]:
        if m["name"] == name:
            return m
    return None


def get(m, *path):
    v = m
    for p in path:
        if v is None:
            return None
        if isinstance(p, int):
            v = v[p] if isinstance(v, list) and p < len(v) else None
        else:
            v = v.get(p) if isinstance(v, dict) else None
    return v


def wrapped(m, f):
    return get(m, "frequencies", f, "wrapped_phase_mae_rad")


def unc(m, f, key, kind="phi"):
    return get(m, "frequencies", f, "uncertainty", kind, key)


def best_snapshot(report, key, recipe="ours"):
    """The best of the recipe's snapshots alone, by the metric key(m)."""
    vals = [key(method(report, f"{recipe}-only{k}")) for k in range(1, 5) if method(report, f"{recipe}-only{k}")]
    vals = [v for v in vals if v is not None]
    return min(vals) if vals else None


def stats(values, fmt):
    vals = [v for v in values if v is not None]
    if not vals:
        return "n/a"
    mean = sum(vals) / len(vals)
    if len(vals) == 1:
        return fmt.format(mean)
    return f"{fmt.format(mean)} [{fmt.format(min(vals))}, {fmt.format(max(vals))}]"


def per_seed(reports, fn):
    return [fn(r) for _, r in sorted(reports.items())]


ROWS = [
    ("FTP", lambda r: method(r, "ftp")),
    ("enhanced U-Net (ours recipe)", lambda r: method(r, "unet")),
    ("article recipe, last snapshot", lambda r: method(r, "article-single")),
    ("article recipe, ensemble", lambda r: method(r, "article-raw")),
    ("ours, last snapshot alone", lambda r: method(r, "ours-only4")),
    ("ours, ensemble (4 snapshots)", lambda r: method(r, "ours-raw")),
    ("ours, ensemble weighted by precision (`--ensemble-weights precision`)", lambda r: method(r, "ours-precision")),
    ("ours, ensemble of the last 2 snapshots", lambda r: method(r, "ours-last2")),
    ("MC dropout (8 passes; high: ours with dropout 0.1, mid and low: ours)", lambda r: method(r, "ours-mc")),
]


def accuracy_table(reports):
    lines = ["| method | wrapped MAE high (rad) | mid | low | unwrapped MAE (rad) | order errors (%) "
             "| height MAE (mm) | height RMSE (mm) |", "|---|---|---|---|---|---|---|---|"]
    for label, pick in ROWS:
        ms = per_seed(reports, pick)
        if not any(ms):
            continue
        cells = [stats([wrapped(m, f) for m in ms], "{:.4f}") for f in range(3)]
        cells.append(stats([get(m, "unwrapped_phase_mae_rad") for m in ms], "{:.4f}"))
        cells.append(stats([100 * get(m, "fringe_order_error_rate") if get(m, "fringe_order_error_rate") is not None
                            else None for m in ms], "{:.2f}"))
        cells.append(stats([get(m, "height_mae_mm") for m in ms], "{:.4f}"))
        cells.append(stats([get(m, "height_rmse_mm") for m in ms], "{:.4f}"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    floor = [r.get("label_floor") for _, r in sorted(reports.items())]
    cells = [stats([wrapped(m, f) for m in floor], "{:.4f}") for f in range(3)]
    cells += [stats([get(m, "unwrapped_phase_mae_rad") for m in floor], "{:.4f}"),
              stats([100 * get(m, "fringe_order_error_rate") for m in floor if m], "{:.2f}"),
              stats([get(m, "height_mae_mm") for m in floor], "{:.4f}"),
              stats([get(m, "height_rmse_mm") for m in floor], "{:.4f}")]
    lines.append("| PSP + TPU (the label floor) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


UNC_ROWS = [
    ("ours ensemble, raw", "ours-raw", "phi"),
    ("ours ensemble, recalibrated", "ours", "phi"),
    ("ours ensemble, recalibrated intervals", "ours", "phi_interval_recalibrated"),
    ("ours ensemble weighted by precision, raw", "ours-precision", "phi"),
    ("ours MC dropout, raw", "ours-mc", "phi"),
    ("ours MC dropout, recalibrated", "ours-mc-recal", "phi"),
    ("ours MC dropout, recalibrated intervals", "ours-mc-recal", "phi_interval_recalibrated"),
    ("article ensemble, raw", "article-raw", "phi"),
    ("article ensemble, recalibrated", "article", "phi"),
    ("article ensemble, recalibrated intervals", "article", "phi_interval_recalibrated"),
]


def uncertainty_table(reports, f):
    lines = [f"| {FREQS[f]} frequency | Spearman | NLL | 1-sigma coverage | 2-sigma coverage | ENCE | AUSE | MACE |",
             "|---|---|---|---|---|---|---|---|"]
    for label, name, kind in UNC_ROWS:
        ms = per_seed(reports, lambda r: method(r, name))
        if not any(ms):
            continue
        if kind == "phi_interval_recalibrated":
            cells = ["(as above)", "-",
                     stats([unc(m, f, "coverage_1sigma", kind) for m in ms], "{:.3f}"),
                     stats([unc(m, f, "coverage_2sigma", kind) for m in ms], "{:.3f}"), "-", "-",
                     stats([unc(m, f, "mace", kind) for m in ms], "{:.3f}")]
        else:
            cells = [stats([unc(m, f, k) for m in ms], fmt) for k, fmt in
                     [("spearman", "{:.3f}"), ("nll", "{:.3f}"), ("coverage_1sigma", "{:.3f}"),
                      ("coverage_2sigma", "{:.3f}"), ("ence", "{:.3f}"), ("ause", "{:.3f}"), ("mace", "{:.3f}")]]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def order_probability_table(reports, rows):
    """hsure-eval's order_error_probability (the judged p_order_error map) of each (label, prediction) row."""
    lines = ["| ensemble | order errors (%) | mean p_order_error (%) | Brier | AUROC | flagged, p > 0.5 (%) | "
             "precision | recall | order errors left (%) |", "|---|---|---|---|---|---|---|---|---|"]
    rs = [r for _, r in sorted(reports.items())]
    for label, name in rows:
        os_ = [m["order_error_probability"] for m in (method(x, name) for x in rs)
               if m and "order_error_probability" in m]
        if not os_:
            continue

        def col(key, scale=1.0, fmt="{:.3f}"):
            vals = [o[key] * scale for o in os_ if o[key] is not None]
            return stats(vals, fmt) if vals else "n/a"
        lines.append(f"| {label} | {col('observed_rate', 100, '{:.2f}')} | "
                     f"{col('mean_probability', 100, '{:.2f}')} | {col('brier', 1, '{:.4f}')} | {col('auroc')} | "
                     f"{col('flagged', 100, '{:.2f}')} | {col('precision')} | {col('recall')} | "
                     f"{col('unflagged_rate', 100, '{:.2f}')} |")
    return "\n".join(lines) if len(lines) > 2 else ""


ORDER_PROBABILITY_ROWS = [("ours, raw", "ours-raw"), ("ours, recalibrated", "ours"),
                          ("ours MC dropout, raw", "ours-mc"), ("ours MC dropout, recalibrated", "ours-mc-recal"),
                          ("article recipe, raw", "article-raw"),
                          ("article recipe, recalibrated", "article")]


# (label, prediction, frequency the lever changes, None: all three): each lever beside ours and the article's
# recipe on the frequencies it changes.
LEVERS = [
    ("dropout 0.1 (model.dropout 0.1: the article's, and ours until commit bbc76ff)", "lever-dropout01", 0),
]


def changes(f, k):
    """Whether a lever of frequency f (None: all) changes frequency k."""
    return f is None or f == k


def lever_frequencies():
    return [k for k in range(3) if any(changes(f, k) for _, _, f in LEVERS)]


def lever_rows(k):
    return [("ours (no dropout, width 16)", "ours-raw")] + [
        (label, name) for label, name, f in LEVERS if changes(f, k)] + [
        ("the article's recipe (all undone)", "article-raw")]


def lever_table(reports, k):
    f = FREQS[k]
    lines = [f"| {f}-frequency network | wrapped MAE {f} (rad) | height MAE (mm) | order errors (%) "
             f"| Spearman {f} | NLL {f} | raw 1-sigma coverage {f} |", "|---|---|---|---|---|---|---|"]
    for label, name in lever_rows(k):
        ms = per_seed(reports, lambda r: method(r, name))
        if not any(ms):
            continue
        cells = [stats([wrapped(m, k) for m in ms], "{:.4f}"),
                 stats([get(m, "height_mae_mm") for m in ms], "{:.4f}"),
                 stats([100 * get(m, "fringe_order_error_rate") if m else None for m in ms], "{:.2f}"),
                 stats([unc(m, k, "spearman") for m in ms], "{:.3f}"),
                 stats([unc(m, k, "nll") for m in ms], "{:.3f}"),
                 stats([unc(m, k, "coverage_1sigma") for m in ms], "{:.3f}")]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def snapshot_rows(snapshots):
    return [(f"snapshot {k} (epoch {e}) alone", f"ours-only{k}") for k, e in enumerate(snapshots, 1)] + [
        (f"ensemble of the last 2 (epochs {snapshots[-2]}, {snapshots[-1]})", "ours-last2"),
        ("ensemble of all 4", "ours-raw"),
        ("ensemble of all 4, weighted by precision", "ours-precision"),
        ("MC dropout (8 passes) of the last snapshot of the dropout-0.1 network", "ours-mc")]


@functools.lru_cache(maxsize=None)
def height_split_by_order_errors(prediction, dataset):
    """The height MAE of prediction over the pixels hsure-eval counts (the composite mask, finite absolute phase
    and heights) without an order error at the high frequency (|absolute phase - truth| > pi), and the share of
    the summed absolute height error that the order-error pixels hold; None where h5py or numpy is missing."""
    if missing("h5py", "numpy"):
        return None
    import h5py
    import numpy as np
    with h5py.File(prediction, "r") as f, h5py.File(dataset, "r") as ds:
        idx = list(f["scene_index"][:])
        truth, height = ds["truth/height_mm"][idx], f["height_mm"][:]
        eu = f["phase_abs"][:, 0] - ds["truth/phase"][idx][:, 0]
        valid = (ds["mask"][idx] > 0) & np.isfinite(eu) & np.isfinite(height) & np.isfinite(truth)
        e = np.abs(height - truth)[valid].astype(np.float64)
        order = np.abs(eu[valid]) > np.pi
    return e[~order].mean(), e[order].sum() / e.sum()


def order_free_height(out, seed, name):
    """height_split_by_order_errors of seed's test-split prediction called name, or None where it is missing."""
    path = test_prediction(out, seed, name)
    return height_split_by_order_errors(path, os.path.join(out, "data", "test.h5")) if path else None


def best_order_free_snapshot(out, seed, recipe="ours"):
    """The least height MAE without the order-error pixels over the recipe's snapshots alone (test split)."""
    rest = [x[0] for x in (order_free_height(out, seed, f"{recipe}-only{k}") for k in range(1, 5)) if x]
    return min(rest) if rest else None


def snapshot_table(reports, snapshots, out):
    """Each snapshot of ours alone beside the ensembles made of them: which snapshots an ensemble should hold."""
    lines = ["| ours, high-frequency network | wrapped MAE high (rad) | order errors (%) | height MAE (mm) "
             "| ensemble or snapshot / best snapshot, height MAE | share of the height MAE on order-error pixels "
             "| height MAE without them (mm) | ... / best snapshot's | Spearman high | raw 1-sigma coverage high |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    seeds = sorted(reports)
    rs = [reports[seed] for seed in seeds]
    best = [best_snapshot(r, lambda m: get(m, "height_mae_mm")) for r in rs]
    best_rest = [best_order_free_snapshot(out, seed) for seed in seeds]
    for label, name in snapshot_rows(snapshots):
        ms = [method(r, name) for r in rs]
        if not any(ms):
            continue
        rel = [get(m, "height_mae_mm") / b if m and b else None for m, b in zip(ms, best)]
        parts = [order_free_height(out, seed, name) for seed in seeds]
        lines.append(f"| {label} | " + " | ".join([
            stats([wrapped(m, 0) for m in ms], "{:.4f}"),
            stats([100 * get(m, "fringe_order_error_rate") if m else None for m in ms], "{:.2f}"),
            stats([get(m, "height_mae_mm") for m in ms], "{:.4f}"),
            stats(rel, "{:.3f}"),
            stats([x[1] if x else None for x in parts], "{:.2f}"),
            stats([x[0] if x else None for x in parts], "{:.4f}"),
            stats([x[0] / b if x and b else None for x, b in zip(parts, best_rest)], "{:.3f}"),
            stats([unc(m, 0, "spearman") for m in ms], "{:.3f}"),
            stats([unc(m, 0, "coverage_1sigma") for m in ms], "{:.3f}")]) + " |")
    return "\n".join(lines)


def unwrap_chain(phase, counts):
    """Hierarchical temporal unwrapping of wrapped phases [scenes, frequencies, H, W] (the highest fringe count
    first, the last one period): each absolute phase from the next lower one scaled by the ratio of the fringe
    counts, as hsure-infer does (docs/method.md section 5)."""
    import numpy as np
    out = [None] * len(counts)
    out[-1] = np.mod(phase[:, -1], 2 * np.pi)
    for k in range(len(counts) - 2, -1, -1):
        estimate = out[k + 1] * (counts[k] / counts[k + 1])
        out[k] = phase[:, k] + 2 * np.pi * np.round((estimate - phase[:, k]) / (2 * np.pi))
    return np.stack(out, 1)


def precision_weighting(out, seeds, counts, dataset):
    """The snapshots' means combined by their own variances instead of equally, from each snapshot's prediction:
    per pixel and channel the mixture with weights w_t proportional to 1 / s2_t (mu = sum_t w_t mu_t, s2 =
    sum_t w_t s2_t + sum_t w_t (mu_t - mu)^2, as hsure-infer --ensemble-weights precision), then atan2, the
    unwrapping chain (unwrap_chain, checked against the equal mean's phase_abs of hsure-infer) and s2_phi by
    the propagation through atan2. Returns per seed each combination's wrapped MAE and raw 1-sigma coverage per
    frequency, its high-frequency absolute phase MAE and order errors, the best single snapshot's (by that
    MAE), and the check, over the pixels where the ensemble's phase_abs is defined."""
    import contextlib
    import h5py
    import numpy as np
    rows = []
    for seed in seeds:
        paths = [test_prediction(out, seed, f"ours-{n}", dataset) for n in ["raw"] + [f"only{k}" for k in range(1, 5)]]
        if not all(paths):
            continue
        with contextlib.ExitStack() as files:
            ds = files.enter_context(h5py.File(os.path.join(out, "data", f"{dataset}.h5"), "r"))
            ensemble, *alone = [files.enter_context(h5py.File(p, "r")) for p in paths]
            idx = list(ensemble["scene_index"][:])
            truth = ds["truth/phase"][idx]
            plain_abs = ensemble["phase_abs"][:]
            ok = (ds["mask"][idx] > 0) & np.isfinite(truth).all(1) & np.isfinite(plain_abs).all(1)
            mu = {c: np.stack([f[f"mu_{c}"][:] for f in alone]) for c in "nd"}
            s2 = {c: np.stack([f[f"s2_data_{c}"][:] for f in alone]) for c in "nd"}
        tool_check = None
        tool = test_prediction(out, seed, "ours-precision", dataset)

        def mixture(weights):
            stats = {}
            for c in "nd":
                w = weights[c]
                mean = (w * mu[c]).sum(0)
                stats[c] = (mean, (w * s2[c]).sum(0) + (w * (mu[c] - mean) ** 2).sum(0))
            return stats

        t = len(paths) - 1
        combos = {"equal": mixture({c: np.full_like(s2[c], 1.0 / t) for c in "nd"}),
                  "precision": mixture({c: (1 / s2[c]) / (1 / s2[c]).sum(0) for c in "nd"})}
        combos.update({f"only{k + 1}": {c: (mu[c][k], s2[c][k]) for c in "nd"} for k in range(t)})
        figures = {}
        for name, st in combos.items():
            (n, var_n), (d, var_d) = st["n"], st["d"]
            wrapped_phase = np.arctan2(n, d)
            absolute = unwrap_chain(wrapped_phase, counts)
            every = np.broadcast_to(ok[:, None], absolute.shape)
            if name == "equal":
                check = float(np.abs(absolute - plain_abs)[every].max())
            if name == "precision" and tool:
                with h5py.File(tool, "r") as f:
                    tool_check = float(np.abs(np.angle(np.exp(1j * (wrapped_phase - f["phase_wrapped"][:]))))[every]
                                       .max())
            s2_phi = propagated_phase_variance(n, d, var_n, var_d)
            e = np.abs(absolute[:, 0] - truth[:, 0])[ok]
            wrapped_errors = [np.abs(np.angle(np.exp(1j * (wrapped_phase[:, k] - truth[:, k]))))[ok]
                              for k in range(len(counts))]
            figures[name] = {"wrapped": [float(w.mean()) for w in wrapped_errors],
                             "coverage": [float(np.mean(w <= np.sqrt(s2_phi[:, k][ok])))
                                          for k, w in enumerate(wrapped_errors)],
                             "unwrapped": float(e.mean()), "order": float(100 * (e > np.pi).mean())}
        best = min((f for k, f in figures.items() if k.startswith("only")), key=lambda f: f["unwrapped"])
        rows.append((seed, figures["equal"], figures["precision"], best, check, tool_check))
    return rows


def precision_weighting_table(out, seeds, counts):
    """The table of precision_weighting on the test split and the judging set, and a line per set."""
    if note := missing("h5py", "numpy"):
        return note
    lines = ["| set | combination of the 4 snapshots | wrapped MAE high (rad) | mid | low | absolute phase MAE high "
             "(rad) | order errors (%) | absolute phase MAE / best snapshot's | raw 1-sigma coverage high | mid | "
             "low |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for dataset, title in (("test", "test split"), ("judge", "judging set")):
        rows = precision_weighting(out, seeds, counts, dataset)
        if not rows:
            continue
        for label, pick in (("equal weights (the article's; hsure-infer)", 1), ("precision-weighted", 2),
                            ("best snapshot alone (of 4, on this set)", 3)):
            fs = [r[pick] for r in rows]
            lines.append(f"| {title} | {label} | " + " | ".join(
                [stats([f["wrapped"][k] for f in fs], "{:.4f}") for k in range(3)]
                + [stats([f["unwrapped"] for f in fs], "{:.4f}"), stats([f["order"] for f in fs], "{:.2f}"),
                   stats([f["unwrapped"] / r[3]["unwrapped"] for f, r in zip(fs, rows)], "{:.3f}")]
                + [stats([f["coverage"][k] for f in fs], "{:.3f}") for k in range(3)]) + " |")
        equal, weighted = [r[1]["unwrapped"] for r in rows], [r[2]["unwrapped"] for r in rows]
        notes.append(f"- {title}: precision-weighted / equal weights, absolute phase MAE high "
                     + ", ".join(f"{w / e:.3f}" for w, e in zip(weighted, equal))
                     + f" (lower on {sum(w < e for w, e in zip(weighted, equal))} of {len(rows)} seeds); no worse "
                     f"than the best snapshot on {sum(r[2]['unwrapped'] <= r[3]['unwrapped'] for r in rows)} of "
                     f"{len(rows)} seeds (equal weights: {sum(r[1]['unwrapped'] <= r[3]['unwrapped'] for r in rows)})"
                     f"; the unwrapping here against hsure-infer's, equal weights: at most "
                     f"{max(r[4] for r in rows):.1e} rad apart"
                     + (f"; the precision-weighted wrapped phases here against hsure-infer's "
                        f"(`--ensemble-weights precision`): at most {max(r[5] for r in rows):.1e} rad apart"
                        if all(r[5] is not None for r in rows) else ""))
    return "\n".join(lines + [""] + notes) if notes else None


def lever_reading(reports):
    """One sentence per lever: its effect on its frequency's wrapped MAE, the height MAE, and its frequency's
    Spearman and raw 1-sigma coverage, seed by seed."""
    rs = [r for _, r in sorted(reports.items())]
    out = []
    for label, name, f in LEVERS:
        parts = []
        ks = [k for k in range(3) if changes(f, k)]
        for metric, key in [(f"{FREQS[k]}-frequency wrapped MAE", lambda m, k=k: wrapped(m, k)) for k in ks] + [
                ("height MAE", lambda m: get(m, "height_mae_mm")),
                ("order errors", lambda m: get(m, "fringe_order_error_rate"))]:
            pairs = [(key(method(r, "ours-raw")), key(method(r, name))) for r in rs]
            pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
            if not pairs:
                continue
            better = sum(b < a for a, b in pairs)
            ratio = sum(b for _, b in pairs) / sum(a for a, _ in pairs)
            parts.append(f"{metric} x{ratio:.2f} (lower on {better} of {len(pairs)} seeds)")
        for metric, key, k in [(f"{what} {FREQS[k]}", key, k) for what, key in [
                ("Spearman", "spearman"), ("raw 1-sigma coverage", "coverage_1sigma")] for k in ks]:
            pairs = [(unc(method(r, "ours-raw"), k, key), unc(method(r, name), k, key)) for r in rs]
            pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
            if pairs:
                parts.append(f"{metric} " + ", ".join(f"{a:.3f} -> {b:.3f}" for a, b in pairs))
        if parts:
            out.append(f"- {label}: " + "; ".join(parts) + ".")
    return "\n".join(out)


# (label, prediction, frequency): ours on every frequency, the dropout lever on the one it changes.
VARIANCE_ROWS = [("ours (no dropout), high", "ours-raw", 0), ("ours, mid", "ours-raw", 1), ("ours, low", "ours-raw", 2),
                 ("dropout 0.1, high", "lever-dropout01", 0)]


def seed_predictions(out, seeds, name):
    """(prediction file, its scene indices) of each seed's test-split prediction called name, where it exists."""
    import h5py
    for seed in seeds:
        path = os.path.join(out, "pred", f"s{seed}", f"test-{name}.h5")
        if os.path.exists(path):
            f = h5py.File(path, "r")
            yield f, list(f["scene_index"][:])


def propagated_phase_variance(n, d, var_n, var_d):
    """s2_phi of phase atan2(n, d) from the variances of n and d, to first order (docs/method.md)."""
    return (d * d * var_n + n * n * var_d) / (n * n + d * d + 1e-12) ** 2


def phase_variances(f, ds, k):
    """For frequency k of prediction file f on dataset ds: the wrapped phase error against the exact phase and
    s2_phi from the data variances alone and from the total, by the first-order propagation through atan2 of
    hsure-infer (docs/method.md), over the composite mask of the prediction's scenes; and where those pixels
    are (flat indices into the prediction's scenes x rows x columns)."""
    import numpy as np
    idx = list(f["scene_index"][:])
    mask = ds["mask"][idx] > 0
    n, d = f["mu_n"][:, k][mask], f["mu_d"][:, k][mask]
    e = np.angle(np.exp(1j * (f["phase_wrapped"][:, k][mask] - ds["truth/phase"][idx][:, k][mask])))
    data = propagated_phase_variance(n, d, f["s2_data_n"][:, k][mask], f["s2_data_d"][:, k][mask])
    total = data + propagated_phase_variance(n, d, f["s2_model_n"][:, k][mask], f["s2_model_d"][:, k][mask])
    ok = np.isfinite(e) & np.isfinite(total) & (data > 0)
    return e[ok], data[ok], total[ok], np.flatnonzero(mask)[ok]


@functools.lru_cache(maxsize=None)
def prediction_phase_variances(prediction, dataset, k):
    """phase_variances of prediction file `prediction` on dataset file `dataset`, read once per report: the
    claims, the variance diagnosis and the BatchNorm table all judge the same raw ensemble."""
    import h5py
    with h5py.File(prediction, "r") as f, h5py.File(dataset, "r") as ds:
        return phase_variances(f, ds, k)


def test_prediction(out, seed, name, dataset="test"):
    """The path of seed's prediction called name on dataset (test: the test split; shifted, judge: those sets),
    or None where it is missing."""
    path = os.path.join(out, "pred", f"s{seed}", f"{dataset}-{name}.h5")
    return path if os.path.exists(path) else None


def missing(*modules):
    """The page's note where a Python module an analysis needs is not installed, else None."""
    import importlib.util
    gone = [m for m in modules if not importlib.util.find_spec(m)]
    return f"({', '.join(gone)} missing: no analysis)" if gone else None


def variance_diagnosis(out, seeds):
    """Where the raw phase variance stands against the error it should predict, per frequency.

    Per seed, on the test split over the composite mask: the median squared wrapped error beside the median
    s2_phi of the data variances alone and of the total (a typical pixel), mean(e2 / s2_phi) of each (1 when
    the variance is calibrated; below 1: too wide), the median of e2 / s2_phi (0.455 for Gaussian errors of the
    stated variance; far below it with a mean near 1: heavy tails), and the 5-95% spread of log s2_phi beside
    that of log e2 (a variance that tracks the error must spread too)."""
    if note := missing("h5py", "numpy"):
        return note
    import numpy as np
    data = os.path.join(out, "data", "test.h5")
    rows = ["| network, frequency | median e^2 | median s2_phi, data | median s2_phi, total | mean e^2 / s2_phi, "
            "total | mean e^2 / s2_phi, data | median e^2 / s2_phi, total (Gaussian: 0.455) | log s2_phi, 5-95% | "
            "log e^2, 5-95% |", "|---|---|---|---|---|---|---|---|---|"]
    for label, name, k in VARIANCE_ROWS:
        cells = {c: [] for c in ("e2", "data", "total", "ratio", "ratio_data", "median_ratio", "spread", "espread")}
        for pred in filter(None, (test_prediction(out, seed, name) for seed in seeds)):
            e, s2_data, total, _ = prediction_phase_variances(pred, data, k)
            e2 = e * e
            cells["e2"].append(np.median(e2))
            cells["data"].append(np.median(s2_data))
            cells["total"].append(np.median(total))
            cells["ratio"].append((e2 / total).mean())
            cells["ratio_data"].append((e2 / s2_data).mean())
            cells["median_ratio"].append(np.median(e2 / total))
            lo, hi = np.percentile(np.log(total), [5, 95])
            cells["spread"].append(hi - lo)
            lo, hi = np.percentile(np.log(e2 + 1e-30), [5, 95])
            cells["espread"].append(hi - lo)
        if not cells["e2"]:
            continue
        rows.append(f"| {label} | " + " | ".join([
            stats(cells["e2"], "{:.2e}"), stats(cells["data"], "{:.2e}"), stats(cells["total"], "{:.2e}"),
            stats(cells["ratio"], "{:.3f}"), stats(cells["ratio_data"], "{:.3f}"), stats(cells["median_ratio"], "{:.3f}"),
            stats(cells["spread"], "{:.2f} nats"), stats(cells["espread"], "{:.2f} nats")]) + " |")
    return "\n".join(rows)


def raw_coverage_parts(out, seeds, dataset="judge"):
    """Where the raw 1-sigma coverage of each frequency comes from, on dataset (the judging set by default).

    Per frequency, over the composite mask (the pixels of phase_variances), the share of |e| <= sigma for:
    the ensemble's total s2_phi (its raw coverage), its data variance alone (the snapshots' mean variance,
    without the spread of their means), each snapshot alone with its own variance, and the ensemble's total
    scaled by the one factor that makes mean(e^2 / s2_phi) = 1 on this set itself (an oracle fitted on what it
    judges: a mean that is exactly right, so only the shape of the errors' distribution is left). None where
    the predictions are missing."""
    if note := missing("h5py", "numpy"):
        return note
    import h5py
    import numpy as np

    def variances(prediction):
        # Each file read once, and not kept (prediction_phase_variances keeps what several tables read).
        with h5py.File(prediction, "r") as f:
            return [phase_variances(f, ds, k) for k in range(3)]

    cells = [{c: [] for c in ("total", "data", "last", "snapshots", "scaled", "scale")} for _ in range(3)]
    with h5py.File(os.path.join(out, "data", f"{dataset}.h5"), "r") as ds:
        for seed in seeds:
            ensemble = test_prediction(out, seed, "ours-raw", dataset)
            alone = [test_prediction(out, seed, f"ours-only{k}", dataset) for k in range(1, 5)]
            if not ensemble or not all(alone):
                continue
            of_ensemble, of_alone = variances(ensemble), [variances(p) for p in alone]
            for k in range(3):
                e, s2_data, total, _ = of_ensemble[k]
                c = cells[k]
                c["total"].append(np.mean(np.abs(e) <= np.sqrt(total)))
                c["data"].append(np.mean(np.abs(e) <= np.sqrt(s2_data)))
                scale = np.mean(e * e / total)
                c["scale"].append(scale)
                c["scaled"].append(np.mean(np.abs(e) <= np.sqrt(scale * total)))
                for j, snapshot in enumerate(of_alone):
                    es, _, own, _ = snapshot[k]
                    coverage = np.mean(np.abs(es) <= np.sqrt(own))
                    c["snapshots"].append(coverage)
                    if j == len(alone) - 1:
                        c["last"].append(coverage)
    if not cells[0]["total"]:
        return None
    rows = ["| frequency | ensemble, total (the raw coverage) | ensemble, data variance alone | last snapshot alone | "
            "each snapshot alone (all 4, every seed) | ensemble, total scaled to mean e^2 / s2_phi = 1 on this set | "
            "that scale |", "|---|---|---|---|---|---|---|"]
    for k, name in enumerate(FREQS):
        c = cells[k]
        rows.append(f"| {name} | " + " | ".join(stats(c[key], "{:.3f}") for key in (
            "total", "data", "last", "snapshots", "scaled", "scale")) + " |")
    rows.append("")
    for k, name in enumerate(FREQS):
        c = cells[k]
        raw_in = sum(0.55 <= v <= 0.80 for v in c["total"])
        scaled_in = sum(0.55 <= v <= 0.80 for v in c["scaled"])
        last_in = sum(0.55 <= v <= 0.80 for v in c["last"])
        n = len(c["total"])
        rows.append(f"- {name}: raw coverage within 0.55-0.80 on {raw_in} of {n} seeds; the last snapshot alone on "
                    f"{last_in} of {n}; with the mean made exact on {scaled_in} of {n}"
                    + (" (what is left above 0.80 is the shape of the errors' distribution, which no one scale of "
                       "these sigmas changes)" if scaled_in < n else ""))
    return "\n".join(rows)


def label_noise(out, seeds):
    """What the variance learnt from: the PSP labels, not the exact phase.

    Per frequency, ours' raw ensemble on the test split over the composite mask: the median squared error
    against the exact phase and against the PSP label the networks were trained on, the median squared error of
    the label itself (PSP against exact), the correlation of the network's error with the label's (near 0: the
    label's noise is independent of the network's error, so its variance adds to the residual's), and the raw
    1-sigma coverage |r| < s_phi judged against each reference."""
    if note := missing("h5py", "numpy"):
        return note
    import h5py
    import numpy as np
    data = os.path.join(out, "data", "test.h5")
    rows = ["| frequency | median e^2, against the exact phase | against the PSP label | median e^2 of the label "
            "itself | correlation of the network's error with the label's | raw 1-sigma coverage, against the "
            "exact phase | against the PSP label |", "|---|---|---|---|---|---|---|"]
    with h5py.File(data, "r") as ds:
        for k, freq in enumerate(FREQS):
            cells = {c: [] for c in ("exact", "label", "own", "corr", "cov_exact", "cov_label")}
            for pred in filter(None, (test_prediction(out, seed, "ours-raw") for seed in seeds)):
                e, _, total, where = prediction_phase_variances(pred, data, k)
                with h5py.File(pred, "r") as f:
                    idx = list(f["scene_index"][:])
                psp = ds["phase_psp"][idx][:, k].ravel()[where]
                exact = ds["truth/phase"][idx][:, k].ravel()[where]
                own = np.angle(np.exp(1j * (psp - exact)))
                r = np.angle(np.exp(1j * (e - own)))  # predicted - label
                s = np.sqrt(total)
                cells["exact"].append(np.median(e * e))
                cells["label"].append(np.median(r * r))
                cells["own"].append(np.median(own * own))
                cells["corr"].append(np.corrcoef(e, own)[0, 1])
                cells["cov_exact"].append(np.mean(np.abs(e) < s))
                cells["cov_label"].append(np.mean(np.abs(r) < s))
            if cells["exact"]:
                rows.append(f"| {freq} | " + " | ".join(stats(cells[c], fmt) for c, fmt in (
                    ("exact", "{:.2e}"), ("label", "{:.2e}"), ("own", "{:.2e}"), ("corr", "{:.2f}"),
                    ("cov_exact", "{:.3f}"), ("cov_label", "{:.3f}"))) + " |")
    return "\n".join(rows)


def spearman_reach(out, seeds, window=5):
    """How far the rank correlation of s_phi with |e| could go, per frequency (ours' raw ensemble, test split).

    Beside the head's Spearman: the Spearman that Gaussian errors drawn with the head's own s_phi would give
    (what the contrast of the head's sigmas allows even when every sigma is exactly right), and that of a local
    oracle, the RMS of the true error over the window x window pixels around each pixel but the pixel itself
    (what a sigma that varies as smoothly as the error's local size could reach)."""
    if note := missing("h5py", "numpy", "scipy"):
        return note
    import h5py
    import numpy as np
    from scipy import ndimage
    from scipy.stats import spearmanr
    data = os.path.join(out, "data", "test.h5")
    rows = [f"| frequency | head: Spearman(s_phi, abs. error) | Gaussian errors of the head's own s_phi | local "
            f"oracle ({window} x {window} RMS of the error, the pixel left out) |", "|---|---|---|---|"]
    rng = np.random.default_rng(0)
    for k, freq in enumerate(FREQS):
        cells = {c: [] for c in ("head", "own", "oracle")}
        for pred in filter(None, (test_prediction(out, seed, "ours-raw") for seed in seeds)):
            e, _, total, where = prediction_phase_variances(pred, data, k)
            with h5py.File(pred, "r") as f:
                shape = f["phase_wrapped"][:, k].shape
            e2 = np.zeros(shape).ravel()
            inside = np.zeros(shape).ravel()
            e2[where], inside[where] = e * e, 1.0
            e2, inside = e2.reshape(shape), inside.reshape(shape)
            size = (1, window, window)
            around = ndimage.uniform_filter(e2, size, mode="constant") * window ** 2 - e2
            count = ndimage.uniform_filter(inside, size, mode="constant") * window ** 2 - inside
            oracle = (around / np.maximum(count, 1)).ravel()[where]
            s = np.sqrt(total)
            cells["head"].append(spearmanr(s, np.abs(e)).correlation)
            cells["own"].append(spearmanr(s, np.abs(rng.normal(size=s.shape) * s)).correlation)
            cells["oracle"].append(spearmanr(oracle, np.abs(e)).correlation)
        if cells["head"]:
            rows.append(f"| {freq} | " + " | ".join(stats(cells[c], "{:.3f}") for c in ("head", "own", "oracle"))
                        + " |")
    return "\n".join(rows)


# The network oracle of the tests (tests/reference/hsunet.py) for the tables that run snapshots in PyTorch.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "reference"))


def last_snapshot(out, seed, freq):
    """(network, logvar_min, logvar_max) of the last snapshot of ours for seed and freq, in PyTorch through the
    network oracle of tests/reference/hsunet.py (whose parameter names are the snapshots'), or None where the run
    has no snapshot. Needs PyTorch (Debian's python3-torch) and yaml."""
    import torch
    import yaml
    from hsunet import UNet
    run = os.path.join(out, "runs", f"s{seed}", f"ours-{freq}")
    snaps = sorted(glob.glob(os.path.join(run, "snapshots", "*.pt")))
    if not snaps:
        return None
    c = yaml.safe_load(open(os.path.join(run, "config.yaml")))
    net = UNet(1, 4, c["model"]["width"], c["model"]["depth"], c["model"]["dropout"])
    state = torch.jit.load(snaps[-1]).state_dict()
    net.load_state_dict({name[len("model."):]: v for name, v in state.items()
                         if name.startswith("model.") and "num_batches_tracked" not in name})
    for k, up in enumerate(net.up):
        net.up[k] = ShuffledUpsampling(up)
    return net, c["loss"]["logvar_min"], c["loss"]["logvar_max"]


def ShuffledUpsampling(up):
    """The network's ConvTranspose2d(kernel 2, stride 2) as the equal 1 x 1 convolution to 4x the channels then
    a pixel shuffle: each 2 x 2 block of its output is a linear map of one input pixel, so the two agree to float
    rounding, and Debian's PyTorch 1.13 runs the transposed convolution 5-8x slower than this at these sizes
    (most of this page's time in the tables that run snapshots)."""
    import torch
    import torch.nn.functional as F

    class Shuffled(torch.nn.Module):
        def __init__(self):
            super().__init__()
            cin, cout = up.weight.shape[:2]
            # weight (cin, cout, 2, 2) -> (cout * 4, cin, 1, 1), output channel o * 4 + 2 a + b: pixel_shuffle's order.
            self.weight = torch.nn.Parameter(up.weight.detach().permute(1, 2, 3, 0).reshape(cout * 4, cin, 1, 1))
            self.bias = torch.nn.Parameter(up.bias.detach().clone())

        def forward(self, x):
            return F.pixel_shuffle(F.conv2d(x, self.weight), 2) + self.bias.view(1, -1, 1, 1)

    return Shuffled()


def each_last_snapshot(out, seeds):
    """(seed, frequency index, frequency, network, logvar_min, logvar_max) of ours' last snapshots."""
    for seed in seeds:
        for k, freq in enumerate(FREQS):
            loaded = last_snapshot(out, seed, freq)
            if loaded is not None:
                yield (seed, k, freq) + loaded


def variance_probe(out, seeds, batch=4):
    """Does the network's last feature map hold what its error depends on?

    Per seed and frequency, the last snapshot of ours in eval mode: the log squared wrapped error (against the
    exact phase, over the mask) regressed by least squares on the features the head sees (its input, one value
    per channel) and the log amplitude of the predicted phasor, fitted on the val split and judged on the test
    split by Spearman(prediction, |error|), beside the head's own Spearman(s_phi, |error|) (the phase variance
    from its log-variance channels); then the same regression with two features added, each in turn: the
    distance to the nearest edge (from the exact object ids and mask: what the network could know only from the
    image) and the gradient magnitude of the log predicted amplitude (from the network's own output). A probe no
    better than the head: the head already uses what the features hold; a probe that gains from a feature: the
    features lack it."""
    try:
        import h5py
        import numpy as np
        import torch
        from scipy import ndimage
        from scipy.stats import spearmanr
        from hsunet import bound_log_variance
    except ImportError:
        return "(PyTorch, h5py, numpy or scipy missing: not measured)"
    torch.set_num_threads(os.cpu_count() or 1)
    ds = h5py.File(os.path.join(out, "data", "test.h5"), "r")
    split = ds["split"][:]

    def pixels(net, lo, hi, k, code):
        idx = [int(i) for i in np.where(split == code)[0]]
        near = near_edges(ds, idx, 1)
        dist = np.stack([ndimage.distance_transform_edt(~e) for e in near])
        feats, rows = {}, []
        hook = net.head.register_forward_hook(lambda m, i, o: feats.__setitem__("f", i[0]))
        for b in range(0, len(idx), batch):
            sel = idx[b:b + batch]
            with torch.no_grad():
                y = net(torch.from_numpy(ds["hfcf"][sel].astype(np.float32) / 255.0)[:, None])
            n, d = y[:, 0].numpy().astype(np.float64), y[:, 1].numpy().astype(np.float64)
            var = bound_log_variance(y[:, 2:4], lo, hi).exp().numpy()
            amp2 = n * n + d * d + 1e-12
            s2 = propagated_phase_variance(n, d, var[:, 0], var[:, 1])
            truth = ds["truth/phase"][sel][:, k]
            e = np.angle(np.exp(1j * (np.arctan2(n, d) - truth)))
            m = (ds["mask"][sel] > 0) & np.isfinite(truth)
            grad = np.stack([ndimage.gaussian_gradient_magnitude(0.5 * np.log(a), 1.0) for a in amp2])
            rows.append(np.c_[np.log(e[m] ** 2 + 1e-12), np.sqrt(s2[m]), feats["f"].permute(0, 2, 3, 1).numpy()[m],
                              0.5 * np.log(amp2[m]), np.log1p(dist[b:b + batch][m]),
                              np.exp(-dist[b:b + batch][m] / 2), np.log(grad[m] + 1e-6)])
        hook.remove()
        return np.concatenate(rows)

    cells = {}
    for _, k, freq, net, lo, hi in each_last_snapshot(out, seeds):
        net.eval()
        val, test = pixels(net, lo, hi, k, 1), pixels(net, lo, hi, k, 2)
        net_cols = list(range(2, val.shape[1] - 3))
        abs_e = np.sqrt(np.exp(test[:, 0]))
        cells.setdefault((freq, "head"), []).append(spearmanr(test[:, 1], abs_e).correlation)
        for name, extra in (("probe", []), ("edges", [-3, -2]), ("gradient", [-1])):
            cols = net_cols + [c % val.shape[1] for c in extra]
            w, *_ = np.linalg.lstsq(np.c_[val[:, cols], np.ones(len(val))], val[:, 0], rcond=None)
            guess = np.c_[test[:, cols], np.ones(len(test))] @ w
            cells.setdefault((freq, name), []).append(spearmanr(guess, abs_e).correlation)
    if not cells:
        return "(no snapshots of ours: not measured)"
    rows = ["| frequency | head: Spearman(s_phi, abs. error) | probe on the head's features | ... + distance to the "
            "nearest edge | ... + gradient of the predicted amplitude |", "|---|---|---|---|---|"]
    for freq in FREQS:
        if (freq, "head") in cells:
            rows.append(f"| {freq} | " + " | ".join(stats(cells[(freq, c)], "{:.3f}")
                                                    for c in ("head", "probe", "edges", "gradient")) + " |")
    return "\n".join(rows)


def batchnorm_modes(out, seeds, batch=4):
    """The variance head under BatchNorm's two modes: the training loss fits the variance of a network whose
    BatchNorm normalises by each batch's statistics; hsure-infer measures with the running statistics.

    Per seed and frequency, the last snapshot of ours on the training split's images (the network's own training
    data, so no generalisation gap), in batches of `batch` (the training batch size) in a fixed random order:
    mean and median of z^2 = r^2 / s2 and the 1-sigma coverage |r| < s, with r the label residual across the
    predicted phasor and s2 the variance the phase NLL gives it (src/train/loss.cpp), in eval mode (running
    statistics) and in training mode (batch statistics; no dropout in ours). Needs PyTorch (Debian's python3-torch)
    and the network oracle of tests/reference/hsunet.py, whose parameter names are the snapshots'."""
    try:
        import h5py
        import numpy as np
        import torch
        from hsunet import bound_log_variance
    except ImportError:
        return "(PyTorch, h5py or numpy missing: not measured)"
    torch.set_num_threads(os.cpu_count() or 1)
    ds = h5py.File(os.path.join(out, "data", "test.h5"), "r")
    train_idx = [int(i) for i in np.where(ds["split"][:] == 0)[0]]
    x = torch.from_numpy(ds["hfcf"][train_idx].astype(np.float32) / 255.0)[:, None]
    mask = torch.from_numpy(ds["mask"][train_idx] > 0)
    cells, shift = {}, {}  # shift: (seed, frequency) -> eval / training mean z^2
    for seed, k, freq, net, lo, hi in each_last_snapshot(out, seeds):
        tn = torch.from_numpy(ds["n_star"][train_idx][:, k])
        td = torch.from_numpy(ds["d_star"][train_idx][:, k])
        mean_z2 = {}
        for mode in ("eval", "train", "recomputed"):
            if mode == "recomputed":
                # As SWA does (torch.optim.swa_utils.update_bn): the running statistics replaced by the
                # plain average of the batch statistics over one pass of the training split.
                for bn in net.modules():
                    if isinstance(bn, torch.nn.modules.batchnorm._BatchNorm):
                        bn.reset_running_stats()
                        bn.momentum = None
                net.train()
                with torch.no_grad():
                    for b in range(0, len(train_idx), batch):
                        net(x[b:b + batch])
            net.train(mode == "train")
            torch.manual_seed(seed)
            order = torch.randperm(len(train_idx))
            z2 = []
            with torch.no_grad():
                for b in range(0, len(order), batch):
                    sel = order[b:b + batch]
                    y = net(x[sel])
                    n, d = y[:, 0], y[:, 1]
                    log_s2 = bound_log_variance(y[:, 2:4], lo, hi)
                    across = ((n - tn[sel]) * d - (d - td[sel]) * n) * torch.rsqrt(n * n + d * d + 2e-12)
                    w_n, w_d = d * d + 1e-12, n * n + 1e-12
                    s2 = (w_n * log_s2[:, 0].exp() + w_d * log_s2[:, 1].exp()) / (w_n + w_d)
                    m = mask[sel]
                    z2.append((across[m] ** 2 / s2[m]).double())
            z2 = torch.cat(z2)
            for key, v in (("mean", z2.mean()), ("median", z2.median()), ("cov", (z2 < 1).double().mean())):
                cells.setdefault((freq, mode, key), []).append(v.item())
            mean_z2[mode] = z2.mean().item()
        shift[(seed, freq)] = mean_z2["eval"] / mean_z2["train"]
    if not cells:
        return "(no snapshots of ours: not measured)"
    # What undoing the shift would give where it matters, the ensemble on the test split: its s2_phi times
    # each seed's eval / training ratio of the mean z^2 (a variance that eval mode widens by 1 / ratio).
    for seed in seeds:
        pred = test_prediction(out, seed, "ours-raw")
        if pred is None:
            continue
        for k, freq in enumerate(FREQS):
            if (seed, freq) not in shift:
                continue
            e, _, total, _ = prediction_phase_variances(pred, os.path.join(out, "data", "test.h5"), k)
            cells.setdefault((freq, "test", "raw"), []).append(float(np.mean(np.abs(e) < np.sqrt(total))))
            cells.setdefault((freq, "test", "undone"), []).append(
                float(np.mean(np.abs(e) < np.sqrt(shift[(seed, freq)] * total))))
    rows = ["| frequency | mean z^2, eval mode | mean z^2, training mode | eval / training | median z^2, eval "
            "(Gaussian: 0.455) | median z^2, training | 1-sigma coverage, eval (Gaussian: 0.683) | 1-sigma coverage, "
            "training | test split, ensemble: raw 1-sigma coverage | ... with s2_phi x (eval / training) | "
            "mean z^2, eval mode, running statistics recomputed | 1-sigma coverage, recomputed |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for freq in FREQS:
        if (freq, "eval", "mean") not in cells:
            continue
        rows.append(f"| {freq} | " + " | ".join([
            stats(cells[(freq, "eval", "mean")], "{:.3f}"), stats(cells[(freq, "train", "mean")], "{:.3f}"),
            stats([v for (_, f), v in sorted(shift.items()) if f == freq], "{:.2f}"),
            stats(cells[(freq, "eval", "median")], "{:.3f}"),
            stats(cells[(freq, "train", "median")], "{:.3f}"), stats(cells[(freq, "eval", "cov")], "{:.3f}"),
            stats(cells[(freq, "train", "cov")], "{:.3f}"), stats(cells.get((freq, "test", "raw"), []), "{:.3f}"),
            stats(cells.get((freq, "test", "undone"), []), "{:.3f}"),
            stats(cells[(freq, "recomputed", "mean")], "{:.3f}"), stats(cells[(freq, "recomputed", "cov")], "{:.3f}")
        ]) + " |")
    return "\n".join(rows)


def run_values(out, key):
    """The values of one key of every run's run.json, joined."""
    values = set()
    for path in glob.glob(os.path.join(out, "runs", "s*", "*", "run.json")):
        values.add(str(json.load(open(path)).get(key, "?")))
    return values


def precision_of(out):
    return ", ".join(sorted(run_values(out, "precision")))


def epochs_of(path):
    """The epoch records of a run's metrics.jsonl."""
    return [json.loads(line) for line in open(path) if line.strip()]


def training_minutes(out, recipes=None):
    """Minutes of training of the networks (of the recipes given, else all): the sum of their epochs' seconds."""
    total = 0.0
    for pattern in [f"{r}-*" for r in recipes] if recipes else ["*"]:
        for path in glob.glob(os.path.join(out, "runs", "s*", pattern, "metrics.jsonl")):
            total += sum(d["seconds"] for d in epochs_of(path))
    return total / 60


def training_wall_minutes(out):
    """Minutes of wall time of every network's training: its train.log from the first line to the last (a
    network resumed in a later invocation counts the time between the two as well, so this errs high)."""
    import datetime
    total = 0.0
    for path in glob.glob(os.path.join(out, "runs", "s*", "*", "train.log")):
        stamps = [datetime.datetime.strptime(line[1:24], "%Y-%m-%d %H:%M:%S.%f")
                  for line in open(path) if line.startswith("[20")]
        if stamps:
            total += (stamps[-1] - stamps[0]).total_seconds()
    return total / 60


def learning_curves(out, epochs):
    """Validation MSE of each network kind at a few epochs, mean over seeds: every 8 epochs from the 4th up to
    the longest network's last, and ours' last (epochs)."""
    longest = max((epochs_of(path)[-1]["epoch"] for path in glob.glob(os.path.join(out, "runs", "s*", "*",
                                                                                   "metrics.jsonl"))), default=epochs)
    curve_epochs = sorted({*range(4, longest + 1, 8), epochs, longest})
    lines = ["| network | " + " | ".join(f"epoch {e}" for e in curve_epochs) + " |",
             "|---|" + "---|" * len(curve_epochs)]
    names = [f"{k}-{f}" for f in FREQS for k in ("ours", "unet", "article")] + \
            [f"{name}-{FREQS[k]}" for _, name, f in LEVERS for k in range(3) if changes(f, k)]
    for name in names:
        per_epoch = {e: [] for e in curve_epochs}
        for path in sorted(glob.glob(os.path.join(out, "runs", "s*", name, "metrics.jsonl"))):
            for line in open(path):
                row = json.loads(line)
                if row["epoch"] in per_epoch:
                    per_epoch[row["epoch"]].append(row["val_mse"])
        if not any(per_epoch.values()):
            continue
        lines.append(f"| {name} | " + " | ".join(stats(per_epoch[e], "{:.5f}") for e in curve_epochs) + " |")
    return "\n".join(lines)


def near_edges(ds, idx, edge_px):
    """Per scene of dataset ds in idx, the pixels within edge_px of an edge: an object's outline or the mask's."""
    import numpy as np
    from scipy import ndimage
    mask = ds["mask"][idx] > 0
    obj = ds["truth/object_id"][idx].astype(int)
    near = np.zeros_like(mask)
    for i in range(len(idx)):
        edge = (ndimage.morphological_gradient(obj[i], size=3) > 0) | \
               (ndimage.morphological_gradient(mask[i].astype(int), size=3) > 0)
        near[i] = ndimage.distance_transform_edt(~edge) < edge_px
    return near


EDGE_VARIANCE_ROWS = [("ours, high", "ours-raw", 0), ("ours, mid", "ours-raw", 1), ("ours, low", "ours-raw", 2)]


def variance_near_edges(out, seeds, edge_px=2):
    """Does the variance head single out the pixels near edges, where the error is largest?

    Per frequency, on the test split over the composite mask (the pixels of phase_variances): the share of the
    pixels within edge_px of an edge, their share of the summed squared wrapped error, the ratio near / elsewhere
    of the median e^2 and of the median s2_phi (total; equal ratios: the variance follows the error's rise), and
    the raw 1-sigma coverage |e| < s_phi near edges and elsewhere."""
    if note := missing("h5py", "numpy", "scipy"):
        return note
    import h5py
    import numpy as np
    data = os.path.join(out, "data", "test.h5")
    rows = [f"| network, frequency | pixels within {edge_px} px of an edge | their share of the summed e^2 | "
            "median e^2, near / elsewhere | median s2_phi, near / elsewhere | 1-sigma coverage near edges | "
            "elsewhere |", "|---|---|---|---|---|---|---|"]
    with h5py.File(data, "r") as ds:
        for label, name, k in EDGE_VARIANCE_ROWS:
            cells = {c: [] for c in ("share", "e2_share", "e2_ratio", "s2_ratio", "cov_near", "cov_far")}
            for pred in filter(None, (test_prediction(out, seed, name) for seed in seeds)):
                e, _, total, where = prediction_phase_variances(pred, data, k)
                with h5py.File(pred, "r") as f:
                    idx = list(f["scene_index"][:])
                near = near_edges(ds, idx, edge_px).ravel()[where]
                e2, inside = e * e, np.abs(e) < np.sqrt(total)
                cells["share"].append(near.mean())
                cells["e2_share"].append(e2[near].sum() / e2.sum())
                cells["e2_ratio"].append(np.median(e2[near]) / np.median(e2[~near]))
                cells["s2_ratio"].append(np.median(total[near]) / np.median(total[~near]))
                cells["cov_near"].append(inside[near].mean())
                cells["cov_far"].append(inside[~near].mean())
            if cells["share"]:
                rows.append(f"| {label} | " + " | ".join(stats(cells[c], fmt) for c, fmt in (
                    ("share", "{:.3f}"), ("e2_share", "{:.2f}"), ("e2_ratio", "{:.1f}x"), ("s2_ratio", "{:.1f}x"),
                    ("cov_near", "{:.3f}"), ("cov_far", "{:.3f}"))) + " |")
    return "\n".join(rows)


def order_error_location(out, seeds, edge_px=2):
    """Where the fringe-order errors are: within edge_px of an object's or the mask's edge, or inside.

    From the predictions on the test split (final order errors: |absolute phase - truth| > pi at the
    high frequency; the mid column: the same at the mid frequency, an error of the low-to-mid step)."""
    if note := missing("h5py", "numpy", "scipy"):
        return note
    import h5py
    import numpy as np
    ds = h5py.File(os.path.join(out, "data", "test.h5"), "r")
    rows = [f"| method | pixels within {edge_px} px of an edge | order errors there (%) | order errors elsewhere (%) "
            "| share of all order errors near edges | mid-frequency order errors (%) |",
            "|---|---|---|---|---|---|"]
    for label, name in [("ours, ensemble", "ours-raw"), ("enhanced U-Net", "unet")]:
        cells = {k: [] for k in ("near", "rate_near", "rate_far", "share", "mid")}
        for f, idx in seed_predictions(out, seeds, name):
            truth = ds["truth/phase"][idx]
            mask = ds["mask"][idx] > 0
            near = near_edges(ds, idx, edge_px)
            pa = f["phase_abs"][:]
            ok = mask & np.isfinite(truth[:, 0])
            err = (np.abs(pa[:, 0] - truth[:, 0]) > np.pi) & ok
            okm = mask & np.isfinite(truth[:, 1])
            cells["near"].append((near & ok).sum() / ok.sum())
            cells["rate_near"].append(100 * err[near & ok].mean())
            cells["rate_far"].append(100 * err[~near & ok].mean())
            cells["share"].append(err[near].sum() / max(1, err.sum()))
            cells["mid"].append(100 * ((np.abs(pa[:, 1] - truth[:, 1]) > np.pi) & okm).sum() / okm.sum())
        if not cells["near"]:
            continue
        rows.append(f"| {label} | " + " | ".join([
            stats(cells["near"], "{:.3f}"), stats(cells["rate_near"], "{:.2f}"), stats(cells["rate_far"], "{:.2f}"),
            stats(cells["share"], "{:.2f}"), stats(cells["mid"], "{:.2f}")]) + " |")
    return "\n".join(rows)


BUDGET_ROWS = [("ours, ensemble", "ours-raw"), ("ours, last 2 snapshots", "ours-last2"), ("enhanced U-Net", "unet"),
               ("article recipe, ensemble", "article-raw")]


def budget_table(runs):
    """The same figures for each run of the benchmark given: (label, reports) pairs."""
    lines = ["| run | method | wrapped MAE high (rad) | ... / label floor | order errors (%) | height MAE (mm) | "
             "Spearman high | raw 1-sigma coverage high |", "|---|---|---|---|---|---|---|---|"]
    for budget, reports in runs:
        floors = per_seed(reports, lambda r: r.get("label_floor"))
        for label, name in BUDGET_ROWS:
            ms = per_seed(reports, lambda r: method(r, name))
            if not any(ms):
                continue
            lines.append(f"| {budget} | {label} | " + " | ".join([
                stats([wrapped(m, 0) for m in ms], "{:.4f}"),
                stats([wrapped(m, 0) / wrapped(f, 0) if m and f else None for m, f in zip(ms, floors)], "{:.1f}x"),
                stats([100 * get(m, "fringe_order_error_rate") if m else None for m in ms], "{:.2f}"),
                stats([get(m, "height_mae_mm") for m in ms], "{:.4f}"),
                stats([unc(m, 0, "spearman") for m in ms], "{:.3f}"),
                stats([unc(m, 0, "coverage_1sigma") for m in ms], "{:.3f}")]) + " |")
    return "\n".join(lines)


def inspection(out):
    """hsure-data inspect of the dataset the networks of OUT trained on: this benchmark's, or the lever study's."""
    for name in ("test", "demo"):
        path = os.path.join(out, "data", f"{name}.inspect.json")
        if os.path.exists(path):
            return json.load(open(path))
    sys.exit(f"accuracy_report: no data/test.inspect.json under {out}")


def budget_label(out):
    c = run_config(out, "ours-high")
    train = inspection(out).get("split", {}).get("train", "?")
    return (f"{train} training scenes x {c['train']['epochs']} epochs, ours with dropout {c['model']['dropout']:g}, "
            f"{c['loss'].get('nll_residual', 'channels')} NLL ({training_minutes(out, ['ours']):.0f} min of "
            "training of ours)")


def wrapped_second_moment(s2):
    """E[wrap(e)^2] for e ~ N(0, s2) wrapped to (-pi, pi], as hsure-eval computes it (eval::wrapped_second_moment):
    below s2 = 1 the sum over the images n = -2..2 of the integral over (-pi, pi] of theta^2 phi(theta + 2 pi n),
    above it the series pi^2/3 + 4 sum_{k <= 12} (-1)^k exp(-k^2 s2 / 2) / k^2.

    Equal to s2 while s2 << 1 and tends to pi^2 / 3 (a uniform phase) as s2 grows: the variance a wrapped
    residual can have."""
    import numpy as np
    from scipy.special import erfc
    s2 = np.asarray(s2, dtype=np.float64)
    # Below 0.05 the mass beyond +-pi (exp(-pi^2 / (2 s2)) < 1e-42) leaves the moment s2.
    out = s2.copy()
    mid = (s2 >= 0.05) & (s2 < 1)
    if mid.any():
        v = s2[mid]
        sigma = np.sqrt(v)
        m = np.zeros_like(v)
        for n in range(-2, 3):
            c = 2 * np.pi * n
            lo, hi = (c - np.pi) / sigma, (c + np.pi) / sigma
            mass = 0.5 * (erfc(lo / np.sqrt(2)) - erfc(hi / np.sqrt(2))) if n > 0 else \
                0.5 * (erfc(-hi / np.sqrt(2)) - erfc(-lo / np.sqrt(2))) if n < 0 else \
                1 - 0.5 * (erfc(-lo / np.sqrt(2)) + erfc(hi / np.sqrt(2)))
            pl, pu = np.exp(-0.5 * lo * lo) / np.sqrt(2 * np.pi), np.exp(-0.5 * hi * hi) / np.sqrt(2 * np.pi)
            m += v * (mass - (hi * pu - lo * pl)) - 2 * sigma * c * (pl - pu) + c * c * mass
        out[mid] = m
    big = s2 >= 1
    if big.any():
        k = np.arange(1, 13, dtype=np.float64)
        out[big] = np.pi ** 2 / 3 + 4 * (np.exp(-np.multiply.outer(s2[big], k ** 2) / 2) * ((-1.0) ** k / k ** 2)).sum(-1)
    return out


def doubled_root(excess, lo, v):
    """hsure-eval's scale search (fit_variance_scale), written again: the root of excess, increasing in the scale
    c, from a lower bound lo, doubled until it brackets the root and then refined; where the root lies beyond
    the scale at which every variance c v is a uniform phase's (m within 1e-40 of pi^2 / 3), that scale."""
    from scipy.optimize import brentq
    hi = lo
    while excess(hi) < 0:
        if hi * v.min() >= 200:
            return hi
        lo, hi = hi, 2 * hi
    return lo if hi == lo else brentq(excess, lo, hi)


def wrapped_scale(e, v):
    """The scale c with mean(m(c v)) = mean(e^2) (hsure-eval's fit_variance_scale: the ratio of the means). Since
    m(x) <= x, the plain ratio mean(e^2) / mean(v) is a lower bound of the root."""
    import numpy as np
    r2 = np.mean(e ** 2)
    return doubled_root(lambda c: np.mean(wrapped_second_moment(c * v)) - r2, r2 / np.mean(v), v)


def wrapped_ml_scale(e, v):
    """The scale c with mean(e^2 / m(c v)) = 1 (the Gaussian maximum likelihood, through the wrapped moment;
    hsure-eval's one scale before variance maps). Since m(x) <= x, mean(e^2 / v) is a lower bound of the root."""
    import numpy as np
    return doubled_root(lambda c: 1 - np.mean(e ** 2 / wrapped_second_moment(c * v)), np.mean(e ** 2 / v), v)


def variance_map(e, v, bins, scale=wrapped_scale):
    """hsure-eval's variance map, written again here from docs/metrics.md as a check of the C++: (knots,
    scales). Equal-count bins of v, a wrapped scale per bin, adjacent bins pooled and refitted while the
    calibrated variance c v would fall from one bin's knot (its mean v) to the next."""
    import numpy as np
    o = np.argsort(v, kind="stable")
    e, v = e[o], v[o]
    n = len(v)
    edge = [b * n // bins for b in range(bins + 1)]
    knot = [v[edge[b]:edge[b + 1]].mean() for b in range(bins)]
    blocks = []  # [first bin, last bin, scale]
    for b in range(bins):
        blocks.append([b, b, scale(e[edge[b]:edge[b + 1]], v[edge[b]:edge[b + 1]])])
        while len(blocks) > 1 and blocks[-2][2] * knot[blocks[-2][1]] > blocks[-1][2] * knot[blocks[-1][0]]:
            first, last = blocks[-2][0], blocks[-1][1]
            blocks[-2:] = [[first, last, scale(e[edge[first]:edge[last + 1]], v[edge[first]:edge[last + 1]])]]
    scales = [c for first, last, c in blocks for _ in range(first, last + 1)]
    return np.array(knot), np.array(scales)


def apply_map(m, v):
    import numpy as np
    knots, scales = m
    return v * np.exp(np.interp(np.log(v), np.log(knots), np.log(scales)))


MAP_BINS = (1, 10, 20, 40)
STEP_WINDOWS = (3, 5, 7)


def height_step(h, m, window):
    """hsure's height step g (fpp::height_step_mm), written again here: per pixel the largest |height
    difference| between two 4-neighbours both in the mask m, over the window x window neighbourhood; h and m
    stacks of images."""
    import numpy as np
    from scipy.ndimage import maximum_filter
    step = np.zeros(h.shape, np.float32)
    for axis in (1, 2):
        a, b = [slice(None)] * 3, [slice(None)] * 3
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        with np.errstate(invalid="ignore"):
            d = np.abs(h[a] - h[b])
        d = np.where(m[a] & m[b] & np.isfinite(d), d, 0)
        step[a] = np.maximum(step[a], d)
        step[b] = np.maximum(step[b], d)
    return maximum_filter(step, size=(1, window, window), mode="constant", cval=0)


def fit_height_step(e, v, g):
    """The height-step model by maximum likelihood, fitted here with scipy's BFGS (hsure-eval: Newton steps):
    (a, b, c, g0) of log s2' = a + b log v + c log(g + g0), g0 the median g."""
    import numpy as np
    from scipy.optimize import minimize
    g0 = np.sort(g)[len(g) // 2]
    g0 = g0 if g0 > 0 else g.mean()
    x = np.stack([np.ones_like(v), np.log(v), np.log(g + g0)], 1)
    r2 = e ** 2
    w = minimize(lambda w: np.mean(r2 * np.exp(-(x @ w)) + x @ w), np.array([np.log(np.mean(r2 / v)), 1.0, 0.0]),
                 jac=lambda w: x.T @ (1 - r2 * np.exp(-(x @ w))) / len(r2), method="BFGS").x
    return w, g0


def apply_height_step(model, v, g):
    import numpy as np
    w, g0 = model
    t = w[0] + w[1] * np.log(v) + w[2] * np.log(g + g0)
    return np.exp(np.clip(t, np.log(1e-30), np.log(1e4)))


def recalibration_probe(out, seeds):
    """Variants of the variance recalibration, fitted on the recalibration set and judged on the test split: Spearman,
    ENCE, 1-/2-sigma coverage and the excess kurtosis of r / sigma of ours from its raw predictions.

    scale: one scale for every pixel by the maximum likelihood, c with mean(r^2 / m(c s2)) = 1 (m the
    wrapped second moment), sigma = sqrt(m(c s2)); what hsure-eval fitted before variance maps. power: s2' =
    c (s2 / g)^b (g the geometric mean of s2 on val), c and b by maximum likelihood (the NLL is convex in b; c
    then has a closed form). mapml: a 20-bin variance map whose bins take the maximum-likelihood scale. map B:
    the variance map over B bins on the raw variance (B = 20: hsure-eval's before the height-step model; B = 1
    one scale, the ratio of the means). step W: the height-step model alone with a W x W window; step W + map:
    then the 20-bin variance map (W = 5: hsure-eval's recalibration, written again here). Every variant is
    fitted on the recalibration set, as hsure-eval's in this benchmark; the last row fits hsure-eval's on the
    val split instead."""
    try:
        import h5py
        import numpy as np
        from scipy.optimize import minimize_scalar
        from scipy.stats import spearmanr
    except ImportError:
        return "(h5py, numpy or scipy missing: no probe)"
    def pixels(path, dataset="test"):
        ds = h5py.File(os.path.join(out, "data", f"{dataset}.h5"), "r")
        f = h5py.File(path, "r")
        idx = list(f["scene_index"][:])
        truth, mask = ds["truth/phase"][idx], ds["mask"][idx] > 0
        pw, s2 = f["phase_wrapped"][:], f["s2_phi"][:]
        steps = {w: height_step(f["height_mm"][:], f["mask_pred"][:] > 0, w) for w in STEP_WINDOWS}
        res = []
        for i in range(3):
            e = np.angle(np.exp(1j * (pw[:, i] - truth[:, i])))
            ok = mask & np.isfinite(truth[:, i]) & (s2[:, i] > 0)
            res.append((e[ok].astype(np.float64), s2[:, i][ok].astype(np.float64),
                        {w: g[ok].astype(np.float64) for w, g in steps.items()}))
        return res

    def ence(e, v, bins=10):
        o = np.argsort(v, kind="stable")
        return float(np.mean([abs(np.sqrt(vb.mean()) - np.sqrt((eb ** 2).mean())) / np.sqrt(vb.mean())
                              for vb, eb in zip(np.array_split(v[o], bins), np.array_split(e[o], bins))]))

    def cover(e, v, k):
        return float(np.mean(np.abs(e) <= k * np.sqrt(v)))

    def kurtosis(e, v):
        z = e / np.sqrt(v)
        return float(np.mean(z ** 4) / np.mean(z ** 2) ** 2 - 3)

    variants = (["scale", "power", "mapml"] + [f"map{b}" for b in MAP_BINS] + ["step5"] +
                [f"step{w}map" for w in STEP_WINDOWS] + ["step5mapval"])
    metrics = ("spearman", "ence", "c1", "c2", "kurt")
    cells = {(v, f, m): [] for v in variants for f in range(3) for m in metrics}
    exponents = {f: [] for f in range(3)}
    for seed in seeds:
        paths = [os.path.join(out, "pred", f"s{seed}", name) for name in
                 ("recalset-ours-raw.h5", "ours-val.h5", "test-ours-raw.h5")]
        if not all(os.path.exists(path) for path in paths):
            continue
        fit_set, val, test = pixels(paths[0], "recal"), pixels(paths[1]), pixels(paths[2])
        for f in range(3):
            (ev, vv, gv), (et, vt, gt) = fit_set[f], test[f]
            g = np.exp(np.mean(np.log(vv)))
            lv = np.log(vv / g)
            b = minimize_scalar(lambda b: np.mean(b * lv) + np.log(np.mean(ev ** 2 * np.exp(-b * lv))),
                                bounds=(0.0, 4.0), method="bounded").x
            c = np.mean(ev ** 2 * np.exp(-b * lv))
            exponents[f].append(b)
            judged = {"scale": wrapped_second_moment(wrapped_ml_scale(ev, vv) * vt), "power": c * (vt / g) ** b,
                      "mapml": wrapped_second_moment(apply_map(variance_map(ev, vv, 20, wrapped_ml_scale), vt))}
            for bins in MAP_BINS:
                judged[f"map{bins}"] = wrapped_second_moment(apply_map(variance_map(ev, vv, bins), vt))
            for w in STEP_WINDOWS:
                model = fit_height_step(ev, vv, gv[w])
                sv, st = apply_height_step(model, vv, gv[w]), apply_height_step(model, vt, gt[w])
                if w == 5:
                    judged["step5"] = wrapped_second_moment(st)
                judged[f"step{w}map"] = wrapped_second_moment(apply_map(variance_map(ev, sv, 20), st))
            e_val, v_val, g_val = val[f]
            model = fit_height_step(e_val, v_val, g_val[5])
            judged["step5mapval"] = wrapped_second_moment(apply_map(
                variance_map(e_val, apply_height_step(model, v_val, g_val[5]), 20), apply_height_step(model, vt, gt[5])))
            for variant, v in judged.items():
                cells[(variant, f, "spearman")].append(float(spearmanr(v, np.abs(et)).correlation))
                cells[(variant, f, "ence")].append(ence(et, v))
                cells[(variant, f, "c1")].append(cover(et, v, 1))
                cells[(variant, f, "c2")].append(cover(et, v, 2))
                cells[(variant, f, "kurt")].append(kurtosis(et, v))
    if not exponents[0]:
        return "(no val and test predictions of ours)"
    lines = ["| recalibration (fitted on the recalibration set) | frequency | Spearman | ENCE | 1-sigma coverage | 2-sigma coverage "
             "| excess kurtosis of r / sigma | ENCE lower than the maximum-likelihood scale's |",
             "|---|---|---|---|---|---|---|---|"]
    names = {"scale": "one scale, maximum likelihood (hsure-eval before variance maps)",
             "power": "power law c (s2/g)^b, maximum likelihood",
             "mapml": "variance map, 20 bins, each bin's scale by maximum likelihood",
             "step5": "height-step model alone (5 x 5 window), maximum likelihood"}
    for bins in MAP_BINS:
        names[f"map{bins}"] = ((f"variance map, {bins} bins" if bins > 1 else
                                "one scale, ratio of the means (`--recalibration-bins 1`)") +
                               (" (hsure-eval before the height-step model)" if bins == 20 else ""))
    for w in STEP_WINDOWS:
        names[f"step{w}map"] = (f"height-step model ({w} x {w} window), then the 20-bin variance map" +
                                (" (hsure-eval)" if w == 5 else ""))
    names["step5mapval"] = "height-step model (5 x 5), then the 20-bin variance map, fitted on the val split"
    for variant in variants:
        for f in range(3):
            better = sum(a < b for a, b in zip(cells[(variant, f, "ence")], cells[("scale", f, "ence")]))
            extra = f", b = {stats(exponents[f], '{:.2f}')}" if variant == "power" else ""
            lines.append(f"| {names[variant]}{extra} | {FREQS[f]} | " + " | ".join(
                stats(cells[(variant, f, m)], "{:.3f}" if m != "kurt" else "{:.1f}") for m in metrics) +
                (f" | {better} of {len(cells[('scale', f, 'ence')])} seeds |" if variant != "scale" else " | - |"))
    return "\n".join(lines)


def scenes_needed(out, seeds):
    """Per frequency, how precisely a set of scenes pins a recalibration: the 1-sigma coverage of the
    recalibrated intervals (hsure-eval's fit, from the runs' recalibration.json) scene by scene on the
    recalibration set, its spread over the scenes and the standard error it gives the coverage of a set of 18 scenes (the
    val split) and of the recalibration set; beside them the test split's coverage under intervals fitted
    here, the same way, on the val split and on the recalibration set."""
    missing_modules = missing("h5py", "numpy", "scipy")
    if missing_modules:
        return missing_modules
    import h5py
    import numpy as np
    p1 = 0.682689492137
    recal_inspect = os.path.join(out, "data", "recal.inspect.json")
    if not os.path.exists(recal_inspect):
        return "(no recalibration set)"
    n_recal = json.load(open(recal_inspect))["scenes"]
    cells = {(f, k): [] for f in range(3) for k in ("sd", "se18", "sen", "val", "recal", "half")}
    def fitted_coverage(fit, judged, k):
        """The 1-sigma interval coverage on `judged` (e, s2, g, ok) of frequency k of the recalibration fitted
        here on `fit` (the same)."""
        ef, vf, gf, okf = fit
        sel = okf[:, k] & (vf[:, k] > 0)
        mf = fit_height_step(ef[:, k][sel].astype(np.float64), vf[:, k][sel].astype(np.float64),
                             gf[sel].astype(np.float64))
        zf = np.quantile(np.abs(ef[:, k][sel]) / np.sqrt(apply_height_step(mf, vf[:, k][sel], gf[sel])), p1)
        ej, vj, gj, okj = judged
        sel = okj[:, k] & (vj[:, k] > 0)
        return float(np.mean(np.abs(ej[:, k][sel]) <= zf * np.sqrt(apply_height_step(mf, vj[:, k][sel], gj[sel]))))

    for seed in seeds:
        pred = os.path.join(out, "pred", f"s{seed}")
        paths = {name: os.path.join(pred, f"{name}.h5") for name in ("ours-val", "recalset-ours-raw", "test-ours-raw")}
        if not all(os.path.exists(p) for p in paths.values()):
            continue
        sets = {}
        for name, dataset in (("ours-val", "test"), ("recalset-ours-raw", "recal"), ("test-ours-raw", "test")):
            ds = h5py.File(os.path.join(out, "data", f"{dataset}.h5"), "r")
            f = h5py.File(paths[name], "r")
            idx = list(f["scene_index"][:])
            truth, mask = ds["truth/phase"][idx], ds["mask"][idx] > 0
            g = height_step(f["height_mm"][:], f["mask_pred"][:] > 0, 5)
            e = np.angle(np.exp(1j * (f["phase_wrapped"][:] - truth)))
            sets[name] = (e, f["s2_phi"][:], g, mask[:, None] & np.isfinite(truth))
        # The spread over the scenes of the larger set, the recalibration set's.
        e, s2, g, ok = sets["recalset-ours-raw"]
        for k, freq in enumerate(FREQS):
            fit = json.load(open(os.path.join(out, "runs", f"s{seed}", f"ours-{freq}", "recalibration.json")))
            fit = next(x for x in fit["fits"] if x["fitted_for"]["mc_passes"] == 0 and
                       len(x["fitted_for"]["snapshot_files"]) == 4)
            hs, iv = fit["height_step"], fit["interval"]
            model = (np.array([hs["a"], hs["b"], hs["c"]]), hs["g0_mm"])
            z1 = np.interp(p1, iv["levels"], iv["z"])
            inside = np.abs(e[:, k]) <= z1 * np.sqrt(apply_height_step(model, s2[:, k], g))
            okk = ok[:, k] & (s2[:, k] > 0)
            per_scene = [inside[i][okk[i]].mean() for i in range(len(inside)) if okk[i].any()]
            cells[(k, "sd")].append(float(np.std(per_scene)))
            cells[(k, "se18")].append(float(np.std(per_scene) / np.sqrt(18)))
            cells[(k, "sen")].append(float(np.std(per_scene) / np.sqrt(n_recal)))
            recal = sets["recalset-ours-raw"]
            cells[(k, "val")].append(fitted_coverage(sets["ours-val"], sets["test-ours-raw"], k))
            cells[(k, "recal")].append(fitted_coverage(recal, sets["test-ours-raw"], k))
            cells[(k, "half")].append(fitted_coverage(tuple(x[0::2] for x in recal), tuple(x[1::2] for x in recal), k))
    if not cells[(0, "sd")]:
        return "(no predictions on the val split, the recalibration set and the test split)"
    lines = ["| frequency | 1-sigma coverage of the recalibrated intervals, spread over the recalibration set's "
             f"scenes (sd) | its standard error over 18 scenes | over {n_recal} scenes | test split: intervals fitted on "
             f"the val split (18 scenes) | fitted on the recalibration set ({n_recal} scenes) | the recalibration "
             f"set's odd scenes ({n_recal // 2}), fitted on its even ones |",
             "|---|---|---|---|---|---|---|"]
    for k in range(3):
        lines.append(f"| {FREQS[k]} | " + " | ".join(stats(cells[(k, key)], "{:.3f}")
                                               for key in ("sd", "se18", "sen", "val", "recal", "half")) + " |")
    return "\n".join(lines)


def at_snapshots(out, seed, recipe, key, freq="high"):
    """The run's metrics.jsonl value of key at each of its snapshots' epochs, in snapshot order."""
    import yaml
    run = os.path.join(out, "runs", f"s{seed}", f"{recipe}-{freq}")
    epochs = yaml.safe_load(open(os.path.join(run, "config.yaml")))["train"]["snapshots"]
    by_epoch = {d["epoch"]: d[key] for d in epochs_of(os.path.join(run, "metrics.jsonl"))}
    return [by_epoch[e] for e in epochs]


def val_picked_snapshot(out, seed, recipe, freq="high"):
    """1-based index of the run's snapshot with the lowest validation loss (metrics.jsonl at its epoch)."""
    val = at_snapshots(out, seed, recipe, "val_loss", freq)
    return 1 + val.index(min(val))


def snapshot_weighting_text(out, test, inspect):
    """Why the snapshots are not weighted by their validation NLL, from this run's metrics.jsonl and snapshots."""
    gaps, spreads, same = [], [], []
    for seed in sorted(test):
        nll = at_snapshots(out, seed, "ours", "val_nll")
        at = sorted(nll)
        gaps.append(at[1] - at[0])
        spreads.append(at[-1] - at[0])
        same.append(1 + nll.index(at[0]) == val_picked_snapshot(out, seed, "ours"))
    split = inspect.get("split", {})
    n = split.get("val", 0) * inspect["height"] * inspect["width"] * inspect.get("mask_fraction", 1.0)
    # How each later snapshot compares with the one before (high-frequency wrapped MAE, per seed).
    falls, last_best = [], []
    for r in test.values():
        w = [wrapped(method(r, f"ours-only{k}"), 0) for k in range(1, 5)]
        if all(x is not None for x in w):
            falls.append(all(b < a for a, b in zip(w, w[1:])))
            last_best.append(w[-1] == min(w))
    improving = (f"alone, the last snapshot has the lowest high-frequency wrapped MAE on {sum(last_best)} of "
                 f"{len(last_best)} seeds, and it falls from each snapshot to the next on {sum(falls)} of "
                 f"{len(falls)} (the snapshot table)")
    return ("- Snapshot weighting by validation NLL: not implemented, because on a validation split of this size it "
            "is a selection. Weights in proportion to each snapshot's likelihood on val (Bayesian model averaging) "
            f"are exp(-n x mean NLL) over its n of about {n:,.0f} pixels, and the high-frequency snapshots' mean "
            f"validation NLL differ by {min(spreads):.3f}-{max(spreads):.3f} nat between the best and the worst "
            f"(their metrics.jsonl; the best and the next by {min(gaps):.4f} nat or more), so the weights differ by "
            f"a factor of e^-{n * min(gaps):.0f} or more: nearly all of it goes to the snapshot of lowest validation "
            f"NLL (on {sum(same)} of {len(same)} seeds also the one of lowest validation loss, which is compared "
            "with the ensemble in the targets table, \"the ensemble against the high-frequency snapshot with the "
            "lowest validation loss\"). A softer weighting needs a temperature fitted on yet another held-out set. "
            "Snapshot selection was measured instead (the ensemble of the last 2 snapshots, `hsure-infer measure "
            f"--snapshots 2`, in the tables above); {improving}.")


def verdict(oks):
    """A claim or target judged per seed: it holds only if it holds on every seed; either way, on how many."""
    oks = [bool(x) for x in oks]
    held = f"{sum(oks)} of {len(oks)} seeds"
    return f"holds ({held})" if oks and all(oks) else f"does not hold (holds on {held})"


def targets(reports, recipe, out_dir=None):
    """The targets of the accuracy benchmark, per seed, for one recipe's predictions (ensemble unless stated):
    RECIPE-raw and RECIPE its raw and recalibrated ensembles, RECIPE-onlyK its snapshots alone, RECIPE-last2 the
    ensemble of its last two and RECIPE-FREQUENCY its runs."""
    rs = [r for _, r in sorted(reports.items())]
    ens = [method(r, f"{recipe}-raw") for r in rs]
    cal = [method(r, recipe) for r in rs]
    snapshots = [[method(r, f"{recipe}-only{k}") for k in range(1, 5)] for r in rs]
    floors = [r.get("label_floor") for r in rs]
    out = []

    def line(target, oks, figures):
        out.append(f"| {target} | {verdict(oks)} | {figures} |")

    def within(values, lo, hi):
        return all(v is not None and lo <= v <= hi for v in values)

    def show(v, fmt):
        return "n/a" if v is None else fmt.format(v)

    def trio(ms, key, fmt, kind="phi"):
        return "; ".join("/".join(show(unc(m, f, key, kind), fmt) for f in range(3)) for m in ms)

    unets = [method(r, "unet") for r in rs]
    if all(unets):
        ratio = [get(u, "height_mae_mm") / get(e, "height_mae_mm") for u, e in zip(unets, ens)]
        line("ensemble height MAE below the enhanced U-Net's (same data, budget, seed)", [x > 1 for x in ratio],
             "U-Net / ensemble per seed: " + ", ".join(f"{x:.2f}" for x in ratio))
        mean = sum(get(u, "height_mae_mm") for u in unets) / sum(get(e, "height_mae_mm") for e in ens)
        out.append(f"| ... and at least 1.2x lower on the mean over seeds (the article: 1.8x) | "
                   f"{'holds' if mean >= 1.2 else 'does not hold'} (on the mean) | mean U-Net / mean ensemble = "
                   f"{mean:.2f} |")
    last2 = [method(r, f"{recipe}-last2") for r in rs]
    precision = [method(r, f"{recipe}-precision") for r in rs]
    against_snapshots = [("the ensemble no worse than its best single snapshot", ens)]
    if all(last2):
        against_snapshots.append(("... the ensemble of the last 2 snapshots instead", last2))
    if all(precision):
        against_snapshots.append(("... the ensemble weighted by precision instead (`--ensemble-weights precision`)",
                                  precision))
    for claim, ms in against_snapshots:
        for what, key in [("height MAE", lambda m: get(m, "height_mae_mm")),
                          ("wrapped MAE high", lambda m: wrapped(m, 0))]:
            ratio = [key(e) / best_snapshot(r, key, recipe) for e, r in zip(ms, rs)]
            line(f"{claim} ({what})", [x <= 1 for x in ratio],
                 "ensemble / best snapshot per seed: " + ", ".join(f"{x:.3f}" for x in ratio))
    if out_dir:
        ratio = []
        for seed in sorted(reports):
            ens_rest = order_free_height(out_dir, seed, f"{recipe}-raw")
            best_rest = best_order_free_snapshot(out_dir, seed, recipe)
            if ens_rest and best_rest:
                ratio.append(ens_rest[0] / best_rest)
        if ratio:
            ok = [x <= 1 for x in ratio]
            out.append("| (not a target) ... the height MAE over the pixels without an order error (the snapshot "
                       f"table's last columns) | no worse on {sum(ok)} of {len(ok)} seeds | ensemble / best "
                       "snapshot per seed: " + ", ".join(f"{x:.3f}" for x in ratio) + " |")
        # The best snapshot above is picked on the test split itself, which favours it by chance (the least of
        # four correlated errors); the one a user could pick is the snapshot with the lowest validation loss.
        picks = [val_picked_snapshot(out_dir, seed, recipe) for seed, _ in sorted(reports.items())]
        ratio = [wrapped(e, 0) / wrapped(snaps[k - 1], 0) for e, snaps, k in zip(ens, snapshots, picks)]
        ok = [x <= 1 for x in ratio]
        out.append(f"| (not a target) the ensemble against the high-frequency snapshot with the lowest validation "
                   f"loss (wrapped MAE high) | no worse on {sum(ok)} of {len(ok)} seeds | ensemble / "
                   "that snapshot per seed: " + ", ".join(f"{x:.3f} (snapshot {k})" for x, k in zip(ratio, picks)) +
                   " |")
    oe = [100 * get(m, "fringe_order_error_rate") for m in ens]
    line("fringe-order error rate below 0.5%", [x < 0.5 for x in oe], "per seed: " + ", ".join(f"{x:.2f}%" for x in oe))
    probability = [m.get("order_error_probability") if m else None for m in ens]
    if all(p and p.get("unflagged_rate") is not None for p in probability):
        kept = [100 * p["unflagged_rate"] for p in probability]
        out.append("| (not a target) ... over the pixels kept after masking those with p_order_error > 0.5 (the "
                   f"map hsure-infer writes) | below 0.5% on {sum(x < 0.5 for x in kept)} of {len(kept)} seeds | "
                   "per seed: " + ", ".join(f"{x:.2f}% ({100 * p['flagged']:.2f}% of the pixels masked)"
                                            for x, p in zip(kept, probability)) + " |")
    fl = [wrapped(m, 0) / wrapped(fm, 0) for m, fm in zip(ens, floors)]
    line("high-frequency wrapped MAE at most 5x the PSP label floor", [x <= 5 for x in fl],
         "ratio per seed: " + ", ".join(f"{x:.1f}x" for x in fl))
    for label, ms in [("the raw s_phi", ens), ("the recalibrated s_phi (height-step model and variance map)", cal)]:
        sp = [[unc(m, f, "spearman") for f in range(3)] for m in ms]
        line(f"Spearman(s_phi, |error|) >= 0.3 on every frequency, {label}", [within(x, 0.3, 1) for x in sp],
             "per seed (high/mid/low): " + trio(ms, "spearman", "{:.2f}"))
    c1 = [[unc(m, f, "coverage_1sigma") for f in range(3)] for m in ens]
    line("raw 1-sigma coverage within 0.55-0.80", [within(c, 0.55, 0.80) for c in c1],
         "per seed: " + trio(ens, "coverage_1sigma", "{:.2f}"))
    if all(precision):
        c1 = [[unc(m, f, "coverage_1sigma") for f in range(3)] for m in precision]
        line("... the ensemble weighted by precision instead", [within(c, 0.55, 0.80) for c in c1],
             "per seed: " + trio(precision, "coverage_1sigma", "{:.2f}"))
    c1 = [[unc(m, f, "coverage_1sigma") for f in range(3)] for m in cal]
    line("after recalibration (height-step model and variance map): 1-sigma within 0.65-0.72",
         [within(c, 0.65, 0.72) for c in c1], "per seed: " + trio(cal, "coverage_1sigma", "{:.3f}"))
    c2 = [[unc(m, f, "coverage_2sigma") for f in range(3)] for m in cal]
    line("after recalibration (height-step model and variance map): 2-sigma within 0.93-0.97",
         [within(c, 0.93, 0.97) for c in c2], "per seed: " + trio(cal, "coverage_2sigma", "{:.3f}"))
    kind = "phi_interval_recalibrated"
    i1 = [[unc(m, f, "coverage_1sigma", kind) for f in range(3)] for m in cal]
    line("after recalibration (recalibrated intervals): 1-sigma within 0.65-0.72",
         [within(c, 0.65, 0.72) for c in i1], "per seed: " + trio(cal, "coverage_1sigma", "{:.3f}", kind))
    i2 = [[unc(m, f, "coverage_2sigma", kind) for f in range(3)] for m in cal]
    line("after recalibration (recalibrated intervals): 2-sigma within 0.93-0.97",
         [within(c, 0.93, 0.97) for c in i2], "per seed: " + trio(cal, "coverage_2sigma", "{:.3f}", kind))
    en = [[unc(m, f, "ence") for f in range(3)] for m in cal]
    line("after recalibration (height-step model and variance map): ENCE < 0.15", [within(e, 0, 0.15) for e in en],
         "per seed: " + trio(cal, "ence", "{:.3f}"))
    return "\n".join(["| target | verdict | figures |", "|---|---|---|"] + out)


def uncertainty_parts(out, seed, dataset):
    """Per frequency, from seed's raw ensemble prediction of ours on dataset ("test" or "shifted"), over the
    composite mask: the 1-sigma coverage of s_phi from the total variance and from the data variance alone,
    and the median over the pixels of the model variance's share of s2_phi (phase_variances; a mean would be
    that of the few pixels of tiny amplitude, whose s2_phi is huge). None without the files."""
    import numpy as np
    pred = os.path.join(out, "pred", f"s{seed}", f"{dataset}-ours-raw.h5")
    if not os.path.exists(pred):
        return None
    parts = []
    for k in range(3):
        e, data, total, _ = prediction_phase_variances(pred, os.path.join(out, "data", f"{dataset}.h5"), k)
        parts.append({"total": float(np.mean(np.abs(e) <= np.sqrt(total))),
                      "data": float(np.mean(np.abs(e) <= np.sqrt(data))),
                      "model_share": float(np.median(1 - data / total))})
    return parts


def claims_section(out, reports):
    """The article's claims, one line each: holds / does not hold at this scale, per seed, with the numbers."""
    test = reports["test"]
    seeds = sorted(test)
    rs = [test[k] for k in seeds]
    lines = ["| the article's claim | at this scale | figures (per seed) |", "|---|---|---|"]

    def line(claim, oks, figures):
        lines.append(f"| {claim} | {verdict(oks)} | {figures} |")

    def height(r, name):
        return get(method(r, name), "height_mae_mm")
    ens = [height(r, "ours-raw") for r in rs]
    for name, claim in [("unet", "HSU-Net measures height more accurately than the enhanced U-Net trained on the same "
                                 "data (its two scenes: 1.8x and 3.7x lower height MAE)"),
                        ("ftp", "... and far more accurately than FTP (11x and 32x)")]:
        other = [height(r, name) for r in rs]
        if all(other) and all(ens):
            ratio = [o / e for o, e in zip(other, ens)]
            line(claim, [x > 1 for x in ratio], f"{'U-Net' if name == 'unet' else 'FTP'} / ensemble height MAE: "
                 + ", ".join(f"{x:.2f}" for x in ratio) + f" (mean {sum(other) / sum(ens):.2f})")
    for dataset in ("test", "shifted"):
        if dataset not in reports:
            continue
        rr = [reports[dataset][k] for k in sorted(reports[dataset])]
        single = [height(r, "ours-only4") for r in rr]
        both = [(height(r, "ours-raw"), x) for r, x in zip(rr, single)]
        if all(a and b for a, b in both):
            line(f"the snapshot ensemble is more accurate than one snapshot (\"aggregates multiple checkpoints to "
                 f"improve robustness\"; {'test split' if dataset == 'test' else 'shifted set'})",
                 [a < b for a, b in both], "ensemble / last snapshot height MAE: "
                 + ", ".join(f"{a / b:.3f}" for a, b in both))
    sp = [[unc(method(r, "ours-raw"), k, "spearman") for k in range(3)] for r in rs]
    kept = [[get(method(r, "ours-raw"), "frequencies", k, "uncertainty", "phi", "sparsification", "model", 2)
             for k in range(3)] for r in rs]
    line("regions of higher estimated uncertainty have larger errors (s_phi against the wrapped error, every "
         "frequency)", [all(x is not None and x > 0 for x in s) and all(x is not None and x < 1 for x in k)
                        for s, k in zip(sp, kept)],
         "Spearman high/mid/low: " + "; ".join("/".join(f"{x:.2f}" for x in s) for s in sp)
         + "; wrapped MAE of the pixels kept after removing the 10% most uncertain, over all: "
         + "; ".join("/".join(f"{x:.2f}" for x in k) for k in kept)
         + "; Spearman after the recalibration (height-step model and variance map): "
         + "; ".join("/".join(f"{unc(method(r, 'ours'), k, 'spearman'):.2f}" for k in range(3)) for r in rs))
    c1 = [[unc(method(r, "ours-raw"), k, "coverage_1sigma") for k in range(3)] for r in rs]
    line("the total uncertainty is well calibrated as the network gives it (read here: raw 1-sigma coverage "
         "within 0.55-0.80 on every frequency, the target of this benchmark)",
         [all(0.55 <= x <= 0.80 for x in c) for c in c1],
         "1-sigma coverage high/mid/low: " + "; ".join("/".join(f"{x:.2f}" for x in c) for c in c1))
    parts = {d: [uncertainty_parts(out, k, d) for k in seeds] for d in ("test", "shifted")}
    if all(parts["shifted"]) and all(parts["test"]):
        sh = parts["shifted"]
        line("data uncertainty alone is overconfident out of distribution, the total less so (shifted set, high "
             "frequency: 1-sigma coverage of s_phi from the data variance alone below 0.683 and below the "
             "total's)", [p[0]["data"] < 0.683 and p[0]["data"] < p[0]["total"] for p in sh],
             "1-sigma coverage, data alone / total: " + "; ".join(f"{p[0]['data']:.3f} / {p[0]['total']:.3f}"
                                                                  for p in sh))
        pairs = [(t[0]["model_share"], x[0]["model_share"]) for t, x in zip(parts["test"], sh)]
        line("model uncertainty is larger on surfaces unlike the training data (high frequency: the model "
             "variance's share of s2_phi, the median over the pixels, test split against the shifted set)", [b > a for a, b in pairs],
             "share, test / shifted: " + "; ".join(f"{a:.3f} / {b:.3f}" for a, b in pairs))
    mc = [get(method(r, "ours-mc"), "network_ms_per_frame") for r in rs]
    en = [get(method(r, "ours-raw"), "network_ms_per_frame") for r in rs]
    if all(mc) and all(en):
        nll = [(unc(method(r, "ours-raw"), 0, "nll"), unc(method(r, "ours-mc"), 0, "nll")) for r in rs]
        line("the snapshot ensemble costs less at inference than MC dropout (network time per frame, 4 snapshots "
             "against 8 dropout passes of the high-frequency network, in this run)", [a < b for a, b in zip(en, mc)],
             "ms per frame, ensemble / MC dropout: " + ", ".join(f"{a:.0f} / {b:.0f}" for a, b in zip(en, mc))
             + "; NLL high, ensemble / MC dropout: " + ", ".join(f"{a:.3f} / {b:.3f}" for a, b in nll))
    mc_raw, en_raw = ([unc(method(r, name), 0, "coverage_1sigma") for r in rs] for name in ("ours-mc", "ours-raw"))
    if all(x is not None for x in mc_raw + en_raw):
        line("MC dropout misestimates the uncertainty, the snapshot ensemble less (high frequency, raw: the 1-sigma "
             "coverage's distance from 0.683)", [abs(a - 0.683) < abs(b - 0.683) for a, b in zip(en_raw, mc_raw)],
             "1-sigma coverage, ensemble / MC dropout: " + ", ".join(f"{a:.3f} / {b:.3f}" for a, b in zip(en_raw, mc_raw)))
    mc_recal = [method(r, "ours-mc-recal") for r in rs]
    if all(mc_recal):
        pairs = [(unc(method(r, "ours"), 0, "nll"), unc(m, 0, "nll")) for r, m in zip(rs, mc_recal)]
        line("... and after each is recalibrated by its own fit on the recalibration set (high frequency: "
             "the NLL of the test split)", [a < b for a, b in pairs],
             "NLL, ensemble / MC dropout: " + ", ".join(f"{a:.3f} / {b:.3f}" for a, b in pairs))
    notes = []
    if all(parts["test"]):
        gap = max(abs(p[k]["total"] - c[k]) for p, c in zip(parts["test"], c1) for k in range(3))
        notes.append(f"\nThe data-alone coverage is computed here from the prediction files; the same code gives "
                     f"the total's within {gap:.3f} of hsure-eval's raw 1-sigma coverage on the test split (which "
                     "judges each sigma through the wrapped normal's second moment, [metrics.md](metrics.md)).")
    return "\n".join(lines + notes)


def cpu_model():
    """The CPU's model name with its family and model numbers (a name such as "AMD EPYC" covers several
    generations) and whether it has native bf16 (AVX-512-BF16) and AMX."""
    info = {}
    for line in open("/proc/cpuinfo"):
        key, _, value = line.partition(":")
        info.setdefault(key.strip(), value.strip())
    if "model name" not in info:
        return platform.processor() or "unknown"
    flags = set(info.get("flags", "").split())
    isa = ", ".join(name for name, flag in (("AVX-512-BF16", "avx512_bf16"), ("AMX", "amx_bf16")) if flag in flags)
    return (f"{info['model name']} (family {info.get('cpu family', '?')}, model {info.get('model', '?')}"
            + (f"; {isa}" if isa else "") + ")")


def main():
    start = time.monotonic()
    out, doc = sys.argv[1], sys.argv[2]
    earlier = sys.argv[3] if len(sys.argv) > 3 else None
    reports = load(out)
    if "test" not in reports:
        sys.exit("accuracy_report: no report under " + out + "/report: run bench/accuracy.sh first")
    seeds = sorted(reports["test"])
    inspect = json.load(open(os.path.join(out, "data", "test.inspect.json")))
    shifted_inspect = json.load(open(os.path.join(out, "data", "shifted.inspect.json")))
    # One line per invocation of bench/accuracy.sh (the first benchmark wrote
    # seconds_this_invocation instead).
    runs = []
    for name in ("seconds_this_invocation", "seconds_per_invocation"):
        path = os.path.join(out, "report", name)
        if os.path.exists(path):
            runs += [int(x) for x in open(path).read().split()]
    seconds = sum(runs) if runs else None
    # The seconds each invocation spent training (runs of bench/accuracy.sh before it was recorded have none).
    training_path = os.path.join(out, "report", "training_seconds_per_invocation")
    trained = ([int(x) for x in open(training_path).read().split()] if os.path.exists(training_path) else [])
    clean_start = None
    if runs and len(trained) == len(runs):
        outside = sum(runs) - sum(trained)
        clean_start = (outside / 60, training_wall_minutes(out))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    any_report = reports["test"][seeds[0]]
    s = []
    s.append("# Accuracy: the article's claims, measured at CPU scale\n")
    s.append("Generated by `bench/accuracy.sh` (tables and verdicts by `bench/accuracy_report.py`; do not edit by "
             "hand). Simulated data: compare orderings and ratios with the article, not absolute numbers "
             "([method.md](method.md) section 10).\n")
    s.append(f"Run: code `{any_report.get('git_commit', commit)}`, CPU {cpu_model()}, seeds {', '.join(map(str, seeds))}"
             + (f", {seconds / 60:.0f} min of the script ({len(runs)} invocation{'s' if len(runs) > 1 else ''}: "
                + ", ".join(f"{x / 60:.0f}" for x in runs) + " min; networks an invocation finds completed and "
                "unchanged by the settings are reused, not trained again) and @REPORT_MIN@ min for this page's "
                "tables and verdicts (`bench/accuracy_report.py`, after the last invocation)"
                + (f"; from a clean start: {sum(clean_start):.0f} min of the script (its time outside training, "
                   f"{clean_start[0]:.0f} min: simulation, predictions and evaluations, measured over its "
                   f"invocations; plus the training of every network, {clean_start[1]:.0f} min: each network's "
                   "train.log from its first line to its last) and @REPORT_MIN@ min for this page: @CLEAN_MIN@ min "
                   "in all" if clean_start else ": @TOTAL_MIN@ min in all")
                if seconds else "") + ". "
             "Each cell is the mean over the seeds with the range [min, max] beside it. "
             f"Training time of every network on this page, from a clean start: {training_minutes(out):.0f} min, "
             f"in {precision_of(out)} (`precision.cpu: auto`: bf16 where the CPU has native bf16) "
             "(the sum of their epochs' seconds in metrics.jsonl; the script's own time adds the simulation, "
             "predictions and evaluations, and a resumed run sums its invocations).\n")
    s.append("## Setup\n")
    recal_inspect = os.path.join(out, "data", "recal.inspect.json")
    judge_inspect = os.path.join(out, "data", "judge.inspect.json")
    s.append(f"- Dataset: {inspect['scenes']} simulated scenes of `configs/rigs/cpu-128.yaml` "
             "(`configs/scenes/demo.yaml`, seed 11), split 8:1:1; the test split has "
             f"{inspect.get('split', {}).get('test', '?')} scenes. The shifted test set: {shifted_inspect['scenes']} "
             "scenes (seed 12) with projector gamma 1.2 (training: 1.0), read noise 1.5 DN and a 4000 e- full well "
             "(0.6 DN, 8000 e-), no free-form surfaces (spheres, cylinders, stepped boxes) and objects 4-9 mm tall "
             "(1-6 mm): never seen in training."
             + (f" The recalibration set: {json.load(open(recal_inspect))['scenes']} more scenes of the training "
                "data's generator (seed 13), on which every recalibration of this page is fitted (why: \"How many "
                "scenes a recalibration needs\")." if os.path.exists(recal_inspect) else "")
             + (f" The judging set: {json.load(open(judge_inspect))['scenes']} more scenes of that generator (seed "
                "14), on which the targets are judged again (\"Targets on the judging set\")."
                if os.path.exists(judge_inspect) and "judge" in reports else ""))
    ours_config = run_config(out, "ours-high")
    snapshots = ours_config["train"]["snapshots"]
    epochs = ours_config["train"]["epochs"]
    steps = epochs * int(inspect.get("split", {}).get("train", 0)) // ours_config["train"]["batch_size"]
    nll = ("the NLL of the residual across the predicted phasor only, `loss.nll_residual: phase`, measured in "
           "[accuracy-levers.md](accuracy-levers.md)" if ours_config["loss"].get("nll_residual") == "phase"
           else "the article's joint NLL")
    multiplier = ours_config["optim"]["logvar_lr_multiplier"]
    logvar_lr = multiplier * ours_config["optim"]["lr"]
    s.append(f"- **ours**: `configs/cpu-accuracy.yaml` ({per_frequency_recipe(out, 'ours')}; {nll}; the "
             f"log-variance head starts at -5 and its rows learn {multiplier:g}x faster than the rest, "
             f"`optim.logvar_lr_multiplier: {multiplier:g}`).{LONGER_HIGH}")
    s.append(f"- **article recipe**: `configs/cpu-demo.yaml` at the same budget "
             f"({per_frequency_recipe(out, 'article')}): the article's objective and schedule unchanged but for their "
             "length.")
    s.append("- **enhanced U-Net**: ours with `model.kind=unet` (2 outputs, MSE only), its last snapshot.")
    s.append("- Reference: the exact simulated phase and height, over the composite mask.\n")
    s.append("## The article's claims at this scale\n")
    s.append("Each claim of the article read as a test on this benchmark (test split unless stated; ours: the "
             "ensemble of 4 snapshots, raw), judged on every seed. The tables below hold the figures in full.\n")
    s.append(claims_section(out, reports) + "\n")
    for name, title in [("test", "In-distribution test split"), ("shifted", "Shifted test set")]:
        if name not in reports:
            continue
        s.append(f"## Accuracy: {title.lower()}\n")
        s.append(accuracy_table(reports[name]) + "\n")
    s.append("## Uncertainty of the phase (test split)\n")
    s.append("Raw: the variances as the networks give them. Every phase sigma is judged against the wrapped "
             "residual through the wrapped normal's second moment ([metrics.md](metrics.md)). Recalibrated: "
             "`hsure-eval --fit-recalibration` on the recalibration set (Setup), per frequency ([metrics.md](metrics.md)): "
             "first the height-step model, log s2' = a + b log s2_phi + c log(g + g0), g the largest height step "
             "between neighbouring pixels of the measured height within 2 pixels (a, b, c by maximum likelihood), "
             "so that the variance can rise at the depth edges and steep flanks where the errors gather; then the "
             "variance map, a scale that depends on s2' over 20 equal-count bins, kept monotone. Recalibrated "
             "intervals: the same fit also stores the quantiles of |error| / sqrt(s2') on the recalibration set, "
             "and an interval of probability p is +- z(p) sqrt(s2') (isotonic recalibration of centred intervals, "
             "Kuleshov et al. 2018). The height-step model reorders the pixels' sigmas (the map alone would not), "
             "so the recalibrated rows have their own Spearman and AUSE.\n")
    for f in range(3):
        s.append(uncertainty_table(reports["test"], f) + "\n")
    if "shifted" in reports:
        s.append("On the shifted set (the recalibration fitted on the in-distribution recalibration set): where the "
                 "raw variance is too wide in distribution (the mid and low frequencies), the recalibration narrows "
                 "it, and on the harder shifted scenes the narrowed variance is too narrow.\n")
        for f in range(3):
            s.append(uncertainty_table(reports["shifted"], f) + "\n")
    order_tables = [(name, order_probability_table(reports[name], ORDER_PROBABILITY_ROWS))
                    for name in ("test", "shifted") if name in reports]
    if any(table for _, table in order_tables):
        s.append("## Which pixels may be a fringe off\n")
        s.append("`p_order_error` is the probability, from the propagated phase variances, that a pixel's fringe "
                 "order is wrong ([inference.md](inference.md)); `hsure-eval` judges it against the order errors "
                 "the networks made, over the mask's pixels where it is defined ([metrics.md](metrics.md)): its mean "
                 "beside the observed rate (equal when calibrated), the Brier score, the AUROC (the chance that an "
                 "order error has a larger p than a correct pixel; 0.5 is chance), and what masking the pixels with "
                 "p > 0.5 would do: their share, the share of them that are order errors (precision), the share of "
                 "the order errors they catch (recall) and the order-error rate of the pixels kept.\n")
        for name, table in order_tables:
            if table:
                s.append(f"{'Test split' if name == 'test' else 'Shifted set'}:\n")
                s.append(table + "\n")
    s.append("## The snapshots and the ensembles made of them (test split)\n")
    s.append("The article's ensemble averages every snapshot, so it can only help when every snapshot is about as "
             "good as the best; the fifth column divides by the best snapshot of the same seed (below 1: the row "
             "beats every snapshot alone). The last columns show what the ensemble does to the raw uncertainty: "
             "its variance is the mean of the snapshots' variances plus the spread of their means, so it is "
             "wider than any one snapshot's.\n")
    s.append(snapshot_table(reports["test"], snapshots, out) + "\n")
    s.append("Where the height MAE comes from: a pixel one fringe off at the high frequency is off by a whole "
             "fringe's height, several millimetres, so the few order-error pixels (a few tenths of a percent) "
             "hold the share of the height MAE in the sixth column, and which of four snapshots has the fewest "
             "of them varies from seed to seed. The last columns leave those pixels out of every row: what the "
             "ensemble's averaging does to the rest of the surface.\n")
    if table := precision_weighting_table(out, seeds, inspect["fringe_counts"]):
        s.append("Weighting the snapshots by their own precision: the article averages the four snapshots "
                 "equally, so a snapshot that blurs an edge, and says so with a large variance there, moves the "
                 "ensemble's phase as much as the three that do not. `hsure-infer measure --ensemble-weights "
                 "precision` (docs/inference.md) weights each pixel's means instead by 1 / s2 of each snapshot, "
                 "per channel. The table computes that here from the four snapshots' own raw predictions "
                 "(`--snapshots only:k`, which this benchmark makes anyway) with the same formula, then the "
                 "wrapped phases and the unwrapping chain, and compares it with the equal-weight ensemble and the "
                 "best snapshot over the pixels where the ensemble's absolute phase is defined. A pixel's height "
                 "error is its absolute phase error times the local |dh/dPhi|, so the absolute phase MAE of the "
                 "high frequency stands in for the height MAE (which needs the triangulation: a prediction of "
                 "hsure-infer). The rows \"weighted by precision\" of the other tables are hsure-infer's own "
                 "predictions of it, judged by hsure-eval (height MAE included); the last figure of each line below "
                 "compares the two computations. Ours stays the article's equal weights on this page: the "
                 "weighting was added after the networks were trained.\n")
        s.append(table + "\n")
    s.append("## What each lever buys (test split)\n")
    s.append("Each lever changes one setting of ours for one frequency's network (the other two from ours) or "
             "for all three, shown beside ours and, last, the article's recipe on every frequency, with the "
             "figures of the frequency it changes. Raw uncertainties. The levers measured in earlier runs of this "
             "benchmark, and no longer run, are under \"What was tried and not kept\".\n")
    for k in lever_frequencies():
        s.append(lever_table(reports["test"], k) + "\n")
    s.append("Against ours, seed by seed (ratio of the means over seeds; below 1: the row's setting does better than ours):\n")
    s.append(lever_reading(reports["test"]) + "\n")
    s.append("## Where the raw variance stands against the error\n")
    s.append("A network that learns its variance with the NLL should give, on data like its training data, "
             "variances whose ratio to the squared error averages 1 (the variance map fits that mean per bin; "
             "below 1: too wide). The table holds each frequency's phase on the test split over the composite "
             "mask (e: the ensemble's wrapped phase error against the exact phase; s2_phi propagated through atan2 "
             "from the data variances alone, the mean of the snapshots', and from the total, which adds the "
             "spread of the snapshots' means). Three effects, each with its measurement on this page: (1) with "
             "dropout on while the variance learns, it learns training-mode residuals, larger than those of the "
             "network that measures (the dropout-0.1 row); (2) the ensemble adds the spread of the snapshots' "
             "means to the mean of their variances, while at this budget most of the error is the networks' own "
             "(the high-frequency wrapped MAE is several times the label floor), which each snapshot's variance "
             "has already learnt from its residuals, so that error is counted twice: the difference between the "
             "two mean ratios here, and between the raw coverage of each snapshot alone and of the ensembles in the "
             "snapshot table; (3) a calibrated Gaussian spreads log e^2 over 6.9 nats between its 5th and 95th "
             "percentiles (log of the chi-square quantiles 3.84 / 0.0039), so only the excess of the errors' "
             "spread over 6.9 nats is structure a variance could follow, and the spread of log s2_phi is how much "
             "of it the head does follow. With Adam (each parameter moves by about lr per step) the log-variance "
             f"bias could move by well under one nat in the ~{steps} steps of this budget at the article's rate, "
             f"which is why its rows learn at {logvar_lr:g} in ours ({multiplier:g}x its learning rate).\n")
    s.append(variance_diagnosis(out, seeds) + "\n")
    if parts := raw_coverage_parts(out, seeds):
        s.append("Where the raw 1-sigma coverage of each frequency comes from, on the judging set (120 scenes, "
                 "where an 18-scene split's coverage would be uncertain by about the target's width): the "
                 "ensemble's total s2_phi, then its data variance alone (without the spread of the snapshots' "
                 "means: effect (2)), then each snapshot alone with its own variance (whose error is larger than "
                 "the ensemble's, which the mean of the snapshots' variances does not shrink with), and last the "
                 "total scaled by the one factor that makes mean(e^2 / s2_phi) = 1 on the judging set itself: an "
                 "oracle fitted on what it judges, which leaves only the shape of the errors' distribution. Where "
                 "that column is within 0.55-0.80 the raw coverage misses by the variance's mean alone; where it "
                 "stays above 0.80 even with an exact mean, the errors are heavier-tailed than a Gaussian of "
                 "their own variance (effect (3) and the kurtosis column of \"Recalibration variants\"), and only "
                 "a variance that follows the tail pixels, or intervals from their quantiles, can bring it down.\n")
        s.append(parts + "\n")
    s.append("What the variance learnt from: the NLL fits the residual against the PSP labels, which carry their "
             "own noise (the label floor of the accuracy tables), independent of the network's error, so the "
             "variance it learns is that of the error against the exact phase plus the label's. The table judges "
             "the same raw sigmas against both references: the difference in coverage is the label's noise, "
             "largest where the network's own error is nearest the label floor (the low and mid frequencies).\n")
    s.append(label_noise(out, seeds) + "\n")
    s.append("A fourth effect, BatchNorm's two modes: the NLL fits the variance of the network in training mode, "
             "whose BatchNorm layers normalise by the statistics of each batch of 4 images, while hsure-infer "
             "measures in eval mode, with the running statistics. The table runs the last snapshot of ours on its "
             "own training images (no generalisation gap) in both modes, in batches of 4 as in training, and "
             "compares the label residual across the predicted phasor with the variance the phase NLL gives it "
             "(z^2 = r^2 / s2; mean 1 where the NLL's fit is exact): where eval mode's mean z^2 is below "
             "training mode's, the running statistics widen the variance head's output (the means move far less): "
             "the NLL never sees it, since it only trains in training mode, while the variance map, fitted on val "
             "in eval mode, does. A median z^2 below 0.455 in training mode too is the heavy tail, which no scale "
             "corrects. The next two columns ask what undoing the shift alone would give the raw coverage of "
             "the ensemble on the test split (its s2_phi times each seed's eval / training ratio). The last two "
             "try the usual remedy, running statistics recomputed as the plain average of the batch statistics "
             "over one pass of the training split (as SWA does): where they stay near eval mode's, the shift is "
             "the difference between normalising by each batch's statistics and by their average, not a stale "
             "running average.\n")
    s.append(batchnorm_modes(out, seeds) + "\n")
    s.append("## Learning curves\n")
    s.append("Validation MSE of the means (`val_mse` of `metrics.jsonl`, full-scale units squared) at a few epochs, "
             "mean [min, max] over seeds: how far each network is from converged when the budget ends, and how "
             "fast the heteroscedastic networks learn their means next to the plain U-Net. The MSE counts both "
             "components of the (N, D) residual; with `loss.nll_residual: phase` (ours) the NLL's much larger "
             "weight goes to the phase component alone and the amplitude is left to the MSE, so ours' val_mse "
             "can stall or rise while its phase error falls (the accuracy tables).\n")
    s.append(learning_curves(out, epochs) + "\n")
    s.append("## Where the order errors are (test split)\n")
    s.append("An order error is a pixel whose absolute phase is off by more than pi, a whole fringe. Near an edge "
             "(an object's outline or the mask's, where the phase jumps) the networks blur the jump; elsewhere an "
             "error comes from the tail of the lower frequency's phase error, multiplied by the ratio of the "
             "fringe counts at each step.\n")
    s.append(order_error_location(out, seeds) + "\n")
    s.append("Where the variance should rise: the same edges hold most of the squared phase error. A variance "
             "head that follows the error gives the pixels near edges a median s2_phi larger than elsewhere by "
             "about the ratio of their median e^2; one that does not spreads the tail's variance over every "
             "pixel, which widens the rest (1-sigma coverage elsewhere above 0.683), narrows the edges and lowers "
             "the Spearman correlation.\n")
    s.append(variance_near_edges(out, seeds) + "\n")
    s.append("Whether the features hold it: the last snapshot of ours, its log squared error regressed on the "
             "feature map its head sees (fitted on val, judged on test by Spearman against the absolute error), "
             "beside the head's own Spearman, then with the distance to the nearest edge or the gradient of its "
             "own predicted amplitude added to the features. Where the probe equals the head, the head already "
             "draws what the features hold; where an added feature lifts it, the features lack that feature.\n")
    s.append(variance_probe(out, seeds) + "\n")
    s.append("How high a Spearman the errors allow: a Gaussian error of standard deviation sigma gives |e| a spread "
             "of its own (its Spearman with sigma stays well below 1 even when sigma is exact), so the column of "
             "Gaussian errors drawn with the head's own s_phi is what the head's sigmas, exactly right, would score: "
             "where it is near the head's own Spearman, the head ranks as well as the contrast of its sigmas allows "
             "and what it lacks is contrast. The local oracle (the error's RMS over the pixels around each pixel, "
             "that pixel left out: nothing a network can know, but a sigma map as smooth as the error's local "
             "size) shows how much contrast the errors have to follow.\n")
    s.append(spearman_reach(out, seeds) + "\n")
    if earlier:
        earlier_test = load(earlier)["test"]
        earlier_commit = str(earlier_test[min(earlier_test)].get("git_commit", "?"))[:7]
        earlier_inspect = inspection(earlier)
        same_data = earlier_inspect["scenes"] == inspect["scenes"]
        s.append("## Against an earlier run (test split)\n")
        lever_study = os.path.exists(os.path.join(earlier, "data", "demo.inspect.json"))
        s.append(f"An earlier run at another budget (`{os.path.basename(os.path.normpath(earlier))}`: "
                 + ("bench/accuracy_levers.sh, the demo's dataset" if lever_study else "this benchmark")
                 + "; code "
                 f"{earlier_commit}; ours there: {recipe(earlier, 'ours-high')}) beside this run: what the changes "
                 "between the two buy. "
                 + ("Both used the same scenes, so the test splits are the same." if same_data else
                    "Another dataset of the same scene generator (fewer scenes), so its test split holds other "
                    "scenes.")
                 + "\n")
        s.append(budget_table([(budget_label(earlier), earlier_test), (budget_label(out), reports["test"])])
                 + "\n")
    s.append("## Recalibration variants (test split)\n")
    s.append("ENCE compares, in ten equal-count bins of sigma, the root mean variance with the root mean squared "
             "error: it asks the variance to be right where it is large as well as where it is small. Each variant "
             "is fitted on the recalibration set (as hsure-eval's in this benchmark) and judged on test from this "
             "run's raw predictions, computed here from the prediction files with the fit written again in Python, "
             "so the row marked hsure-eval also checks the C++ (the recalibrated rows of the uncertainty tables "
             "above). One scale can only fix the mean; a power law lets the scale depend on sigma smoothly; the "
             "variance map fits a scale per bin of sigma; the height-step model lets the variance rise where the "
             "measured height steps (depth edges, steep flanks), which reorders the sigmas (hence the Spearman "
             "column), and the variance map then calibrates it bin by bin. A scale "
             "can be fitted by the Gaussian maximum likelihood, mean(r^2 / s2) (the NLL's choice), or as the ratio "
             "of the means, mean(r^2) / mean(s2) (the mean variance equal to the mean squared error: what ENCE "
             "checks); with heavy tails they differ, and hsure-eval takes the second, per bin. The excess "
             "kurtosis of r / sigma is 0 for Gaussian errors of the stated sigma; a large one means heavy tails "
             "that no variance can turn into 1-sigma coverage near 0.683 (a Laplace error of the right variance, "
             "kurtosis 3, covers 0.76), which is what the recalibrated intervals are for.\n")
    s.append(recalibration_probe(out, seeds) + "\n")
    s.append("## How many scenes a recalibration needs\n")
    s.append("A network's phase error rises and falls together over a scene's pixels (some scenes are harder than "
             "others), so a set of scenes pins a coverage only as well as its number of scenes allows, however "
             "many pixels they hold. The table takes the recalibrated intervals of ours (hsure-eval's fit) scene "
             "by scene on the recalibration set: the spread of their 1-sigma coverage over the scenes, and the "
             "standard error that spread gives the coverage of a set of scenes. Where it "
             "is comparable with the width of the target (0.65-0.72), 18 scenes (the val split) cannot calibrate "
             "that frequency, which is why this benchmark fits its recalibration on a recalibration set of its "
             "own: scenes of the training data's generator that no network trained on. The next two columns fit "
             "the same recalibration here on each set and judge it on the test split (whose own standard error "
             "is the 18-scene column); the last fits it on half of the recalibration set and judges it on the "
             "other half, a held-out judgement on more scenes than the test split has.\n")
    s.append(scenes_needed(out, seeds) + "\n")
    s.append("## Targets (test split, every seed)\n")
    s.append(targets(reports["test"], "ours", out) + "\n")
    if "judge" in reports:
        n = json.load(open(judge_inspect))["scenes"] if os.path.exists(judge_inspect) else "?"
        s.append(f"## Targets on the judging set ({n} scenes, every seed)\n")
        s.append(f"The same targets on {n} more scenes of the training data's generator that no network trained "
                 "on and no recalibration was fitted on: the test split's 18 scenes leave a coverage uncertain by "
                 "about the width of the target band (\"How many scenes a recalibration needs\"), and the best of "
                 "four snapshots on them is partly chance. The accuracy of the networks judged there first, then "
                 "the targets (the rows that need the prediction files of the test split are left out).\n")
        s.append(accuracy_table(reports["judge"]) + "\n")
        s.append(targets(reports["judge"], "ours") + "\n")
    s.append("## What was tried and not kept\n")
    s.append("- The log-variance rows' rate (`optim.logvar_lr_multiplier`), measured on 3 seeds in the benchmark of "
             "commit a405ab8 (120 scenes, 32 epochs): 10x instead of the recipe's 100x of then gave x0.99 the "
             "high-frequency wrapped MAE and x1.00 the height MAE, with a raw 1-sigma coverage of 0.943 against "
             "0.925; the article's 1x gave x1.08 and x1.03 (worse on every seed), with a raw coverage of 0.973 and "
             "a mean r^2 / s2_total of 0.13 against 0.37. 100x kept then, at the article's learning rate; at the "
             "8x higher rate of today 12.5x gives those rows the same 5e-2.")
    s.append("- Twice the epochs on all three frequencies (every length of the recipe doubled: 88 epochs, a "
             "64-epoch first cycle then 8-epoch cycles, snapshots 64, 72, 80, 88, beta warm-up 24 epochs), "
             "measured on 3 seeds in the benchmark of commit 178a5b3 (the recipe at the article's learning rate, "
             "5e-4, in bf16): x0.86 / x0.74 / x0.72 the wrapped MAE high / mid / low (lower on every seed; high "
             "5.2 / 4.9 / 5.1x the label floor against 6.3 / 5.5 / 5.8x), but x1.01 the height MAE (lower on 2 of "
             "3), order errors 0.53 / 0.21 / 0.23% against 0.49 / 0.25 / 0.27%, Spearman low 0.25 / 0.18 / 0.24 "
             "against 0.26 / 0.20 / 0.31, a raw 1-sigma coverage low of 0.90 / 0.91 / 0.89 against 0.90 / 0.88 / "
             "0.86, and ENCE after the variance map 0.161 and 0.222 on two seeds (ours 0.115 and 0.112): the "
             "budget limited the wrapped phase, not the uncertainty. Not run again at the higher learning rate: its "
             "nine 88-epoch networks cost 29 minutes of training, which would take the benchmark past its 100 "
             "minutes.")
    s.append("- The learning rate, before it was raised: the high frequency's network at 1e-3, 2e-3, 4e-3 and 8e-3 "
             "(the log-variance rows 100x faster, as then), 3 seeds each, at commit e6ca2bf on this benchmark's "
             "data, each in an ensemble with the previous recipe's mid and low networks, judged on the test "
             "split by the wrapped MAE high over the composite mask against the previous recipe (5e-4): x0.90 / "
             "x0.88 / x0.92 at 1e-3, x0.81 / x0.84 / x0.86 at 2e-3, x0.81 / x0.80 / x0.83 at 4e-3 and x0.93 / "
             "x0.80 / x0.86 at 8e-3 (seeds 1, 2, 3). 4e-3 kept; its networks at the previous log-variance rate are "
             "the high-frequency networks of the lever logvar100-all (next item).")
    s.append("- The previous recipe's rates (learning rate 5e-4, the article's, with the log-variance rows 100x "
             "faster: ours until commit e6ca2bf) and ours with the log-variance rows 100x faster "
             "(`optim.logvar_lr_multiplier: 100`, 4e-1), each on all three frequencies, measured on 3 seeds in the "
             "benchmark of commit c3a8a79 (this benchmark's data, budget and recalibration set). The previous "
             "rates: x1.25 / x1.40 / x1.16 the wrapped MAE high / mid / low (lower on 0 / 0 / 1 of 3 seeds), x1.35 "
             "the height MAE and x1.35 the order errors (worse on every seed), a raw 1-sigma coverage mid / low of "
             "0.78 / 0.88 against ours' 0.88 / 0.92 in that run (the errors fall faster at 4e-3 than the variance learnt from "
             "the noisy labels), Spearman low 0.26 against 0.22; near edges its low head's median s2_phi was 1.2x "
             "that elsewhere where the error's is 5.2x (ours 1.1x and 5.3x). The log-variance rows 100x faster: "
             "x1.02 / x1.04 / x1.00 the wrapped MAE, x1.45 the height MAE and x1.54 the order errors (each lower "
             "on 1 of 3 seeds), raw 1-sigma coverage 0.74 / 0.88 / 0.92 against 0.73 / 0.88 / 0.92. Both dropped "
             "from the run after it: their 18 networks took 28 minutes of training, which took a run from a clean "
             "start past the benchmark's 100 minutes.")
    s.append("- The budget spent on width instead of epochs, measured on 3 seeds in the benchmark of commit bbc76ff "
             "(180 scenes, 44 epochs, the recipe with dropout 0.1): width 24 for 23 epochs instead of width 16 for "
             "44 (about the same training time) gave x1.13 the high-frequency wrapped MAE (lower on 0 of 3 seeds) "
             "and x1.03 the height MAE (lower on 1 of 3), with a raw 1-sigma coverage of 0.940 against 0.916. "
             "Width 16 kept, not run again.")
    s.append("- Four levers of the previous recipe (the same as ours but for the log-variance rate, x1), each "
             "measured on 3 seeds in the benchmark of commit 2f89841 (this page's history) and each worse than "
             "that recipe on every seed, so not run again: the detached-mean NLL (means from the MSE alone) gave "
             "x1.43 the high-frequency wrapped MAE and x1.15 the height MAE (an earlier benchmark had found the "
             "same ordering); beta-NLL (exponent 0.5) x1.24 and x1.05; the log-variance head at its default "
             "initialisation (about 0) instead of -5 x1.54 and x1.20, with a raw 1-sigma coverage of 1.000; four "
             "uniform 8-epoch cycles instead of 20 + 3 x 4 x1.19 and x1.03.")
    s.append("- Two levers on the low frequency's network, measured on 3 seeds in the benchmark of commit "
             "a6022af (this recipe, in fp32 on a CPU without native bf16), each worse than ours: the detached-mean "
             "NLL (the means from the MSE alone, so the decoder serves the variance) lifted Spearman low from "
             "0.27 to 0.37 (at least 0.3 on every seed) but gave x5.15 the low-frequency wrapped MAE and x3.05 "
             "the height MAE (worse on every seed), order errors 1.33% against 0.41% and a raw 1-sigma coverage "
             "low of 0.96 against 0.88 (its val MSE rose in the short late cycles); beta-NLL (exponent 0.5), so "
             "the edges weigh more in the decoder's fit, gave x2.37 the low-frequency wrapped MAE (worse on every "
             "seed), x0.91 the height MAE (lower on 1 of 3), Spearman low 0.22 against 0.27 and a raw 1-sigma "
             "coverage low of 0.86 against 0.88. Neither taught the low head the edges: its median s2_phi near "
             "edges / elsewhere was 1.5x and 1.2x (ours 1.2x) where the error's is 5.4x. Not kept, not run "
             "again.")
    s.append("- The flip along the fringes (`train.flip_along_fringes`), measured on 3 seeds in the benchmark of "
             "commit d04f23c (the recipe with the article's NLL): x1.04 the high-frequency wrapped MAE and x1.01 "
             "the height MAE (each lower on 1 of 3 seeds), a raw 1-sigma coverage of 0.852 against 0.845. Not "
             "kept, not run again.")
    s.append("- `loss.logvar_init: -8` (near the residual variance a trained network reaches at this budget, "
             "e^-6.9 in the demo), one network, seed 1, stopped at epoch 16: its high-frequency train MSE was "
             "0.035 there, about 4x the demo recipe's at that epoch (another dataset and schedule, so only "
             "indicative), with the NLL still at +4.4. The likely cause: the early residuals are about e^-3, so a "
             "variance of e^-8 makes the NLL's variance gradient large, and through the shared decoder and the "
             "gradient clipping it crowds out the means' gradient. -5 starts near the early residuals instead. "
             "Not part of the tables.")
    s.append("- A sigma-dependent variance scale of power-law form (the recalibration variants above), fitted on "
             "val by maximum likelihood: not kept, because the variance map lowers the test ENCE below the "
             "one scale's on every seed and frequency and below the power law's on the mean of every frequency "
             "(table above), without assuming a form.")
    s.append("- More training scenes at the same recipe and epochs, measured for the high-frequency wrapped MAE "
             "(the 5x target) on 3 seeds at commit 733d7da: 250 scenes of the same generator (`--scene-set "
             "count=250`, seed 11; 200 training scenes against 144), one high-frequency network per seed, its "
             "ensemble judged on that dataset's own test split (25 scenes, label floor 0.0137 rad): 6.4x / 5.8x / "
             "6.2x the label floor against 6.5x / 5.5x / 5.9x at 144 scenes (80 scenes: 8.6x on the mean, the "
             "earlier-run table). Past 144 scenes the data no longer lowers the error at this width and "
             "number of epochs; 1.4x more training time bought nothing here.")
    s.append(snapshot_weighting_text(out, reports["test"], inspect) + "\n")
    s.append("## How this page is made\n")
    s.append("`bench/accuracy.sh [OUT]` simulates the four datasets (the training data with its val and test "
             "splits, the shifted set, the recalibration set and the judging set), trains every network "
             "(resumable: rerun it to continue), predicts, evaluates each seed with `hsure-eval` into "
             "`OUT/report/s<seed>-<set>/`, and runs `bench/accuracy_report.py OUT docs/accuracy.md`. Run it alone "
             "on the machine: two heavy jobs on 2 cores slow each other several times. Training is deterministic "
             "for a given seed, build and CPU: the run from a clean start of commit 68d4434 reproduced the 30 "
             "networks of the run of commit 3ff8c24 (both AMD EPYC, bf16) tensor for tensor, all 120 snapshots, "
             "with the same losses at every epoch.")
    report_s = time.monotonic() - start
    page = "\n".join(s).replace("@REPORT_MIN@", f"{report_s / 60:.0f}")
    page = page.replace("@TOTAL_MIN@", f"{((seconds or 0) + report_s) / 60:.0f}")
    if clean_start:
        page = page.replace("@CLEAN_MIN@", f"{sum(clean_start) + report_s / 60:.0f}")
    open(doc, "w").write(page + "\n")


if __name__ == "__main__":
    main()
