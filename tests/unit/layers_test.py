#!/usr/bin/python3
"""The layer rules of DESIGN.md, enforced (issue 15, item 5).

ALLOWED below is the one table of which top-level folder may use which.
Every C++ file's `#include "folder/..."` lines and every layer's
`target_link_libraries(nlcs_<folder> ...)` are checked against it:

  * an include of another folder's header must be an allowed arrow;
  * the folder's CMake target may link only allowed layers, and the layers it
    links (with what they link in turn) must reach every folder it includes,
    so that target_link_libraries states the arrows the code uses;
  * a header under `<folder>/internal/` is that folder's own (tests and
    benches may look inside);
  * a third-party header that one file wraps is included by that file only.

A top-level folder holding C++ that the table does not know fails too: a new
layer is added to the table first. Before the tree, the checker runs on a
small planted tree and must find exactly what was planted there (a test that
can fail).

usage: layers_test.py SOURCE_DIR
"""
import os
import re
import sys
import tempfile

ANY = None  # may use every folder

# folder -> the folders it may use (DESIGN.md, "Modules ... and who may use whom").
ALLOWED = {
    "core": set(),
    "optics": {"core"},
    "scene": {"optics", "core"},
    "design": {"scene", "optics", "core"},
    "io": {"scene", "optics", "core"},
    "sim": {"scene", "optics", "core"},
    "retrieval": {"optics", "core"},
    "sensor": {"retrieval", "scene", "optics", "core"},
    "hw": {"io", "scene", "optics", "core"},  # and sim from the simulated back end only: FILE_ARROWS
    "pipeline": {"sensor", "sim", "io", "retrieval", "scene", "optics", "core"},
    "calib": {"sensor", "sim", "io", "retrieval", "scene", "optics", "core"},
    "control": {"sensor", "calib", "sim", "io", "retrieval", "scene", "optics", "core"},
    # and design: a study's points may run `nlcs design` (sweep/point.cc)
    "sweep": {"control", "calib", "pipeline", "design", "sensor", "sim", "io", "retrieval", "scene",
              "optics", "core"},
    "tools": ANY,
    "python": ANY,
    "tests": ANY,
    "bench": ANY,
    "fuzz": ANY,
}

# Arrows allowed to single files beyond their folder's row: (file regex, folder).
# The folder's target may link these folders for them.
FILE_ARROWS = [
    (r"hw/simulated\.(h|cc)", "sim"),  # the simulated back end stands apart from the drivers
    (r"hw/plugins/simulated_dm\.cc", "sim"),  # the simulated DM as a DM plugin, likewise
]

# KNOWN VIOLATIONS, to be emptied when the sensor layer lands: each is (file or CMakeLists.txt,
# folder) and is forgiven exactly there. An entry that no longer occurs
# fails the test, so the list only shrinks.
KNOWN_VIOLATIONS = []

# Third-party headers that one file wraps (STYLE.md habit 6): header -> the file.
OWNED_HEADERS = {
    "fftw3.h": "optics/fft.cc",
    "hdf5.h": "io/h5.cc",
    "fitsio.h": "io/fits.cc",
    "png.h": "io/png.cc",
    "arv.h": "hw/aravis_camera.cc",
}
# Folders that may include anything, the wrapped headers too (a test reads a PNG back).
UNRESTRICTED = {"tests", "bench", "fuzz"}

SOURCE_SUFFIXES = (".h", ".hh", ".hpp", ".cc", ".cpp", ".cxx", ".c", ".inc")
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^">]+)[">]')
TARGET_LINKS = re.compile(r"target_link_libraries\s*\(\s*nlcs_(\w+)\b([^)]*)\)", re.S)
LINKED_LAYER = re.compile(r"\bnlcs::(\w+)")


def skipped_dir(name):
    # Build trees (build/, build-asan/, ...) and hidden folders hold no sources of ours.
    return name.startswith(".") or name.startswith("build") or name == "__pycache__"


def source_files(root):
    """Relative paths (with '/') of every C++ file under root's top-level folders."""
    for top in sorted(os.listdir(root)):
        if skipped_dir(top) or not os.path.isdir(os.path.join(root, top)):
            continue
        for directory, subdirs, files in os.walk(os.path.join(root, top)):
            subdirs[:] = sorted(d for d in subdirs if not skipped_dir(d))
            for name in sorted(files):
                if name.endswith(SOURCE_SUFFIXES):
                    yield os.path.relpath(os.path.join(directory, name), root).replace(os.sep, "/")


def includes(root, path):
    """(line number, bracket, included path) for each #include of a file."""
    with open(os.path.join(root, path), encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, 1):
            m = INCLUDE.match(line)
            if m:
                yield number, m.group(1), m.group(2)


def file_arrow(path, folder):
    return any(re.fullmatch(pattern, path) and folder == target for pattern, target in FILE_ARROWS)


def describe(folder):
    allowed = ALLOWED[folder]
    return "anything" if allowed is ANY else ", ".join(sorted(allowed)) or "the standard library only"


def layer_of(target):
    """The folder a linked target belongs to: nlcs::hw_simulated is hw's."""
    head = target.split("_", 1)[0]
    return head if head in ALLOWED else target


def link_graph(root):
    """layer -> the nlcs layers its target nlcs_<layer> links (its CMakeLists.txt)."""
    graph = {}
    for folder in sorted(ALLOWED):
        cmake = os.path.join(root, folder, "CMakeLists.txt")
        if ALLOWED[folder] is ANY or not os.path.isfile(cmake):
            continue
        with open(cmake, encoding="utf-8") as f:
            text = re.sub(r"#[^\n]*", "", f.read())
        graph[folder] = set()
        # nlcs_<folder> and its parts (nlcs_hw_simulated is hw's simulated back end).
        for target, body in TARGET_LINKS.findall(text):
            if target == folder or target.startswith(folder + "_"):
                graph[folder].update(layer_of(l) for l in LINKED_LAYER.findall(body))
        graph[folder].discard(folder)
    return graph


def reachable(graph, folder):
    seen, todo = set(), list(graph.get(folder, ()))
    while todo:
        layer = todo.pop()
        if layer not in seen:
            seen.add(layer)
            todo.extend(graph.get(layer, ()))
    return seen


def check(root, known=KNOWN_VIOLATIONS):
    """Every breach of the rules under root, as 'where: what' lines; [] if none."""
    problems = []
    forgiven_used = set()

    def breach(where, folder, message):
        entry = (where, folder)
        if entry in known:
            forgiven_used.add(entry)
        else:
            problems.append(message)

    tops = {path.split("/", 1)[0] for path in source_files(root)}
    for top in sorted(tops - set(ALLOWED)):
        problems.append(f"{top}/: a folder of C++ that the layer table does not list; add it to "
                        f"ALLOWED in tests/unit/layers_test.py with the arrows DESIGN.md gives it")

    used = {}  # folder -> folders its files include (forgiven ones too)
    for path in source_files(root):
        folder = path.split("/", 1)[0]
        if folder not in ALLOWED:
            continue
        for number, bracket, included in includes(root, path):
            where = f"{path}:{number}"
            owner = OWNED_HEADERS.get(included)
            if bracket == "<" and owner and path != owner and folder not in UNRESTRICTED:
                problems.append(f"{where}: includes <{included}>, which only {owner} may include; "
                                f"use that file's interface")
            parts = included.split("/")
            target = parts[0]
            if len(parts) < 2 or target not in ALLOWED:
                continue  # a library header, or one beside the file
            if target == folder:
                continue
            used.setdefault(folder, set()).add(target)
            if "internal" in parts[1:-1] and folder not in UNRESTRICTED:
                problems.append(f"{where}: includes {included}, an internal header of {target}/; "
                                f"use {target}/'s public headers")
            allowed = ALLOWED[folder]
            if allowed is ANY or target in allowed or file_arrow(path, target):
                continue
            breach(path, target, f"{where}: includes {included}, but {folder}/ may use only "
                                 f"{describe(folder)} (DESIGN.md); move the code or the header")

    graph = link_graph(root)
    for folder in sorted(graph):
        allowed = ALLOWED[folder]
        where = f"{folder}/CMakeLists.txt"
        for layer in sorted(graph[folder]):
            if layer not in ALLOWED:
                problems.append(f"{where}: links nlcs::{layer}, which the layer table does not list")
            elif allowed is not ANY and layer not in allowed and layer != folder and not any(
                    target == layer and pattern.startswith(folder + "/") for pattern, target in FILE_ARROWS):
                breach(where, layer, f"{where}: nlcs_{folder} links nlcs::{layer}, but {folder}/ may use "
                                     f"only {describe(folder)} (DESIGN.md)")
        missing = used.get(folder, set()) - reachable(graph, folder) - {folder}
        for layer in sorted(missing):
            problems.append(f"{where}: {folder}/ includes {layer}/ headers but nlcs_{folder} does "
                            f"not link nlcs::{layer} (directly or through what it links); state "
                            f"the arrow in target_link_libraries")

    for entry in known:
        if entry not in forgiven_used:
            problems.append(f"KNOWN_VIOLATIONS entry {entry} no longer occurs: remove it from "
                            f"tests/unit/layers_test.py")
    return problems


def write(root, path, text):
    full = os.path.join(root, path)
    os.makedirs(os.path.dirname(full), exist_ok=True)
    with open(full, "w", encoding="utf-8") as f:
        f.write(text)


def self_test():
    """The checker on a planted tree: it must report exactly what was planted."""
    with tempfile.TemporaryDirectory() as root:
        write(root, "core/CMakeLists.txt", "add_library(nlcs_core a.cc)\n")
        write(root, "core/a.cc", '#include "core/a.h"\n#include <vector>\n')
        write(root, "optics/CMakeLists.txt",
              "target_link_libraries(nlcs_optics\n  PUBLIC nlcs::core  # comment nlcs::io\n)\n")
        write(root, "optics/fft.cc", '#include <fftw3.h>\n#include "core/a.h"\n')
        write(root, "io/CMakeLists.txt", "target_link_libraries(nlcs_io PUBLIC nlcs::optics)\n")
        write(root, "io/ok.h", '#include "optics/grid.h"\n#include "core/x.h"\n')
        write(root, "sim/CMakeLists.txt", "target_link_libraries(nlcs_sim PUBLIC nlcs::io nlcs::optics)\n")
        write(root, "sim/system.h", '#include "optics/grid.h"\n  #  include "io/dataset.h"\n')
        write(root, "sim/turbulence.cc", "#include <fftw3.h>\n")
        write(root, "hw/CMakeLists.txt", "target_link_libraries(nlcs_hw PUBLIC nlcs::sim nlcs::io)\n")
        write(root, "hw/simulated.cc", '#include "sim/system.h"\n')
        write(root, "hw/device.h", '#include "sim/dm.h"\n#include "retrieval/internal/k.h"\n')
        write(root, "scene/CMakeLists.txt", "target_link_libraries(nlcs_scene PUBLIC nlcs::optics)\n")
        write(root, "scene/layout.h", '#include "io/h5.h"\n')
        write(root, "tests/unit/x_test.cc", '#include "retrieval/internal/k.h"\n#include <png.h>\n')
        write(root, "gadgets/g.cc", '#include "core/a.h"\n')
        write(root, "build/generated/x.h", '#include "control/loop.h"\n')
        found = check(root, known=[("hw/device.h", "sim"), ("calib/imat.cc", "pipeline")])
    expected = [
        "gadgets/: a folder of C++",
        "hw/device.h:2: includes retrieval/internal/k.h, an internal header",
        "hw/device.h:2: includes retrieval/internal/k.h, but hw/ may use only",
        "scene/layout.h:1: includes io/h5.h, but scene/ may use only",
        "sim/system.h:2: includes io/dataset.h, but sim/ may use only",
        "sim/turbulence.cc:1: includes <fftw3.h>, which only optics/fft.cc",
        "hw/CMakeLists.txt: hw/ includes retrieval/ headers but nlcs_hw does not link",
        "scene/CMakeLists.txt: scene/ includes io/ headers but nlcs_scene does not link",
        "sim/CMakeLists.txt: nlcs_sim links nlcs::io, but sim/ may use only",
        "KNOWN_VIOLATIONS entry ('calib/imat.cc', 'pipeline') no longer occurs",
    ]
    unmatched = [e for e in expected if not any(p.startswith(e) for p in found)]
    unexpected = [p for p in found if not any(p.startswith(e) for e in expected)]
    if unmatched or unexpected or len(found) != len(expected):
        print("layers_test.py self-test failed: the checker is broken")
        for e in unmatched:
            print("  not reported:", e)
        for p in unexpected:
            print("  reported but not planted:", p)
        return False
    return True


def main():
    if len(sys.argv) != 2 or not os.path.isdir(sys.argv[1]):
        print(__doc__.strip().splitlines()[-1])
        return 2
    if not self_test():
        return 1
    problems = check(sys.argv[1])
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} layer rule(s) broken (table: tests/unit/layers_test.py, DESIGN.md)")
        return 1
    print(f"layers ok: {sum(1 for _ in source_files(sys.argv[1]))} files, "
          f"{len(KNOWN_VIOLATIONS)} known violation(s) left to remove")
    return 0


if __name__ == "__main__":
    sys.exit(main())
