#!/usr/bin/python3
"""Walks nlcs HDF5 files against the tables of docs/hdf5-schema.md.

usage: schema.py docs/hdf5-schema.md SCHEMA FILE.h5 [FILE.h5 ...]

SCHEMA is a file kind's schema name (`nlcs.run`, `nlcs.result`, ...): the
table under the heading naming it. Both ways: every group and dataset a file
holds must be a documented path, and every documented path must be in each
file whenever its parent group is, unless marked (optional); an optional
path must be in at least one of the files given, so that every row is
exercised. Also, in every file: the NeXus default chain from the root ends at
an NXdata group; every NXdata group's signal, auxiliary signals and axes
exist, the axes' lengths match the signal's dimensions and each axis is
attached to its dimension as an HDF5 dimension scale; every numeric dataset
has a non-empty `units` attribute; the documented element types, shapes'
ranks and NX_class hold. Prints one line per problem, exits 1 if any.
(How the tables are written: the section "Plotting" of that page.)
"""
import re
import sys

import h5py
import numpy as np

TYPES = ("uint16", "uint32", "int64", "float32", "float64", "string")


def cells(line):
    """The cells of a Markdown table row; a `|` inside backticks is text."""
    out, cell, code = [], "", False
    for ch in line.strip().strip("|"):
        if ch == "`":
            code = not code
        if ch == "|" and not code:
            out.append(cell.strip())
            cell = ""
        else:
            cell += ch
    out.append(cell.strip())
    return out


def read_table(doc_path, schema):
    """The rows of SCHEMA's table: dicts with the path pattern, whether it is
    optional, 'group'/'dataset'/'attrs', the allowed NX classes or types, and
    the shapes' ranks (empty: not stated)."""
    lines = open(doc_path, encoding="utf-8").read().splitlines()
    heading = [i for i, l in enumerate(lines) if l.startswith("## ") and f"schema `{schema}` version" in l]
    if len(heading) != 1:
        raise SystemExit(f"{doc_path}: {len(heading)} headings name schema `{schema}`, expected 1")
    start = next((i for i in range(heading[0], len(lines)) if lines[i].startswith("| path | kind |")), None)
    if start is None:
        raise SystemExit(f"{doc_path}: no `| path | kind | content |` table under schema `{schema}`")
    rows, group_paths = [], None
    for number, line in enumerate(lines[start + 2:], start + 3):
        if not line.startswith("|"):
            break
        path_cell, kind, *_ = cells(line)
        tokens = re.findall(r"`([^`]+)`", path_cell)
        if not tokens:
            raise SystemExit(f"{doc_path}:{number}: no path in backticks in {path_cell!r}")
        optional = "(optional)" in path_cell
        paths, previous = [], None
        for token in tokens:
            if token.startswith("/"):
                previous = [token]
            elif token.startswith(".../"):
                if not group_paths:
                    raise SystemExit(f"{doc_path}:{number}: {token} with no group row above")
                previous = [g.rstrip("/") + "/" + token[4:] for g in group_paths]
            elif "/" not in token and previous:
                previous = [p.rsplit("/", 1)[0] + "/" + token for p in previous]
            else:
                raise SystemExit(f"{doc_path}:{number}: cannot read path {token!r}")
            paths += previous
        if kind.startswith("attrs"):
            what, allowed = "attrs", []
        elif kind.startswith("group"):
            what, allowed = "group", re.findall(r"`(NX\w+)`", kind)
        else:
            what = "dataset"
            allowed = [t for t in TYPES if re.search(rf"\b{t}\b", kind.split("`")[0] + " " + kind)]
            if not allowed:
                raise SystemExit(f"{doc_path}:{number}: kind {kind!r} names no element type of {TYPES}")
        ranks = sorted({len(s.split(",")) for s in re.findall(r"`\[([^\]`]+)\]`", kind)})
        for p in paths:
            rows.append(dict(path=p, optional=optional, what=what, allowed=allowed, ranks=ranks,
                             line=number, regex=re.compile(
                                 "^" + "/".join(r"[^/]+" if part == "NAME" else re.escape(part)
                                                for part in p.split("/")) + "$")))
        if what == "group":
            group_paths = paths
    return rows


def text(value):
    return value.decode() if isinstance(value, bytes) else str(value)


def names(value):
    """A string or string-array attribute as a list of str."""
    if isinstance(value, (str, bytes)):
        return [text(value)]
    return [text(v) for v in np.asarray(value).ravel()]


def objects(f):
    found = {"/": f}
    f.visititems(lambda name, obj: found.__setitem__("/" + name, obj))
    return found


def dtype_name(d):
    if d.dtype.kind in "SUO":
        return "string"
    return d.dtype.name


def check_schema(f, rows, where):
    problems, present = [], set()
    found = objects(f)
    matched = {}
    for path, obj in found.items():
        hits = [r for r in rows if r["regex"].match(path)]
        if not hits:
            problems.append(f"{where}:{path}: not in the schema table")
            continue
        r = hits[0]
        matched.setdefault(r["path"], []).append(path)
        is_group = isinstance(obj, h5py.Group)
        if r["what"] in ("group", "attrs") and not is_group:
            problems.append(f"{where}:{path}: a dataset, the schema says a group")
        elif r["what"] == "dataset" and is_group:
            problems.append(f"{where}:{path}: a group, the schema says a dataset")
        elif r["what"] == "group" and r["allowed"]:
            nx = text(obj.attrs.get("NX_class", ""))
            if nx not in r["allowed"]:
                problems.append(f"{where}:{path}: NX_class {nx!r}, the schema says {' or '.join(r['allowed'])}")
        elif r["what"] == "dataset":
            if dtype_name(obj) not in r["allowed"]:
                problems.append(f"{where}:{path}: holds {dtype_name(obj)}, the schema says "
                                f"{' or '.join(r['allowed'])}")
            if r["ranks"] and obj.ndim not in r["ranks"]:
                problems.append(f"{where}:{path}: {obj.ndim} dimension(s), the schema says {r['ranks']}")
    for r in rows:
        if r["path"] in matched:
            present.add(r["path"])
            continue
        if r["optional"]:
            continue
        parent = r["path"].rsplit("/", 1)[0] or "/"
        parent_regex = re.compile("^" + "/".join(r"[^/]+" if part == "NAME" else re.escape(part)
                                                 for part in parent.split("/")) + "$")
        parents = [p for p in found if parent_regex.match(p)] if parent != "/" else ["/"]
        if parents:
            problems.append(f"{where}:{r['path']}: documented (docs line {r['line']}), not in the file")
    # A NAME row is in the file once per instance; each instance's children too.
    for r in rows:
        if "NAME" not in r["path"] or r["optional"]:
            continue
        parts = r["path"].split("/")
        k = parts.index("NAME")
        for inst in {"/".join(p.split("/")[:k + 1]) for p in found if len(p.split("/")) > k and
                     re.match("^" + "/".join(r"[^/]+" if x == "NAME" else re.escape(x)
                                             for x in parts[:k + 1]) + "$", p)}:
            concrete = "/".join([inst] + parts[k + 1:])
            if concrete not in found:
                problems.append(f"{where}:{concrete}: documented as {r['path']}, not in the file")
    return problems, present


def check_plotting(f, where):
    problems = []
    # The default chain: root -> NXentry -> ... -> NXdata.
    group, chain = f, ["/"]
    while "default" in group.attrs and len(chain) < 8:
        target = text(group.attrs["default"])
        if target not in group or not isinstance(group[target], h5py.Group):
            problems.append(f"{where}:{group.name}: default = {target!r} is not a group in it")
            break
        group = group[target]
        chain.append(group.name)
    if text(f.attrs.get("default", "")) != "entry" or text(f["entry"].attrs.get("NX_class", "")) != "NXentry":
        problems.append(f"{where}:/: default is not an NXentry named entry")
    if text(group.attrs.get("NX_class", "")) != "NXdata":
        problems.append(f"{where}: the default chain {' -> '.join(chain)} does not end at an NXdata group")
    for path, obj in objects(f).items():
        if isinstance(obj, h5py.Dataset):
            if dtype_name(obj) != "string":
                units = obj.attrs.get("units")
                if units is None or not text(units).strip():
                    problems.append(f"{where}:{path}: a numeric dataset without units")
            continue
        if text(obj.attrs.get("NX_class", "")) != "NXdata":
            continue
        signal_name = text(obj.attrs.get("signal", ""))
        if signal_name not in obj or not isinstance(obj[signal_name], h5py.Dataset):
            problems.append(f"{where}:{path}: signal = {signal_name!r} is not a dataset in it")
            continue
        signal = obj[signal_name]
        for aux in names(obj.attrs.get("auxiliary_signals", [])):
            if aux not in obj or obj[aux].shape != signal.shape:
                problems.append(f"{where}:{path}: auxiliary signal {aux!r} missing or not shaped as the signal")
        axes = names(obj.attrs.get("axes", []))
        if len(axes) != signal.ndim:
            problems.append(f"{where}:{path}: {len(axes)} axes for a {signal.ndim}-D signal")
            continue
        for dim, axis in enumerate(axes):
            if axis == ".":
                continue
            if axis not in obj or not isinstance(obj[axis], h5py.Dataset):
                problems.append(f"{where}:{path}: axis {axis!r} is not a dataset in it")
                continue
            a = obj[axis]
            if a.shape != (signal.shape[dim],):
                problems.append(f"{where}:{path}/{axis}: shape {a.shape}, the signal's dimension {dim} "
                                f"has {signal.shape[dim]}")
            for d in [signal] + [obj[n] for n in names(obj.attrs.get("auxiliary_signals", [])) if n in obj]:
                if a.name not in [s.name for s in d.dims[dim].values()]:
                    problems.append(f"{where}:{d.name}: dimension {dim} has no dimension scale {a.name}")
    return problems


def main():
    if len(sys.argv) < 4:
        print(__doc__.strip().splitlines()[2])
        return 2
    doc, schema, paths = sys.argv[1], sys.argv[2], sys.argv[3:]
    rows = read_table(doc, schema)
    problems, present = [], set()
    for path in paths:
        with h5py.File(path, "r") as f:
            if text(f.attrs.get("nlcs_schema", "")) != schema:
                problems.append(f"{path}:/: nlcs_schema is not {schema}")
                continue
            p, seen = check_schema(f, rows, path)
            problems += p + check_plotting(f, path)
            present |= seen
    for r in rows:
        if r["optional"] and r["path"] not in present:
            problems.append(f"{doc}:{r['line']}: optional {r['path']} is in none of {', '.join(paths)}: "
                            "the test does not exercise it")
    for line in problems:
        print(line)
    print(f"{schema}: {len(paths)} file(s), {len(rows)} documented paths, {len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
