"""tifffile as an independent reader of our three-channel float TIFF.

  xyz_tiff.py FILE

The test writes a 4 x 6 map whose pixel i holds (0.001 i, -12.5 + i,
400.25 + i) in float32: the samples must come back as X, Y, Z exactly.
"""
import sys

import numpy as np
import tifffile

a = tifffile.imread(sys.argv[1])
i = np.arange(24, dtype=np.float32).reshape(4, 6)
ok = a.shape == (4, 6, 3) and a.dtype == np.float32
ok = ok and np.array_equal(a[..., 0], np.float32(0.001) * i)
ok = ok and np.array_equal(a[..., 1], np.float32(-12.5) + i)
ok = ok and np.array_equal(a[..., 2], np.float32(400.25) + i)
sys.exit(0 if ok else 1)
