#!/usr/bin/python3
"""Writes the seed corpora in fuzz/corpus/<target>/ (docs/fuzzing.md).

  /usr/bin/python3 fuzz/make_corpus.py

Seeds: the shipped scenes as bundles with their includes (fuzz_scene), unit
strings (fuzz_units), small FITS files written by hand, one per layout the
reader handles (fuzz_fits), replay manifests (fuzz_manifest), and edit
scripts for the structure-aware HDF5 targets (fuzz/h5_tree.h: the empty
input is the valid baseline file). Reproducers of fixed findings live beside
them as regression-*; this script leaves those alone.
"""
import gzip
import os
import random
import re
import struct

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
CORPUS = os.path.join(HERE, "corpus")


def put(target, name, data):
    folder = os.path.join(CORPUS, target)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def clear(target):
    folder = os.path.join(CORPUS, target)
    if os.path.isdir(folder):
        for name in os.listdir(folder):
            if not name.startswith("regression-"):
                os.remove(os.path.join(folder, name))


# ---------------------------------------------------------------- scenes

INCLUDE = re.compile(r'^\s*include\s*=\s*\[(.*?)\]', re.M)


def includes(path):
    text = open(path, encoding="utf-8").read()
    found = []
    for m in INCLUDE.finditer(text):
        found += re.findall(r'"([^"]*)"', m.group(1))
    return [os.path.normpath(os.path.join(os.path.dirname(path), name)) for name in found]


def bundle(main):
    """main.toml, then each file it includes (transitively) as '#%% NAME'."""
    out = open(main, encoding="utf-8").read()
    seen, todo = {main}, includes(main)
    while todo:
        path = todo.pop(0)
        if path in seen or not os.path.isfile(path):
            continue
        seen.add(path)
        name = os.path.relpath(path, os.path.dirname(main))
        out += "\n#%% " + name + "\n" + open(path, encoding="utf-8").read()
        todo += includes(path)
    return out


def scenes():
    clear("fuzz_scene")
    folders = ["scenes", "tests/scenes", "tests/scenes/bad"]
    for folder in folders:
        for name in sorted(os.listdir(os.path.join(REPO, folder))):
            path = os.path.join(REPO, folder, name)
            if os.path.isfile(path) and (name.endswith(".toml") or name.endswith(".part")):
                put("fuzz_scene", folder.replace("/", "-") + "-" + name, bundle(path))
    minimal = open(os.path.join(REPO, "tests/scenes/minimal.toml"), encoding="utf-8").read()
    put("fuzz_scene", "overrides", minimal + '#%set lens.focal_length="500 mm"\n#%set detector.size=[64, 64]\n'
        "#%report\n")
    put("fuzz_scene", "include-chain", 'include = ["sub/a.toml"]\nname = "chain"\n#%% sub/a.toml\n'
        'include = ["../b.toml"]\n#%% b.toml\n' + minimal)


# ----------------------------------------------------------------- units

def units():
    clear("fuzz_units")
    for k, text in enumerate(["300 mm", "633 nm", "3.45 um", "5 µm", "2 deg", "1 arcsec", "7 mrad",
                              "10 m/s", "1 kHz", "2 MHz", "1 ms", "0.3", "+1e-3 s", "  2 in ",
                              "1e308 km", "-0", "nan", "inf", "4e-324 nm", "12 mmm", "0x10", "1.5e"]):
        put("fuzz_units", "unit-%02d" % k, text)


# ------------------------------------------------------------------ FITS

def card(key, value=None, comment=None):
    if value is None:
        text = key.ljust(8) + (comment or "")
    else:
        if isinstance(value, bool):
            v = "T" if value else "F"
        elif isinstance(value, str):
            v = "'" + value.replace("'", "''").ljust(8) + "'"
        else:
            v = repr(value)
        text = key.ljust(8) + "= " + v.rjust(20)
    return text[:80].ljust(80)


def hdu(cards, data=b""):
    header = "".join(cards) + "END".ljust(80)
    header += " " * (-len(header) % 2880)
    return header.encode("ascii") + data + b"\0" * (-len(data) % 2880)


def image(bitpix, array, extra=(), primary=True):
    dtype = {8: ">u1", 16: ">i2", 32: ">i4", -32: ">f4", -64: ">f8"}[bitpix]
    first = card("SIMPLE", True) if primary else card("XTENSION", "IMAGE")
    cards = [first, card("BITPIX", bitpix), card("NAXIS", array.ndim)]
    cards += [card("NAXIS%d" % (i + 1), n) for i, n in enumerate(reversed(array.shape))]
    if not primary:
        cards += [card("PCOUNT", 0), card("GCOUNT", 1)]
    cards += list(extra)
    return hdu(cards, np.ascontiguousarray(array).astype(dtype).tobytes())


def fits():
    clear("fuzz_fits")
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 65535, size=(6, 8))
    put("fuzz_fits", "uint16-bzero", image(16, frame - 32768, [card("BZERO", 32768), card("BSCALE", 1),
                                                               card("EXPTIME", 0.001),
                                                               card("COMMENT", None, "a comment")]))
    put("fuzz_fits", "float32", image(-32, rng.normal(size=(5, 7)), [card("OBJECT", "it''s a test")]))
    put("fuzz_fits", "float64", image(-64, rng.normal(size=(3, 4))))
    put("fuzz_fits", "int8", image(8, rng.integers(0, 255, size=(4, 4))))
    put("fuzz_fits", "int32-bscale", image(32, rng.integers(-1000, 1000, size=(4, 3)),
                                           [card("BSCALE", 0.5), card("BZERO", 10.0)]))
    put("fuzz_fits", "blank", image(16, np.array([[1, -32768], [3, 4]]), [card("BLANK", -32768)]))
    put("fuzz_fits", "nan", image(-32, np.array([[1.0, np.nan], [3.0, 4.0]])))
    put("fuzz_fits", "cube", image(16, np.zeros((2, 3, 4), dtype=int)))
    put("fuzz_fits", "empty-primary-then-image",
        hdu([card("SIMPLE", True), card("BITPIX", 8), card("NAXIS", 0), card("EXTEND", True)]) +
        image(-32, rng.normal(size=(4, 5)), primary=False))
    put("fuzz_fits", "zero-size", image(16, np.zeros((0, 4), dtype=int)))
    put("fuzz_fits", "gzip", gzip.compress(image(16, frame - 32768, [card("BZERO", 32768)]), mtime=0))
    put("fuzz_fits", "truncated", image(-64, rng.normal(size=(8, 8)))[:3000])


# -------------------------------------------------------------- manifests

def manifests():
    clear("fuzz_manifest")
    put("fuzz_manifest", "valid", "# amplitude_m = 5e-8\n# pattern = pushpull\nfile,a0,a1\n"
        "f0.fits,0,0\nf1.fits,5e-8,0\nf2.fits,0,5e-8\n")
    put("fuzz_manifest", "all-keys", "# a comment\n# amplitude_m = 1e-7\n# frames_per_poke = 4\n"
        "# settle_time_s = 0.01\n# bias_adu = 90\n# gain_e_per_adu = 0.5\n\nfile, a0\r\n f0.fits , 1e-7\r\n"
        "f1.fits,-1e-7\n# trailing comment = 3\n")
    put("fuzz_manifest", "bad-files", "# amplitude_m = 5e-8\nfile,a0\nf0.fits,0\ncube.fits,1e-8\n"
        "notes.fits,2e-8\nmissing.fits,3e-8\n")
    put("fuzz_manifest", "ragged", "# amplitude_m = 5e-8\nfile,a0,a1\nf0.fits,0\nf1.fits,1,2,\n")
    put("fuzz_manifest", "no-amplitude", "file,a0\nf0.fits,0\n")
    put("fuzz_manifest", "bad-numbers", "# amplitude_m = 0x1p-20\nfile,a0\nf0.fits,nan\nf1.fits,1e999\n")


# ----------------------------------------------------------- HDF5 edits

def hdf5():
    """Edit scripts (fuzz/h5_tree.cc Tree::Mutate): op byte, node byte, then
    the op's parameters. The empty script is the unedited, valid file."""
    rng = random.Random(1)
    for target in ["fuzz_run", "fuzz_pokes", "fuzz_imat"]:
        clear(target)
        put(target, "baseline", b"")
        for op in range(12):
            for k in range(4):
                script = bytes([op, rng.randrange(256)] + [rng.randrange(256) for _ in range(rng.randrange(2, 12))])
                put(target, "op%02d-%d" % (op, k), script)
        for k in range(8):
            put(target, "multi-%d" % k, bytes(rng.randrange(256) for _ in range(rng.randrange(8, 48))))
    # fuzz_pokes edits the schema-2 baseline; "v1:" first edits the version-1 one (fuzz/fuzz_pokes.cc).
    put("fuzz_pokes", "v1-baseline", b"v1:")
    put("fuzz_pokes", "v1-multi", b"v1:" + bytes(rng.randrange(256) for _ in range(24)))


if __name__ == "__main__":
    scenes()
    units()
    fits()
    manifests()
    hdf5()
