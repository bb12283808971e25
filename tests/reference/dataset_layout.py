"""The simulated dataset's HDF5 layout, read with h5py (docs/dataset.md).

  dataset_layout.py FILE SCENES

SCENES scenes of the CPU rig (128 x 128, fringe counts 32/8/1): uint8 hfcf,
float32 n_star chunked one scene at a time and gzip-compressed, the truth
group, an 8:1:1 split and one JSON scene description per scene.
"""
import json
import sys

import h5py
import numpy as np

f, scenes = h5py.File(sys.argv[1], "r"), int(sys.argv[2])
assert f["hfcf"].dtype == np.uint8 and f["hfcf"].shape == (scenes, 128, 128)
assert f["n_star"].dtype == np.float32 and f["n_star"].shape == (scenes, 3, 128, 128)
assert f["n_star"].chunks == (1, 3, 128, 128) and f["n_star"].compression == "gzip"
assert f["truth/height_mm"].shape == (scenes, 128, 128)
assert sorted(np.bincount(f["split"][()])) == sorted([round(0.8 * scenes), round(0.1 * scenes),
                                                      scenes - round(0.8 * scenes) - round(0.1 * scenes)])
assert list(f.attrs["fringe_counts"]) == [32, 8, 1]
assert f.attrs["frequency_names"] == "high,mid,low"
json.loads(f["scene_json"][0])
