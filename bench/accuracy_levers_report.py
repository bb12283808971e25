"""Writes docs/accuracy-levers.md from the reports of bench/accuracy_levers.sh.

Usage: accuracy_levers_report.py OUT DOC LEVER...

Reads OUT/report/s<seed>-<set>/report.json (set: test, shifted), the CPU of
each invocation (OUT/report/cpu_per_invocation), the effective config and
metrics of each run (OUT/runs/s<seed>/<recipe>-<freq>/); every figure is the
mean over the seeds found with the range [min, max] beside it, and every
verdict is computed here, per seed, from the same numbers.
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from accuracy_report import (FREQS, get, load, method, order_probability_table, precision_of, run_values,  # noqa: E402
                             stats, targets, training_minutes, unc, wrapped)

LEVER_WORDS = {
    "phase": "`loss.nll_residual: phase`: the NLL of the residual across the predicted phasor only "
             "(the component that moves the phase), under its propagated variance",
    "channels": "`loss.nll_residual: channels`: the article's NLL, of N and of D each under its own variance",
}


def lever_words(lever):
    if lever.startswith("restart"):
        scale = lever[len("restart"):]
        return (f"`schedule.restart_lr_scale: {scale}`: every short cycle after the long first one restarts at "
                f"{scale} x `optim.lr` instead of `optim.lr` (fast geometric ensembling's small cycles)")
    return LEVER_WORDS.get(lever, lever)


def recipe_label(recipe):
    return "ours" if recipe == "ours" else f"lever {recipe}"


def training_commits(out):
    return ", ".join(sorted({v[:12] for v in run_values(out, "git_commit")}))


def ours_residual(out):
    import yaml
    for path in sorted(glob.glob(os.path.join(out, "runs", "s*", "ours-high", "config.yaml"))):
        return yaml.safe_load(open(path))["loss"].get("nll_residual", "channels")
    return "?"


def rows_of(recipes):
    rows = [("enhanced U-Net (ours, model.kind unet, last snapshot)", "unet")]
    for r in recipes:
        rows += [(f"{recipe_label(r)}, ensemble (4 snapshots)", f"{r}-raw")]
        rows += [(f"{recipe_label(r)}, snapshot {k} alone", f"{r}-only{k}") for k in range(1, 5)]
    return rows


def accuracy_table(reports, rows):
    lines = ["| method | wrapped MAE high (rad) | mid | low | unwrapped MAE (rad) | order errors (%) "
             "| height MAE (mm) | height RMSE (mm) |", "|---|---|---|---|---|---|---|---|"]
    rs = [r for _, r in sorted(reports.items())]
    for label, name in rows:
        ms = [method(r, name) for r in rs]
        if not any(ms):
            continue
        cells = [stats([wrapped(m, f) for m in ms], "{:.4f}") for f in range(3)]
        cells.append(stats([get(m, "unwrapped_phase_mae_rad") for m in ms], "{:.4f}"))
        cells.append(stats([100 * get(m, "fringe_order_error_rate") for m in ms if m], "{:.2f}"))
        cells.append(stats([get(m, "height_mae_mm") for m in ms], "{:.4f}"))
        cells.append(stats([get(m, "height_rmse_mm") for m in ms], "{:.4f}"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    floor = [r.get("label_floor") for r in rs]
    cells = [stats([wrapped(m, f) for m in floor], "{:.4f}") for f in range(3)]
    cells += [stats([get(m, "unwrapped_phase_mae_rad") for m in floor], "{:.4f}"),
              stats([100 * get(m, "fringe_order_error_rate") for m in floor if m], "{:.2f}"),
              stats([get(m, "height_mae_mm") for m in floor], "{:.4f}"),
              stats([get(m, "height_rmse_mm") for m in floor], "{:.4f}")]
    lines.append("| PSP + TPU (the label floor) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def uncertainty_table(reports, recipes, f):
    lines = [f"| {FREQS[f]} frequency | Spearman | NLL | 1-sigma coverage | 2-sigma coverage | ENCE | AUSE |",
             "|---|---|---|---|---|---|---|"]
    rs = [r for _, r in sorted(reports.items())]
    for r in recipes:
        for what, name, kind in [("ensemble, raw", f"{r}-raw", "phi"), ("last snapshot, raw", f"{r}-only4", "phi"),
                                 ("ensemble, variance map (val)", r, "phi"),
                                 ("ensemble, recalibrated intervals (val)", r, "phi_interval_recalibrated")]:
            ms = [method(x, name) for x in rs]
            if kind == "phi_interval_recalibrated":
                cells = ["(as above)", "-", stats([unc(m, f, "coverage_1sigma", kind) for m in ms], "{:.3f}"),
                         stats([unc(m, f, "coverage_2sigma", kind) for m in ms], "{:.3f}"), "-", "-"]
            else:
                cells = [stats([unc(m, f, k) for m in ms], "{:.3f}")
                         for k in ("spearman", "nll", "coverage_1sigma", "coverage_2sigma", "ence", "ause")]
            lines.append(f"| {recipe_label(r)} {what} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def reading(reports, lever):
    """The lever against ours, seed by seed: ratio of the means and on how many seeds it is lower."""
    rs = [r for _, r in sorted(reports.items())]
    metrics = [(f"{FREQS[f]}-frequency wrapped MAE", (lambda f: lambda m: wrapped(m, f))(f)) for f in range(3)]
    metrics += [("order errors", lambda m: get(m, "fringe_order_error_rate")),
                ("height MAE", lambda m: get(m, "height_mae_mm"))]
    parts = []
    for label, key in metrics:
        pairs = [(key(method(r, "ours-raw")), key(method(r, f"{lever}-raw"))) for r in rs]
        pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
        if pairs:
            ratio = sum(b for _, b in pairs) / max(sum(a for a, _ in pairs), 1e-30)
            parts.append(f"{label} x{ratio:.2f} (lower on {sum(b < a for a, b in pairs)} of {len(pairs)} seeds)")
    return "; ".join(parts)


def error_structure(out, seeds, recipes, sigma_px=2.0):
    """Two tables per recipe and frequency (test split, ensembles, raw): the ranking and the shape.

    Ranking: Spearman of s_phi and of a leave-one-out oracle. The oracle's sigma at a pixel is the RMS wrapped
    error of its neighbours (a Gaussian window of sigma_px, the pixel itself left out): what a sigma could
    reach from the errors' spatial structure alone. It needs the truth, so no network can have it; a Spearman
    well above s_phi's says the errors come in patches a sigma map could follow.
    Shape: the standardised squared error z^2 = e^2 / s2_phi, whose mean, median and share beyond 3 sigma a
    calibrated Gaussian fixes at 1, 0.455 and 0.27 %.
    """
    import h5py
    import numpy as np
    from scipy.ndimage import gaussian_filter
    from scipy.stats import spearmanr
    data = h5py.File(os.path.join(out, "data", "demo.h5"), "r")
    truth, valid = data["truth/phase"], data["mask"]
    delta = np.zeros((65, 65))
    delta[32, 32] = 1
    w0 = gaussian_filter(delta, sigma_px)[32, 32]
    rows, shape = {}, {}
    for recipe in recipes:
        for seed in seeds:
            path = os.path.join(out, "pred", f"s{seed}", f"test-{recipe}-raw.h5")
            if not os.path.exists(path):
                continue
            p = h5py.File(path, "r")
            idx = list(p["scene_index"][:])
            for f in range(3):
                own, oracle, z2 = [], [], []
                for k, i in enumerate(idx):
                    m = (valid[i] > 0) & (p["mask_pred"][k] > 0)
                    e = np.where(m, np.angle(np.exp(1j * (p["phase_wrapped"][k, f] - truth[i, f]))), 0.0)
                    mf = m.astype(float)
                    num = gaussian_filter(e * e, sigma_px) - w0 * e * e
                    den = gaussian_filter(mf, sigma_px) - w0 * mf
                    own.append((p["s2_phi"][k, f][m], np.abs(e[m])))
                    z2.append(e[m] ** 2 / p["s2_phi"][k, f][m])
                    oracle.append(np.sqrt(np.maximum(num, 0) / np.maximum(den, 1e-9))[m])
                s_own = np.concatenate([a for a, _ in own])
                err = np.concatenate([b for _, b in own])
                rows.setdefault((recipe, f), []).append((spearmanr(s_own, err).correlation,
                                                         spearmanr(np.concatenate(oracle), err).correlation))
                z2 = np.concatenate(z2)
                shape.setdefault((recipe, f), []).append((np.mean(z2), np.median(z2), 100 * np.mean(z2 > 9)))
    ranking = ["| recipe | frequency | Spearman of s_phi | Spearman of the oracle |", "|---|---|---|---|"]
    for (recipe, f), vals in rows.items():
        ranking.append(f"| {recipe_label(recipe)} | {FREQS[f]} | "
                       f"{stats([a for a, _ in vals], '{:.3f}')} | {stats([b for _, b in vals], '{:.3f}')} |")
    tails = ["| recipe | frequency | mean z^2 (Gaussian: 1) | median z^2 (0.455) | beyond 3 sigma, % (0.27) |",
             "|---|---|---|---|---|"]
    for (recipe, f), vals in shape.items():
        tails.append(f"| {recipe_label(recipe)} | {FREQS[f]} | " +
                     " | ".join(stats([v[i] for v in vals], fmt) for i, fmt in
                                enumerate(['{:.3f}', '{:.3f}', '{:.2f}'])) + " |")
    return "\n".join(ranking), "\n".join(tails)


def main():
    out, doc, levers = sys.argv[1], sys.argv[2], sys.argv[3:]
    reports = load(out)
    if "test" not in reports:
        sys.exit("accuracy_levers_report: no report under " + out + "/report: run bench/accuracy_levers.sh first")
    recipes = ["ours"] + levers
    seeds = sorted(reports["test"])
    first = reports["test"][seeds[0]]
    cpus = sorted(set(line.replace(" )", ")") for line in
                      open(os.path.join(out, "report", "cpu_per_invocation")).read().split("\n")) - {""})
    seconds = sum(int(x) for x in open(os.path.join(out, "report", "seconds_per_invocation")).read().split())
    inspect = json.load(open(os.path.join(out, "data", "demo.inspect.json")))
    rows = rows_of(recipes)
    s = ["# Levers of our recipe, measured at the demo's scale\n",
         "Generated by `bench/accuracy_levers.sh` (tables and verdicts by `bench/accuracy_levers_report.py`; do not "
         "edit by hand). [accuracy.md](accuracy.md) is the full benchmark (a larger dataset, the article's recipe, "
         "the U-Net, MC dropout, FTP); it takes about 100 minutes on a CPU with bf16 and several hours on one without, "
         "so a lever is first measured here, on all three frequencies, against our recipe in the same run.\n",
         f"Run: code `{training_commits(out)}` (training) and `{first.get('git_commit', '?')[:12]}` (predictions "
         f"and evaluation), CPU {'; '.join(cpus)}, training precision "
         f"{precision_of(out)}, seeds {', '.join(map(str, seeds))}; {seconds / 60:.0f} min of the script "
         f"({training_minutes(out, recipes + ['unet']):.0f} min of it "
         "training). Each cell is the mean over the seeds with the range [min, max] beside it. Reference: the exact "
         "simulated phase and height, over the composite mask.\n",
         "## Setup\n",
         f"- Dataset: the demo's, {inspect['scenes']} simulated scenes of `configs/rigs/cpu-128.yaml` "
         "(`configs/scenes/demo.yaml`), split 8:1:1, as `scripts/demo.sh` simulates it. The shifted test set: that of "
         "[accuracy.md](accuracy.md) (30 scenes, projector gamma 1.2, more sensor noise, no free-form surfaces, "
         "objects 4-9 mm tall), never seen in training.",
         "- **ours**: `configs/cpu-accuracy.yaml` as it was when each run started (its effective config is in the "
         f"run's folder; here `loss.nll_residual: {ours_residual(out)}`); every lever changes one setting of it, on "
         "all three frequencies."]
    for lever in levers:
        s.append(f"- **lever {lever}**: {lever_words(lever)}.")
    s.append("")
    for name, title in [("test", "in-distribution test split"), ("shifted", "shifted test set")]:
        if name not in reports:
            continue
        s += [f"## Accuracy: {title}\n", accuracy_table(reports[name], rows), ""]
    s.append("## Uncertainty of the phase (test split)\n")
    s.append("Raw: the variances as the networks give them; variance map and recalibrated intervals: fitted on the "
             "val split, as in [accuracy.md](accuracy.md) and [metrics.md](metrics.md).\n")
    for f in range(3):
        s += [uncertainty_table(reports["test"], recipes, f), ""]
    s.append("## What each lever does (test split, ensembles, raw)\n")
    for lever in levers:
        s.append(f"- lever {lever} against ours: {reading(reports['test'], lever)}.")
        if "shifted" in reports:
            s.append(f"- on the shifted set: {reading(reports['shifted'], lever)}.")
    s.append("")
    s.append("## How far the variance's ranking is from what the errors allow (test split, ensembles, raw)\n")
    s.append("Spearman(s_phi, |error|) asks the variance to rank the pixels by their error. The oracle is a sigma "
             "no network can have: at each pixel the RMS wrapped error of its neighbours (a Gaussian window of 2 px, "
             "the pixel itself left out). Where it ranks the errors far better than s_phi, the errors come in patches "
             "that a sigma map could follow and the variance head does not (whether the input shows where the "
             "patches are is what a better head would find out); where it does not, no smooth sigma could (errors "
             "that are noise of one level everywhere have no ranking to find). Both columns are computed "
             "here over the dataset's composite mask and the prediction's, so they differ slightly from "
             "hsure-eval's Spearman above.\n")
    ranking, tails = error_structure(out, seeds, recipes)
    s += [ranking, ""]
    s.append("## The shape of the errors against their sigma (test split, ensembles, raw)\n")
    s.append("The standardised squared error z^2 = e^2 / s2_phi over the same pixels. A Gaussian sigma that is "
             "right has a mean z^2 of 1, a median of 0.455 and 0.27 % of the pixels beyond 3 sigma, whatever the "
             "sigmas are. A median far below 0.455 with a mean near 1 and many pixels beyond 3 sigma is a heavy "
             "tail: for most pixels the sigma is wider than their error, while a few errors lie far beyond theirs. "
             "Then 1-sigma coverage is high and 2-sigma coverage near its target at the same time, and no "
             "rescaling of sigma that depends on sigma alone (one scale, the variance map) can set both; the "
             "recalibrated intervals, quantiles of z fitted on val, can.\n")
    s += [tails, ""]
    order_rows = [(f"{recipe_label(r)}, {kind}", name) for r in recipes
                  for name, kind in [(f"{r}-raw", "raw"), (r, "variance map (val)")]]
    order_table = order_probability_table(reports["test"], order_rows)
    if order_table:
        s.append("## Fringe-order errors against p_order_error (test split)\n")
        s.append("`p_order_error`, the probability of a wrong fringe order that hsure-infer derives from the "
                 "phase variances, judged by hsure-eval against the order errors that happened "
                 "([metrics.md](metrics.md)): right on average when its mean equals the observed rate; AUROC 0.5 "
                 "knows nothing, 1 separates them; precision and recall of masking the pixels with p > 0.5, and the "
                 "order-error rate of the pixels left.\n")
        s += [order_table, ""]
    s.append("## Targets of the accuracy benchmark at this scale (test split, every seed)\n")
    for r in recipes:
        s += [f"**{recipe_label(r)}**\n", targets(reports["test"], r, out), ""]
    s.append("## How this page is made\n")
    s.append("`bench/accuracy_levers.sh [OUT]` simulates the two datasets, trains ours and every lever for each seed "
             "(resumable: rerun it to continue), predicts, fits the variance maps on the val split, evaluates each "
             "seed with `hsure-eval` into `OUT/report/s<seed>-<set>/` and runs `bench/accuracy_levers_report.py`. "
             "Set `HSURE_LEVERS` to the levers to measure and `HSURE_LEVERS_UNET=0` to leave out the enhanced U-Net. Run "
             "it alone on the machine.")
    open(doc, "w").write("\n".join(s) + "\n")


if __name__ == "__main__":
    main()
