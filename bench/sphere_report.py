#!/usr/bin/python3
"""docs/sphere.md from the outputs of bench/sphere.sh: spheres of known radius measured by the networks through
the recovered and through the exact calibration.

    bench/sphere_report.py OUT DOC

Per scene: the sphere's true radius (the scene's description in the simulated dataset), and for each
calibration the radius and RMS of a least-squares sphere fitted to the measured XYZ over the sphere's pixels
(its 3-pixel rim, its shadow and the pixels the measurement masks out left out)."""
import json
import os
import subprocess
import sys

import h5py
import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares


def fit_sphere(p):
    """(radius, RMS of |p - c| - r, residuals): the algebraic fit, then the geometric one from it."""
    A = np.c_[2 * p, np.ones(len(p))]
    x, *_ = np.linalg.lstsq(A, (p ** 2).sum(1), rcond=None)
    c0, r0 = x[:3], np.sqrt(x[3] + x[:3] @ x[:3])
    sol = least_squares(lambda q: np.linalg.norm(p - q[:3], axis=1) - q[3], np.r_[c0, r0], xtol=1e-12, ftol=1e-12)
    return sol.x[3], float(np.sqrt(np.mean(sol.fun ** 2))), sol.fun


def fit_sphere_clipped(p):
    """The fit again without the points beyond 3 RMS of the last fit, until none is left out anew: (radius,
    RMS, fraction of the points left out). A fringe-order error moves a point by a whole fringe's height, so a
    few of them pull a least-squares sphere far off."""
    keep = np.ones(len(p), bool)
    for _ in range(20):
        r, rms, res = fit_sphere(p[keep])
        inside = np.zeros(len(p), bool)
        inside[np.flatnonzero(keep)[np.abs(res) <= 3 * rms]] = True
        if inside.sum() == keep.sum():
            break
        keep = inside
    return r, rms, 1 - keep.mean()


def sphere_rows(out, suffix=""):
    """Per sphere, its fits and height errors through both calibrations, from the networks of one budget
    (suffix "": the recipe's 44 epochs; "-88": twice the epochs)."""
    truth = h5py.File(os.path.join(out, "spheres.h5"), "r")
    preds = {c: h5py.File(os.path.join(out, f"pred-{c}{suffix}.h5"), "r") for c in ("recovered", "exact")}
    rows = []
    for row in range(preds["exact"]["scene_index"].shape[0]):
        scene = int(preds["exact"]["scene_index"][row])
        objects = json.loads(truth["scene_json"][scene])["objects"]
        radius = next(o["size"][0] for o in objects if o["shape"] == "sphere")
        sphere = (truth["truth/object_id"][scene] == 1) & (truth["truth/shadow"][scene] == 0)
        sphere = ndimage.binary_erosion(sphere, structure=disc(3))
        cells = {"scene": scene, "radius": radius}
        # Heights against the rendered truth over the sphere: the networks' and phase shifting's (the
        # labels of the import with the exact calibration).
        labels = h5py.File(os.path.join(out, "spheres-exact.h5"), "r")
        h_true = truth["truth/height_mm"][scene]
        where = radial_position(sphere, h_true)
        for name, h in (("net", preds["exact"]["height_mm"][row]), ("psp", labels["height_psp_mm"][scene])):
            ok = sphere & np.isfinite(h) & np.isfinite(h_true)
            e = np.abs(h[ok] - h_true[ok])
            cells[name] = (float(e.mean()), float((e > 1).mean()))
            cells[name + "_profile"] = (where[ok], (h - h_true)[ok])
            if name == "net":
                gy, gx = np.gradient(h_true.astype(np.float64))
                cells["net_height"], cells["net_slope"] = h_true[ok], np.hypot(gx, gy)[ok]
                cells["net_error"] = (h - h_true)[ok]
                # A fringe-order error: the absolute high-frequency phase off by more than half a fringe.
                cells["net_order"] = (np.abs(preds["exact"]["phase_abs"][row][0] - truth["truth/phase"][scene][0])
                                      > np.pi)[ok]
        for c, f in preds.items():
            ok = sphere & (f["mask_pred"][row] > 0)
            xyz = f["xyz"][row].transpose(1, 2, 0)[ok].astype(np.float64)
            xyz = xyz[np.isfinite(xyz).all(1)]
            r, rms, _ = fit_sphere(xyz)
            cells[c] = (r, rms, len(xyz)) + fit_sphere_clipped(xyz)
        rows.append(cells)
    return rows


def radial_position(sphere, h_true):
    """Per pixel, its distance in the image from the sphere's apex (its highest true point) over the largest
    such distance within the fitted pixels: 0 at the apex, 1 at the edge of the pixels fitted."""
    y, x = np.nonzero(sphere)
    apex = np.unravel_index(np.argmax(np.where(sphere, h_true, -np.inf)), h_true.shape)
    d = np.hypot(*np.mgrid[:h_true.shape[0], :h_true.shape[1]] - np.array(apex)[:, None, None])
    return d / d[y, x].max()


PROFILE_BINS = (0, 0.2, 0.4, 0.6, 0.8, 1.0001)


def profile_table(rows):
    """The networks' height error over the spheres by the distance from the apex: where the shape goes wrong."""
    lines = ["| distance from the apex / fitted edge | share of the pixels | networks: mean error (mm) | networks: "
             "MAE (mm) | networks: pixels off by > 1 mm | phase shifting: mean error (mm) |",
             "|---|---|---|---|---|---|"]
    where = {n: np.concatenate([r[n + "_profile"][0] for r in rows]) for n in ("net", "psp")}
    err = {n: np.concatenate([r[n + "_profile"][1] for r in rows]) for n in ("net", "psp")}
    for lo, hi in zip(PROFILE_BINS[:-1], PROFILE_BINS[1:]):
        b = {n: (where[n] >= lo) & (where[n] < hi) for n in where}
        e = err["net"][b["net"]]
        lines.append(f"| {lo:.1f}-{min(hi, 1):.1f} | {b['net'].mean():.2f} | {e.mean():+.3f} | {np.abs(e).mean():.3f} "
                     f"| {100 * (np.abs(e) > 1).mean():.1f}% | {err['psp'][b['psp']].mean():+.4f} |")
    return "\n".join(lines)


VARIANTS = [("-88", "twice the epochs (88 epochs, one 64-epoch cycle then 8-epoch cycles, snapshots 64, 72, 80, "
                    "88, beta warm-up 24 epochs)"),
            ("-matched", "trained on scenes like the part (configs/scenes/demo.yaml with spheres three times as "
                         "likely as each other shape and objects 3-9 mm tall instead of 1-6 mm; 100 scenes, seed 22)")]


def variant_table(rows, variants):
    """The same spheres through the exact calibration, measured by the recipe's networks and by each variant's."""
    names = ["recipe"] + [suffix[1:] for suffix, _ in variants]
    lines = ["| scene | " + " | ".join(f"radius error, {n}: least squares, clipped" for n in names) +
             " | height MAE (mm), " + " / ".join(names) + " | pixels off by > 1 mm, " + " / ".join(names) + " |",
             "|---|" + "---|" * (len(names) + 2)]
    all_rows = [rows] + [r for _, r in variants]
    for k, r0 in enumerate(rows):
        per = [rs[k] for rs in all_rows]
        cells = [f"{100 * (r['exact'][0] / r['radius'] - 1):+.2f}%, {100 * (r['exact'][3] / r['radius'] - 1):+.2f}%"
                 for r in per]
        lines.append(f"| {r0['scene']} | " + " | ".join(cells) + " | " + " / ".join(f"{r['net'][0]:.3f}" for r in per)
                     + " | " + " / ".join(f"{100 * r['net'][1]:.1f}%" for r in per) + " |")
    return "\n".join(lines)


def pixel_errors(out, rows, suffix=""):
    """Over the spheres' fitted pixels: true height, true slope (mm per pixel), the networks' height error, whether
    it is a fringe-order error; and the heights of the training set's pixels."""
    train = h5py.File(os.path.join(out, "train-matched.h5" if suffix == "-matched" else "train.h5"), "r")
    th = train["truth/height_mm"][:]
    h, g, e, order = (np.concatenate([r[key] for r in rows]) for key in ("net_height", "net_slope", "net_error",
                                                                         "net_order"))
    return h, g, e, th[np.isfinite(th)], order


def error_summary(pixels):
    """One sentence: the error above 6 mm (where the training set has few pixels) and on the steep flanks."""
    h, g, e, th, order = pixels
    tall, steep, gross = h >= 6, g >= 0.3, np.abs(e) > 1
    return (f"above 6 mm ({100 * tall.mean():.0f}% of the fitted pixels; {100 * (th >= 6).mean():.2f}% of the "
            f"training set's pixels) the median error is {np.median(e[tall]):+.3f} mm; the flanks steeper than 0.3 mm "
            f"per pixel ({100 * steep.mean():.0f}% of the pixels) hold {100 * gross[steep].sum() / max(1, gross.sum()):.0f}% "
            f"of the pixels off by more than 1 mm ({100 * gross[steep].mean():.1f}% of them are); "
            f"{100 * (gross & order).sum() / max(1, gross.sum()):.0f}% of the pixels off by more than 1 mm are "
            "fringe-order errors, the rest the high-frequency wrapped phase itself")


def binned_error_table(pixels):
    """The networks' height error over the spheres' fitted pixels by the true height and by the true surface
    slope (height change per pixel), beside where the training set's heights lie."""
    h, g, e, th, order = pixels
    lines = ["| pixels | share of the pixels | mean error (mm) | median error (mm) | off by > 1 mm | fringe-order "
             "errors | training pixels at this height or above |", "|---|---|---|---|---|---|---|"]
    for label, unit, values, bins in (("true height", "mm", h, (0, 2, 4, 5, 6, 7, 99)),
                                      ("slope", "mm/px", g, (0, 0.1, 0.2, 0.3, 0.5, 99))):
        for lo, hi in zip(bins[:-1], bins[1:]):
            b = (values >= lo) & (values < hi)
            if not b.any():
                continue
            above = f"{100 * (th >= lo).mean():.2f}%" if values is h else "-"
            name = f"{label} {lo}-{hi} {unit}" if hi < 99 else f"{label} {lo} {unit} and more"
            lines.append(f"| {name} | {b.mean():.2f} | {e[b].mean():+.3f} | {np.median(e[b]):+.3f} | "
                         f"{100 * (np.abs(e[b]) > 1).mean():.1f}% | {100 * order[b].mean():.1f}% | {above} |")
    return "\n".join(lines)


def disc(r):
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= r * r


def main():
    out, doc = sys.argv[1], sys.argv[2]
    rows = sphere_rows(out)
    pixels = pixel_errors(out, rows)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    report = json.load(open(os.path.join(out, "calib.report.json")))
    s = ["# Spheres through a recovered calibration, measured by the networks\n",
         "Generated by `bench/sphere.sh` (`bench/sphere_report.py`; do not edit by hand). "
         f"Run: code `{commit}`, CPU {cpu}.\n",
         "The question: does a calibration that `hsure-calib` recovers from board captures measure as well as "
         "the rig's exact one? The rig is `configs/rigs/calib-256.yaml` without read or shot noise. Its 12 board "
         "poses (tilted by up to 40 degrees) are calibrated with `--distortion none` (joint reprojection RMS "
         f"{report['joint_rms_px']:.3f} px). The networks (one per frequency, `configs/cpu-accuracy.yaml` at "
         "256 x 256, seed 1) are trained on 100 scenes of `configs/scenes/demo.yaml` rendered on the recovered "
         "calibration, as [your-rig.md](your-rig.md) does. Six scenes of one sphere each are rendered by the "
         "true rig and imported twice, once with each calibration; `hsure-infer measure` gives the XYZ of both "
         "from the same network outputs, and a least-squares sphere is fitted to each over the sphere's pixels "
         "(its 3-pixel rim and its shadow left out). Phase shifting through the same recovered calibration is a "
         "test (tests/test_calib.cpp, [calibration.md](calibration.md)): radius within 0.06%, fit RMS equal to "
         "the exact calibration's.\n",
         "Each sphere is fitted to all its points (least squares) and again without the points beyond 3 RMS "
         "of the last fit, repeated until none is left out anew (the last columns; a fringe-order error moves a "
         "point by a whole fringe's height, and a few of them pull a least-squares sphere far off).\n",
         "| scene | true radius (mm) | pixels | recovered: radius error, RMS (mm) | exact: radius error, RMS (mm) "
         "| RMS recovered / exact | clipped, recovered: radius error, RMS (mm), left out | clipped, exact "
         "| clipped RMS recovered / exact | height MAE (mm): networks, phase shifting | networks: pixels off by > 1 mm |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]

    def err(r, fit):
        return 100 * (fit[0] / r["radius"] - 1)

    for r in rows:
        rec, ex = r["recovered"], r["exact"]
        s.append(f"| {r['scene']} | {r['radius']:.3f} | {rec[2]} | {err(r, rec):+.3f}%, {rec[1]:.4f} | "
                 f"{err(r, ex):+.3f}%, {ex[1]:.4f} | {rec[1] / ex[1]:.3f} | "
                 f"{err(r, rec[3:]):+.3f}%, {rec[4]:.4f}, {100 * rec[5]:.1f}% | "
                 f"{err(r, ex[3:]):+.3f}%, {ex[4]:.4f}, {100 * ex[5]:.1f}% | {rec[4] / ex[4]:.3f} | "
                 f"{r['net'][0]:.3f}, {r['psp'][0]:.4f} | {100 * r['net'][1]:.1f}% |")
    s.append("")
    for label, k in (("least squares", 0), ("clipped", 3)):
        rec_err = [abs(r["recovered"][k] / r["radius"] - 1) for r in rows]
        ex_err = [abs(r["exact"][k] / r["radius"] - 1) for r in rows]
        diff = [abs(r["recovered"][k] / r["exact"][k] - 1) for r in rows]
        ratio = [r["recovered"][k + 1] / r["exact"][k + 1] for r in rows]
        s.append(f"- {label}: |radius error| through the recovered calibration mean {100 * np.mean(rec_err):.3f}%, "
                 f"largest {100 * max(rec_err):.3f}% (target: within 0.2%, {sum(e <= 0.002 for e in rec_err)} of "
                 f"{len(rows)} spheres); through the exact one mean {100 * np.mean(ex_err):.3f}%, largest "
                 f"{100 * max(ex_err):.3f}%; the two radii differ by at most {100 * max(diff):.3f}%. Fit RMS, "
                 f"recovered / exact: {min(ratio):.3f} to {max(ratio):.3f} (target: at most 1.2, "
                 f"{sum(x <= 1.2 for x in ratio)} of {len(rows)}).")
    net = [r["net"][0] for r in rows]
    psp = [r["psp"][0] for r in rows]
    s.append("- One training realisation (seed 1): the comparison is paired (the same network outputs through "
             "both calibrations), so it measures the calibration, not the networks; the radius error through the "
             "exact calibration is the networks' own.")
    s.append(f"- The networks' own error: height MAE over the spheres {min(net):.2f}-{max(net):.2f} mm against "
             f"{min(psp):.3f}-{max(psp):.3f} mm for phase shifting, with up to "
             f"{100 * max(r['net'][1] for r in rows):.0f}% of a sphere's pixels off by more than 1 mm. Networks "
             "trained on 80 images of 256 x 256 for 44 epochs are far less accurate on these spheres than the "
             "accuracy benchmark's on its test split (144 images of 128 x 128: a height MAE of about 0.05 mm). "
             f"Where (the tables below): {error_summary(pixels)}. The spheres are taller and steeper than "
             "most of what the training scenes hold (objects 1-6 mm, one sphere in seven shapes), so the networks "
             "measure them too flat: the apex too low, the flanks too high. The radius target needs networks that "
             "measure a sphere to a few micrometres; what this page shows is that the recovered calibration adds "
             "nothing measurable to the networks' error.\n")
    s.append("Where on the sphere the networks go wrong: their height error (networks minus truth, through the "
             "exact calibration) over the six spheres' fitted pixels, by the distance from the apex in the image "
             "(the highest true point) over the largest such distance. A sphere measured too flat (its radius "
             "too large) has its apex too low and its flanks too high; an error of the same sign everywhere moves "
             "the sphere instead of changing its radius.\n")
    s.append(profile_table(rows) + "\n")
    s.append("By the true height and the surface's slope (the same pixels and networks; the last column: the share "
             "of the training set's pixels at that height or above):\n")
    s.append(binned_error_table(pixels) + "\n")
    variants = [(suffix, sphere_rows(out, suffix), label) for suffix, label in VARIANTS
                if os.path.exists(os.path.join(out, f"pred-exact{suffix}.h5"))]
    if variants:
        s.append("## Other networks on the same spheres\n")
        s.append("Measured through the exact calibration by networks of the same recipe, each changed in one way: "
                 + "; ".join(f"**{suffix[1:]}**: {label}" for suffix, _, label in variants) +
                 " (`HSURE_SPHERE_VARIANTS`, below).\n")
        s.append(variant_table(rows, [(suffix, r) for suffix, r, _ in variants]) + "\n")
        for suffix, vrows, _ in variants:
            mean = [np.mean([abs(r["exact"][k] / r["radius"] - 1) for r in rs]) for rs in (rows, vrows) for k in (0, 3)]
            s.append(f"- {suffix[1:]}: mean |radius error|, least squares / clipped, {100 * mean[2]:.2f}% / "
                     f"{100 * mean[3]:.2f}% against the recipe's {100 * mean[0]:.2f}% / {100 * mean[1]:.2f}%; height "
                     f"MAE over the spheres {np.mean([r['net'][0] for r in vrows]):.3f} mm against "
                     f"{np.mean([r['net'][0] for r in rows]):.3f} mm (mean of the six).")
        s.append("")
        for suffix, vrows, _ in variants:
            vpixels = pixel_errors(out, vrows, suffix)
            s.append(f"Where the error is, {suffix[1:]}: {error_summary(vpixels)}.\n")
            s.append(profile_table(vrows) + "\n")
            s.append(binned_error_table(vpixels) + "\n")
    s.append("## How this page is made\n")
    s.append("`bench/sphere.sh [OUT]` captures the board, calibrates, simulates the training set and the spheres, "
             "trains the three networks (resumable: rerun it to continue; `HSURE_SPHERE_VARIANTS=\"44 88 matched\"` also "
             "trains and measures those of twice the epochs and those trained on scenes like the part), measures, and runs "
             "`bench/sphere_report.py OUT docs/sphere.md`. Run it alone: two heavy jobs on 2 cores slow each other "
             "several times.")
    with open(doc + ".partial", "w") as f:
        f.write("\n".join(s) + "\n")
    os.replace(doc + ".partial", doc)


if __name__ == "__main__":
    main()
