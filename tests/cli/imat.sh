#!/usr/bin/env bash
# CLI end-to-end for `nlcs imat` (issue 6, item 3): a noiseless push-pull
# acquisition of the small imat scene -> imat.h5 (schema nlcs.imat, checked
# with h5py); the regularisation options; refusals with one clear line: an
# incomplete poke file, clashing options, a scene with another DM.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
SCENE=$SRC/tests/scenes/imat-small.toml
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }

"$NLCS" imat --help | grep -q "usage: nlcs imat SCENE.toml POKES.h5 -o IMAT.h5"
"$NLCS" --help | grep -q "imat"

"$NLCS" acquire "$SCENE" -o pokes.h5 --noiseless --amplitude 25nm --settle 0 > acquire.log
# Few evaluations per poke keep this quick; the physics tests check accuracy.
"$NLCS" imat "$SCENE" pokes.h5 -o imat.h5 --poke-iterations 40 --modes 30 > imat.log
grep -q "65 pokes (pushpull, 25 nm) of 32 actuators" imat.log
grep -q "modes 30 keeps 30 of 32 modes" imat.log
grep -q "wrote imat.h5" imat.log
$PY - <<'PY'
import h5py, numpy as np
f = h5py.File("imat.h5", "r")
assert f.attrs["nlcs_schema"] == "nlcs.imat" and f.attrs["nlcs_schema_version"] == 1
e = f["entry"]
assert list(e.attrs["spaces"]) == ["phase", "intensity"], e.attrs["spaces"]
for space in ("phase", "intensity"):
    g = e[space]
    m, c = g["matrix"], g["control"]
    assert m.shape[1] == 32 and c.shape == (32, m.shape[0]), (m.shape, c.shape)
    for name, d in g.items():
        # The NXdata axes number rows and columns (units = 1); the matrices carry the sampling.
        wanted = ("units",) if name in ("measurement", "actuator", "mode") else ("units", "pitch_m", "plane")
        for a in wanted:
            assert a in d.attrs, (d.name, a)
    for name, dim in (("measurement", 0), ("actuator", 1)):
        assert [s.name for s in m.dims[dim].values()] == [g[name].name], (m.name, dim)
    s = g["singular_values"][()]
    assert np.all(np.diff(s) <= 0) and abs(g.attrs["condition_number"] - s[0] / s[-1]) < 1e-6 * s[0] / s[-1]
    assert g.attrs["regularization"] == "modes" and g.attrs["modes_kept"] == 30
mask = e["pupil/mask"][()]
assert e["phase/matrix"].shape[0] == int(mask.sum())
assert "provenance" in e and e["scene"][()]
PY

"$NLCS" imat "$SCENE" pokes.h5 -o tik.h5 --space intensity --tikhonov 0.05 > tik.log
grep -q "tikhonov 0.05" tik.log
! grep -q "^phase" tik.log || fail "--space intensity measured the phase space"

# An unfinished acquisition (a fatal fault at poke 5) is refused, in one line.
"$NLCS" acquire "$SCENE" -o short.h5 --noiseless --settle 0 --inject-fault timeout@5x3 > /dev/null 2>&1 || true
if "$NLCS" imat "$SCENE" short.h5 -o short-imat.h5 2> err.txt; then fail "an incomplete poke file was accepted"; fi
one_line err.txt
grep -q "holds 5 of 65 planned pokes" err.txt
[ ! -e short-imat.h5 ] || fail "an output was written for a refused input"

# Clashing regularisations: a usage error (exit 2), one line.
set +e
"$NLCS" imat "$SCENE" pokes.h5 -o x.h5 --modes 3 --tikhonov 0.1 2> err.txt
[ $? -eq 2 ] || fail "clashing options did not exit 2"
set -e
one_line err.txt
grep -q "exclude each other" err.txt

# A scene whose DM has another actuator count than the pokes.
if "$NLCS" imat "$SCENE" pokes.h5 -o x.h5 --set dm.actuators=8 2> err.txt; then fail "mismatched DM accepted"; fi
one_line err.txt
grep -q "the scene's DM has" err.txt
# No output replaces an input, and an existing one only with --force: exit 1,
# one line, refused before any poke is retrieved.
cp pokes.h5 pokes.orig && cp imat.h5 imat.orig
if "$NLCS" imat "$SCENE" pokes.h5 -o pokes.h5 --force 2> err.txt; then fail "imat -o POKES wrote over the pokes"; fi
one_line err.txt
grep -q "pokes.h5: is also an input of this command" err.txt || { cat err.txt; fail "imat -o POKES message"; }
if "$NLCS" imat "$SCENE" pokes.h5 -o imat.h5 2> err.txt; then fail "imat replaced imat.h5 without --force"; fi
one_line err.txt
grep -q "imat.h5: exists; give --force to replace it" err.txt || { cat err.txt; fail "existing imat.h5 message"; }
cmp pokes.h5 pokes.orig && cmp imat.h5 imat.orig || fail "a refused imat changed a file"
echo "imat CLI: all checks passed"
