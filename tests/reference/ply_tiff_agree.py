"""numpy as an independent reader of reconstruct's point cloud and XYZ map.

  ply_tiff_agree.py OUT COUNT

OUT/points.ply must be binary little-endian with five float properties per
vertex (x, y, z, height_mm, phase) and COUNT vertices, one per finite pixel of
OUT/xyz.tiff, with the same coordinates and z equal to height_mm.
"""
import sys

import numpy as np
import tifffile

out, count = sys.argv[1], int(sys.argv[2])
d = open(out + "/points.ply", "rb").read()
head, body = d.split(b"end_header\n", 1)
assert b"binary_little_endian" in head
v = np.frombuffer(body, dtype="<f4").reshape(-1, 5)
xyz = tifffile.imread(out + "/xyz.tiff")
ok = np.isfinite(xyz[..., 2])
assert v.shape[0] == ok.sum() == count, (v.shape, ok.sum(), count)
assert np.allclose(v[:, :3], xyz[ok]) and np.allclose(v[:, 2], v[:, 3])
