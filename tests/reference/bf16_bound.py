"""The bf16 fast path against the fp32 eager networks (docs/performance.md's bounds).

  bf16_bound.py DATASET EAGER BF16

Per frequency, against the dataset's exact phase over its mask: the change of
the wrapped-phase MAE (< 0.002 rad), of the order-error rate (< 0.1 points)
and the median relative change of s_phi (< 5%). Prints the three per
frequency; exits non-zero when any bound is exceeded.
"""
import sys

import h5py
import numpy as np

d, a, b = (h5py.File(p, "r") for p in sys.argv[1:4])
ok = True
for f in range(3):
    ea = eb = oa = ob = n = 0
    for r, s in enumerate(a["scene_index"][()]):
        m = (d["mask"][s] > 0) & np.isfinite(d["truth/phase"][s, f])
        t = d["truth/phase"][s, f][m]
        ea += np.abs(np.angle(np.exp(1j * (a["phase_wrapped"][r, f][m] - t)))).sum()
        eb += np.abs(np.angle(np.exp(1j * (b["phase_wrapped"][r, f][m] - t)))).sum()
        oa += (np.abs(a["phase_abs"][r, f][m] - t) > np.pi).sum()
        ob += (np.abs(b["phase_abs"][r, f][m] - t) > np.pi).sum()
        n += m.sum()
    sa, sb = np.sqrt(a["s2_phi"][:, f]), np.sqrt(b["s2_phi"][:, f])
    rel = np.nanmedian(np.abs(sb - sa) / sa)
    print(f, abs(ea - eb) / n, 100 * abs(oa - ob) / n, rel)
    ok &= abs(ea - eb) / n < 0.002 and 100 * abs(oa - ob) / n < 0.1 and rel < 0.05
sys.exit(0 if ok else 1)
