"""HDF5 files compared with h5py, independently of our reader.

  h5_equal.py A B               every dataset (bit for bit, NaN included) and attribute
  h5_equal.py A B "d1 d2 ..."   only the named datasets, by value (NaN equal to NaN)

Exits non-zero, naming the first difference, when the files differ.
"""
import sys

import h5py
import numpy as np

a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
if len(sys.argv) > 3:
    differ = [k for k in sys.argv[3].split() if not np.array_equal(a[k][()], b[k][()], equal_nan=True)]
    if differ:
        print("differ:", " ".join(differ))
    sys.exit(1 if differ else 0)


def items(f):
    out = {}
    f.visititems(lambda n, o: out.__setitem__(n, o))
    return out


ia, ib = items(a), items(b)
assert sorted(ia) == sorted(ib), (sorted(ia), sorted(ib))
for n, o in ia.items():
    if isinstance(o, h5py.Dataset):
        x, y = o[()], ib[n][()]
        assert x.dtype == y.dtype and x.shape == y.shape, n
        if x.dtype == object:
            assert list(x) == list(y), n
        else:
            assert x.tobytes() == y.tobytes(), n
    assert sorted(o.attrs) == sorted(ib[n].attrs), n
assert sorted(a.attrs) == sorted(b.attrs), (sorted(a.attrs), sorted(b.attrs))
for k in a.attrs:
    assert np.array_equal(np.asarray(a.attrs[k]), np.asarray(b.attrs[k])), k
print("equal", len(ia))
