"""Every file records the code that made it.

  file_version.py "LINE" FILE...

LINE is what `--version` prints; each HDF5 file's hsure_version and
git_commit attributes, read with h5py, must give the same line.
"""
import sys

import h5py

line = sys.argv[1].strip()
for path in sys.argv[2:]:
    f = h5py.File(path, "r")
    got = "hsure %s (commit %s)" % (f.attrs["hsure_version"], f.attrs["git_commit"])
    assert got == line, (path, got, line)
