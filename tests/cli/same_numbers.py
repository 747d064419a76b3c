#!/usr/bin/python3
"""Exits 1 unless two nlcs HDF5 files hold the same numbers, bit for bit.

usage: same_numbers.py A.h5 B.h5

Every group, dataset and attribute must exist in both, with the same type,
shape and bytes, except those docs/hdf5-schema.md ("Reproducibility") names
as time-dependent: the provenance's utc_time and wall-clock durations
(attributes or datasets named `seconds` or ending in `_seconds`).
"""
import sys

import h5py
import numpy as np


def time_dependent(name):
    leaf = name.rsplit("/", 1)[-1]
    return leaf in ("utc_time", "seconds") or leaf.endswith("_seconds")


def as_bytes(value, f):
    """A value's type and exact bytes (NaN payloads and signed zeros
    included); an object reference (a dimension scale's DIMENSION_LIST and
    REFERENCE_LIST) as the path it points to in `f`."""
    if isinstance(value, (bytes, str)):
        return ("text", value.encode() if isinstance(value, str) else value)
    if isinstance(value, h5py.Reference):
        return ("reference", f[value].name if value else None)
    a = np.asarray(value)
    if a.dtype.names:  # compound (REFERENCE_LIST: dataset reference, dimension)
        return ("records", a.shape, [tuple(as_bytes(r[n], f) for n in a.dtype.names) for r in a.ravel()])
    if a.dtype.kind == "O":  # variable-length strings, references, or arrays of them
        return ("objects", a.shape, [as_bytes(x, f) for x in a.ravel()])
    return (a.dtype.str, a.shape, a.tobytes())


def differences(path_a, path_b):
    found = []
    with h5py.File(path_a, "r") as a, h5py.File(path_b, "r") as b:
        def objects(f):
            names = {"/": f["/"]}
            f.visititems(lambda name, obj: names.__setitem__("/" + name, obj))
            return names
        oa, ob = objects(a), objects(b)
        for name in sorted(set(oa) ^ set(ob)):
            found.append(f"{name}: only in {'the first' if name in oa else 'the second'} file")
        for name in sorted(set(oa) & set(ob)):
            x, y = oa[name], ob[name]
            if isinstance(x, h5py.Dataset) != isinstance(y, h5py.Dataset):
                found.append(f"{name}: a dataset in one file, a group in the other")
                continue
            if isinstance(x, h5py.Dataset) and not time_dependent(name):
                if as_bytes(x[()], a) != as_bytes(y[()], b):
                    diff = ""
                    if x.dtype.kind in "fiu" and x.shape == y.shape:
                        d = np.abs(x[()].astype(float) - y[()].astype(float))
                        diff = f" (max |difference| {np.nanmax(d) if d.size else 0:.3g})"
                    found.append(f"{name}: data differ{diff}")
            for key in sorted(set(x.attrs) ^ set(y.attrs)):
                found.append(f"{name} attribute {key}: only in one file")
            for key in sorted(set(x.attrs) & set(y.attrs)):
                if not time_dependent(key) and as_bytes(x.attrs[key], a) != as_bytes(y.attrs[key], b):
                    found.append(f"{name} attribute {key}: differs ({x.attrs[key]!r} vs {y.attrs[key]!r})"[:300])
    return found


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[2])
        return 2
    found = differences(sys.argv[1], sys.argv[2])
    for line in found:
        print(f"{sys.argv[1]} vs {sys.argv[2]}: {line}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
