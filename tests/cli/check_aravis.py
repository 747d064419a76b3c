"""Checks poke files taken from Aravis's GigE Vision simulator; run by tests/cli/aravis.sh.

usage: check_aravis.py frames POKES.h5 NX NY BITS SOURCE   complete; an NX x NY detector; every
                                                           stored frame (NY x NX, with
                                                           --full-frames, not flat) and ROI of
                                                           integers in [0, 2^BITS - 1]; the
                                                           source names SOURCE
       check_aravis.py faults POKES.h5 KINDS MIN [--open]  at least MIN faults of the first of
                                                           KINDS (comma-separated), none of
                                                           another; all recovered unless --open
       check_aravis.py partial POKES.h5                    unfinished, at least one poke kept
Exit status 0 if the check holds; an assertion names what failed.
"""
import sys

import h5py
import numpy as np


def frames(path, nx, ny, bits, source):
    e = h5py.File(path, "r")["entry"]
    planned, done = int(e.attrs["num_planned"]), int(e.attrs["completed"])
    assert done == planned and bool(e.attrs["complete"]), f"{path}: {done} of {planned} pokes"
    src = e.attrs["source"]
    src = src.decode() if isinstance(src, bytes) else str(src)
    assert source in src, f"{path}: source {src!r} does not name {source!r}"
    assert tuple(e["detector"].attrs["size"]) == (nx, ny), f"{path}: detector {e['detector'].attrs['size']}"
    # Whole frames (--full-frames), else the channel ROIs the camera's frames were cut to.
    stored = [e["pokes/data"]] if "data" in e["pokes"] else []
    stored += [e["channels/" + c + "/data"] for c in e["channels"].attrs["order"]]
    if "data" in e["pokes"]:
        assert stored[0].shape[1:] == (ny, nx), f"{path}: frames {stored[0].shape[1:]}, expected {(ny, nx)}"
    top = 2 ** bits - 1
    for d in stored:
        for p in range(done):
            f = d[p].astype(np.float64)
            assert np.isfinite(f).all() and (f == np.round(f)).all(), f"{d.name} poke {p}: not integer ADU"
            assert f.min() >= 0 and f.max() <= top, f"{d.name} poke {p}: values {f.min()}..{f.max()} beyond 0..{top}"
            # The simulator's test pattern has flat stretches an ROI may fall on; a whole frame never is.
            assert f.max() > f.min() or d.name != "/entry/pokes/data", f"poke {p}: a flat frame"
    return done


def faults(path, kinds, minimum, open_ok):
    allowed = kinds.split(",")
    g = h5py.File(path, "r")["entry/faults"]
    m = int(g.attrs["num_faults"])
    got = [k.decode() if isinstance(k, bytes) else str(k) for k in g["kind"][:m]]
    assert set(got) <= set(allowed), f"{path}: fault kinds {set(got)}, expected only {allowed}"
    # A frame that arrived incomplete is faulted once: the next frame is no
    # counter jump. Frames the link loses whole still make jumps, but rarely
    # (1 or 2 in 40-50 faults on the lossy run); when every incomplete frame made
    # one, they were half of all faults.
    messages = [x.decode() if isinstance(x, bytes) else str(x) for x in g["message"][:m]]
    jumps = [x for x in messages if "frame counter jumped" in x]
    assert len(jumps) <= m // 4, f"{path}: {len(jumps)} of {m} faults are counter jumps, e.g. {jumps[0]}"
    n = got.count(allowed[0])
    assert n >= minimum, f"{path}: {n} faults of kind {allowed[0]}, expected at least {minimum}"
    assert open_ok or (g["recovered"][:m] == 1).all(), g["recovered"][:m]


def partial(path):
    e = h5py.File(path, "r")["entry"]
    planned, done = int(e.attrs["num_planned"]), int(e.attrs["completed"])
    assert 1 <= done < planned and not bool(e.attrs["complete"]), (done, planned)
    for c in e["channels"].attrs["order"]:
        assert np.isfinite(e["channels/" + c + "/data"][:done].astype(np.float64)).all()


cmd = sys.argv[1]
if cmd == "frames":
    frames(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6])
elif cmd == "faults":
    faults(sys.argv[2], sys.argv[3], int(sys.argv[4]), "--open" in sys.argv[5:])
elif cmd == "partial":
    partial(sys.argv[2])
else:
    sys.exit(f"unknown check {cmd}")
