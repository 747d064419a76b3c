#!/usr/bin/env bash
# CLI end-to-end for `nlcs info FILE [--json]` (issue 19, item 3): a summary
# of every kind of file nlcs writes (run dataset, retrieval result, poke file
# with ROIs only and with whole frames, interaction matrices, loop telemetry),
# the same as one JSON object (parsed by /usr/bin/python3, NaN refused), and
# one clear line with exit 1 for a missing file, a file that is not HDF5,
# another program's HDF5 file and an nlcs schema or version this nlcs does not read.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }
# refused NAME NEEDLE COMMAND...: exit 1, one stderr line holding NEEDLE, nothing on stdout.
refused() {
  local name=$1 needle=$2
  shift 2
  local rc=0
  "$@" > "$name.out" 2> "$name.err" || rc=$?
  [ "$rc" -eq 1 ] || fail "$name: exit $rc, expected 1"
  one_line "$name.err"
  [ ! -s "$name.out" ] || { cat "$name.out"; fail "$name: printed a summary"; }
  grep -qF -- "$needle" "$name.err" || { cat "$name.err"; fail "$name: the error does not name '$needle'"; }
}
# json FILE KIND: nlcs info --json FILE is one JSON object of that kind (strict: no NaN).
json() {
  "$NLCS" info "$1" --json > "$1.json" || fail "info --json $1"
  $PY - "$1.json" "$2" <<'PY'
import json, sys
def no_constant(c):
    raise ValueError(f"non-standard JSON constant {c}")
text = open(sys.argv[1]).read()
assert text.count("\n") == 1, "not one line"
doc = json.loads(text, parse_constant=no_constant)
assert doc["kind"] == sys.argv[2], doc["kind"]
assert doc["damaged"] is False and doc["problems"] == [] and doc["warnings"] == []
assert doc["schema"].startswith("nlcs.") and doc["schema_version"] >= 1
assert doc["data"]["datasets"] > 0 and doc["data"]["values"] > 0
assert doc["provenance"]["nlcs_version"] and doc["provenance"]["command_line"].startswith("nlcs ")
PY
}

"$NLCS" info --help | grep -q "usage: nlcs info FILE.h5 \[--json\]"

small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o run.h5 --frames 2 "${small[@]}" -q > /dev/null
"$NLCS" retrieve run.h5 -o result.h5 --algorithm gs --iterations 5 -q > /dev/null
POKES=$SRC/tests/scenes/imat-small.toml
"$NLCS" acquire "$POKES" -o pokes.h5 --noiseless --amplitude 25nm --settle 0 -q > /dev/null
"$NLCS" acquire "$POKES" -o full.h5 --noiseless --amplitude 25nm --settle 0 --full-frames -q > /dev/null
# Phase space only: nlcs info reads a matrix row by row, and the intensity matrix has ~10^4 rows.
"$NLCS" imat "$POKES" pokes.h5 -o imat.h5 --space phase --poke-iterations 10 --modes 20 -q > /dev/null
"$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop.h5 --frames 4 -q > /dev/null

# The human summaries: what each file is, its scene and its key figures.
"$NLCS" info run.h5 > run.txt
grep -q "^run.h5: nlcs run dataset, scene lab-f500, 2 frame(s)" run.txt || { cat run.txt; fail "run summary"; }
"$NLCS" info result.h5 > result.txt
grep -q "^result.h5: nlcs retrieval result, scene lab-f500, frame 0 of run.h5$" result.txt \
  || { cat result.txt; fail "result summary"; }
grep -q "^solver gs (double): 5 iteration(s)" result.txt || { cat result.txt; fail "result solver"; }
grep -q "^residual against truth: [0-9.]* waves RMS" result.txt || { cat result.txt; fail "result residual"; }
grep -q "^Zernike: [0-9]* term(s)" result.txt || { cat result.txt; fail "result Zernike"; }
"$NLCS" info pokes.h5 > pokes.txt
grep -q "^pokes.h5: nlcs poke file, scene .*, 65 of 65 poke(s), pushpull, 25 nm, 32 actuator(s)" pokes.txt \
  || { cat pokes.txt; fail "poke summary"; }
grep -q "schema version 2: channel ROIs only" pokes.txt || { cat pokes.txt; fail "poke layout"; }
"$NLCS" info full.h5 | grep -q "schema version 2: whole frames and channel ROIs" || fail "full-frame layout"
"$NLCS" info imat.h5 > imat.txt
grep -q "^imat.h5: nlcs interaction-matrix file, scene .*, 32 actuator(s), 65 poke(s) (pushpull) from pokes.h5" \
  imat.txt || { cat imat.txt; fail "imat summary"; }
grep -q "^  phase     [0-9]* x 32 (measurements x actuators), condition number [0-9.e+]*, modes 20, 20 of 32 mode(s) kept" \
  imat.txt || { cat imat.txt; fail "imat shape / condition / modes"; }
"$NLCS" info loop.h5 > loop.txt
grep -q "^loop.h5: nlcs loop telemetry, scene .*, 4 of 4 frame(s) at .* Hz, closed loop" loop.txt \
  || { cat loop.txt; fail "loop summary"; }
grep -q "^second half: residual [0-9.e+-]* nm RMS (open loop [0-9.e+-]* nm), Strehl" loop.txt \
  || { cat loop.txt; fail "loop residual"; }
for f in run result pokes imat loop; do
  grep -q "^data: .* value(s) read: all finite" $f.txt || { cat $f.txt; fail "$f: no data check"; }
done

# The same as JSON, each figure checked against the file itself (h5py).
json run.h5 "run dataset"
json result.h5 "retrieval result"
json pokes.h5 "poke file"
json full.h5 "poke file"
json imat.h5 "interaction-matrix file"
json loop.h5 "loop telemetry"
$PY - <<'PY'
import h5py, json
load = lambda name: json.load(open(name + ".json"))
run = load("run.h5")
assert run["scene"] == "lab-f500" and run["frames"] == 2 and run["truth"] is True
assert len(run["channels"]) == 4 and run["detector"]["max_adu"] == 4095
res = load("result.h5")
with h5py.File("result.h5") as f:
    e = f["entry"]
    assert abs(res["residual_rms_waves"] - e["residual"].attrs["rms_waves"]) < 1e-15
    assert res["solver"]["iterations"] == e["summary"].attrs["iterations"] == 5
    assert res["zernike_waves"] == list(e["zernike/coefficients"][()])
    assert [p["name"] for p in res["planes"]] == list(e["planes"].attrs["names"])
pokes, full = load("pokes.h5"), load("full.h5")
assert pokes["pokes_completed"] == pokes["pokes_planned"] == 65 and pokes["pattern"] == "pushpull"
assert pokes["full_frames"] is False and full["full_frames"] is True and pokes["complete"] is True
imat = load("imat.h5")
with h5py.File("imat.h5") as f:
    g = f["entry/phase"]
    sp = imat["spaces"]["phase"]
    assert list(imat["spaces"]) == ["phase"]
    assert (sp["measurements"], sp["actuators"]) == g["matrix"].shape
    assert sp["condition_number"] == g.attrs["condition_number"] and sp["modes_kept"] == 20
loop = load("loop.h5")
with h5py.File("loop.h5") as f:
    nm = f["entry/telemetry/residual_rms_nm"][()]
    assert loop["frames_run"] == 4 and loop["diverged"] is False and loop["diverged_at"] is None
    assert abs(loop["residual_rms_nm_last"] - nm[-1]) < 1e-12 * nm[-1]
    assert abs(loop["residual_rms_nm_second_half"] - nm[2:].mean()) < 1e-9 * nm[2:].mean()
PY

# The four refusals, each one line naming what the file is and what to do.
refused missing "missing.h5: the HDF5 file does not exist" "$NLCS" info missing.h5
refused missing-json "missing.h5: the HDF5 file does not exist" "$NLCS" info missing.h5 --json
echo "not HDF5 at all" > text.h5
refused not-hdf5 "text.h5: not an HDF5 file" "$NLCS" info text.h5
$PY - <<'PY'
import h5py
with h5py.File("other.h5", "w") as f:
    f["data"] = [1.0, 2.0]
with h5py.File("future.h5", "w") as f:
    f.attrs["nlcs_schema"] = "nlcs.hologram"
    f.attrs["nlcs_schema_version"] = 1
with h5py.File("newer.h5", "w") as f:
    f.attrs["nlcs_schema"] = "nlcs.run"
    f.attrs["nlcs_schema_version"] = 99
PY
refused other "other.h5:/: not an nlcs file (no attribute nlcs_schema)" "$NLCS" info other.h5
refused unknown-schema 'future.h5:/: nlcs_schema "nlcs.hologram" is not one this nlcs reads' "$NLCS" info future.h5
refused unknown-version "newer.h5:/: nlcs.run schema version 99, this nlcs reads version 1" "$NLCS" info newer.h5
cp pokes.h5 newer-pokes.h5
$PY -c 'import h5py; h5py.File("newer-pokes.h5", "r+").attrs["nlcs_schema_version"] = 3'
refused unknown-poke-version "nlcs.pokes schema version 3, this nlcs reads version 1 to 2" "$NLCS" info newer-pokes.h5
echo "cli:info: all checks passed"
