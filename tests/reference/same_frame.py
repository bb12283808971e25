"""A captured frame measured alone against the same scene measured in a dataset.

  same_frame.py DATASET_PREDICTION CAPTURE_PREDICTION

The row of scene 0 in the first file and the only frame of the second must
hold the same phase_abs and s2_phi (NaN equal to NaN).
"""
import sys

import h5py
import numpy as np

a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
i = list(a["scene_index"][()]).index(0)
ok = np.array_equal(a["phase_abs"][i], b["phase_abs"][0], equal_nan=True)
ok &= np.array_equal(a["s2_phi"][i], b["s2_phi"][0], equal_nan=True)
sys.exit(0 if ok else 1)
