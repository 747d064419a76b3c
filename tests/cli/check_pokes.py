"""Checks nlcs poke files (schema nlcs.pokes) with h5py and numpy; run by tests/cli/acquire.sh.

usage: check_pokes.py valid POKES.h5 [--complete] [--min-completed N]
       check_pokes.py same A.h5 B.h5          every completed poke equal, bit for bit
       check_pokes.py prefix PART.h5 WHOLE.h5 PART's completed pokes equal WHOLE's first ones
       check_pokes.py faults POKES.h5 N [KIND...] N faults recorded, all recovered, of these kinds
       check_pokes.py fits POKES.h5 DIR       write POKES.h5 as a lab's FITS folder (docs/hardware.md)
       check_pokes.py layout POKES.h5 [--full-frames] [--means] [--journal]
                                              schema 2 storage: integer sums (or float32 means)
                                              of the ROIs, one chunk per poke; whole frames only
                                              with --full-frames; a complete file compressed
                                              (shuffle + deflate + Fletcher-32), or with
                                              --journal (--no-compress, unfinished) unfiltered
                                              chunks allocated at creation
Exit status 0 if the check holds; an assertion names what failed.
"""
import sys

import h5py
import numpy as np


def valid(path, complete=False, min_completed=0):
    """The schema, NeXus groups, sampling attributes; completed pokes are finite."""
    f = h5py.File(path, "r")
    assert f.attrs["nlcs_schema"] == "nlcs.pokes" and f.attrs["nlcs_schema_version"] in (1, 2), dict(f.attrs)
    e = f["entry"]
    planned, done = int(e.attrs["num_planned"]), int(e.attrs["completed"])
    assert 0 <= done <= planned, (done, planned)
    assert bool(e.attrs["complete"]) == (done == planned), (done, planned, e.attrs["complete"])
    assert not complete or done == planned, f"{path}: {done} of {planned} pokes"
    assert done >= min_completed, f"{path}: only {done} pokes completed"
    frames = ["pokes"] if "data" in e["pokes"] else []
    for name in frames + ["channels/" + c for c in e["channels"].attrs["order"]]:
        g = e[name]
        assert g.attrs["NX_class"] == "NXdata" and g.attrs["signal"] in g, name
        d = g["data"]
        for a in ("units", "pitch_m", "plane"):
            assert a in d.attrs, (name, a)
        assert d.shape[0] == planned and d.chunks[0] == 1, (name, d.shape, d.chunks)
        assert np.isfinite(d[:done]).all(), f"{name}: a completed poke holds NaN"
    assert np.isfinite(e["pokes/applied_command"][:done]).all()
    assert e["plan/commands"].shape == (planned, e.attrs["num_actuators"])
    return done


def mean_adu(e, d, n):
    """Pokes [0, n) of a frame dataset as mean ADU per frame: v2 integer sums over
    frames_per_poke, float32 means (v1, or v2 of expected values) as stored."""
    x = d[:n].astype(np.float64)
    return x / int(e.attrs["frames_per_poke"]) if d.dtype.kind == "u" else x


def completed(path):
    e = h5py.File(path, "r")["entry"]
    n = int(e.attrs["completed"])
    out = {"pokes/applied_command": e["pokes/applied_command"][:n]}
    if "data" in e["pokes"]:
        out["pokes/data"] = mean_adu(e, e["pokes/data"], n)
    for c in e["channels"].attrs["order"]:
        out["channels/" + c] = mean_adu(e, e["channels/" + c + "/data"], n)
    out["plan/commands"] = e["plan/commands"][:]
    out["plan/patterns"] = e["plan/patterns"][:]
    return n, out


def same(a, b, prefix=False):
    na, da = completed(a)
    nb, db = completed(b)
    assert prefix or na == nb, (na, nb)
    assert na <= nb, (na, nb)
    for k in da:
        if k == "pokes/data" and k not in db:
            continue  # whole frames in one file only: the ROIs compare
        x, y = da[k], db[k][: len(da[k])] if k.startswith(("pokes", "channels")) else db[k]
        assert x.shape == y.shape and np.array_equal(x, y), f"{a} and {b} differ in {k}"


def faults(path, n, kinds):
    g = h5py.File(path, "r")["entry/faults"]
    m = int(g.attrs["num_faults"])
    assert m == n, f"{path}: {m} faults, expected {n}"
    assert (g["recovered"][:m] == 1).all(), g["recovered"][:m]
    got = {k.decode() for k in g["kind"][:m]}
    assert not kinds or got == set(kinds), got


def to_fits(path, folder):
    """One 2-D FITS image per poke (BITPIX -32, big-endian), the flat first, and manifest.csv."""
    import os
    e = h5py.File(path, "r")["entry"]
    os.makedirs(folder, exist_ok=True)
    n = int(e.attrs["completed"])
    frames = int(e.attrs["frames_per_poke"])
    if "data" in e["pokes"]:
        data = mean_adu(e, e["pokes/data"], n)
    else:  # the ROIs on a frame at the bias level, as nlcs's replay builds it
        nx, ny = (int(v) for v in e["detector"].attrs["size"])
        data = np.full((n, ny, nx), float(e["detector"].attrs["bias_adu"]))
        for c in e["channels"].attrs["order"]:
            x0, y0, size = (int(v) for v in e["channels/" + c + "/data"].attrs["roi"])
            data[:, y0:y0 + size, x0:x0 + size] = mean_adu(e, e["channels/" + c + "/data"], n)
    applied = e["plan/commands"][:n]  # the commands sent, as a lab logs them
    rows = []
    for p in range(n):
        name = f"poke{p:04d}.fits"
        image = data[p].astype(">f4")
        cards = [("SIMPLE", "T"), ("BITPIX", "-32"), ("NAXIS", "2"), ("NAXIS1", str(image.shape[1])),
                 ("NAXIS2", str(image.shape[0])), ("BUNIT", "'ADU     '"),
                 ("NFRAMES", str(frames))]
        header = "".join(f"{k:<8}= {v:>20}".ljust(80) for k, v in cards) + "END".ljust(80)
        header = header.ljust((len(header) + 2879) // 2880 * 2880)
        # FITS rows run from the bottom (NAXIS2 = 1 is y = 0): the same as nlcs's row 0.
        body = image.tobytes()
        body += b"\0" * ((-len(body)) % 2880)
        with open(os.path.join(folder, name), "wb") as out:
            out.write(header.encode("ascii") + body)
        rows.append(name + "," + ",".join(repr(float(v)) for v in applied[p]))
    det = e["detector"].attrs
    with open(os.path.join(folder, "manifest.csv"), "w") as out:
        out.write("# nlcs FITS poke folder v1\n")
        out.write(f"# pattern = {e.attrs['pattern']}\n")
        out.write(f"# amplitude_m = {float(e.attrs['amplitude_m'])!r}\n")
        out.write(f"# frames_per_poke = {int(e.attrs['frames_per_poke'])}\n")
        out.write(f"# bias_adu = {float(det['bias_adu'])!r}\n")
        out.write(f"# gain_e_per_adu = {float(det['gain_e_per_adu'])!r}\n")
        out.write("file," + ",".join(f"a{k}" for k in range(applied.shape[1])) + "\n")
        out.write("\n".join(rows) + "\n")


def layout(path, full_frames=False, means=False, journal=False):
    f = h5py.File(path, "r")
    assert f.attrs["nlcs_schema_version"] == 2, dict(f.attrs)
    e = f["entry"]
    assert ("data" in e["pokes"]) == full_frames, f"{path}: whole frames stored: {'data' in e['pokes']}"
    assert int(e.attrs["full_frames"]) == int(full_frames)
    frames = int(e.attrs["frames_per_poke"])
    max_adu = float(e["detector"].attrs["max_adu"])
    n = int(e.attrs["completed"])
    names = ["channels/" + c + "/data" for c in e["channels"].attrs["order"]]
    for name in names + (["pokes/data"] if full_frames else []):
        d = e[name]
        want = np.float32 if means else (np.uint16 if frames * max_adu <= 65535 else np.uint32)
        assert d.dtype == want, (name, d.dtype, want)
        assert d.chunks == (1,) + d.shape[1:], (name, d.chunks)
        if journal:
            # Unfiltered and allocated at creation: storing a poke never changes the file's structure.
            assert int(e.attrs["compressed"]) == 0
            assert not d.shuffle and d.compression is None and not d.fletcher32, (name, d.compression)
            assert d.id.get_storage_size() == d.size * d.dtype.itemsize, (name, d.id.get_storage_size())
        else:
            # Rewritten once complete: every chunk shuffled, deflated and checksummed.
            assert int(e.attrs["compressed"]) == 1 and int(e.attrs["complete"]) == 1
            assert d.shuffle and d.compression == "gzip" and d.fletcher32, (name, d.compression)
            assert d.id.get_storage_size() < d.size * d.dtype.itemsize, (name, d.id.get_storage_size())
        x = d[:n]
        assert (x >= 0).all() and (x <= (1 if means else frames) * max_adu).all(), name
        if not means:
            assert int(d.attrs["frames_summed"]) == frames, name


cmd = sys.argv[1]
if cmd == "valid":
    args = sys.argv[2:]
    valid(args[0], "--complete" in args,
          int(args[args.index("--min-completed") + 1]) if "--min-completed" in args else 0)
elif cmd == "same":
    same(sys.argv[2], sys.argv[3])
elif cmd == "prefix":
    same(sys.argv[2], sys.argv[3], prefix=True)
elif cmd == "faults":
    faults(sys.argv[2], int(sys.argv[3]), sys.argv[4:])
elif cmd == "layout":
    layout(sys.argv[2], "--full-frames" in sys.argv[3:], "--means" in sys.argv[3:], "--journal" in sys.argv[3:])
elif cmd == "fits":
    to_fits(sys.argv[2], sys.argv[3])
else:
    sys.exit(f"unknown check {cmd}")
