"""One value of an HDF5 dataset, read with h5py.

  h5_value.py FILE DATASET SHAPE INDEX VALUE     (SHAPE, INDEX: comma-separated)

Exits non-zero unless the dataset has that shape and that value at INDEX.
"""
import sys

import h5py

a = h5py.File(sys.argv[1], "r")[sys.argv[2]][()]
shape = tuple(int(x) for x in sys.argv[3].split(","))
index = tuple(int(x) for x in sys.argv[4].split(","))
sys.exit(0 if a.shape == shape and a[index] == float(sys.argv[5]) else 1)
