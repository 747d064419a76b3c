#!/usr/bin/env bash
# CLI end-to-end for `nlcs sweep` (issue 20): a 6-point study (tests/scenes/
# studies/small.toml, two of its points refused by the scene) run in this
# process, with --jobs 2, and under mpirun -np 2 must give the same summary
# rows (time columns aside); a worker killed mid-study (SIGKILL to a --jobs
# child, and to MPI rank 1) is recorded or left without a marker, and the
# rerun redoes it, keeps the finished points and counts nothing twice; a
# changed study is refused; --plot draws an SVG; design and loop studies
# write their commands' outputs and metrics; a calibrate study recovers the
# built sensor's focal length and planes, the same in turn and with --jobs 2. Every process this script
# starts is killed on exit, pass or fail; everything is written under WORK.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
STUDY=$SRC/tests/scenes/studies/small.toml
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
export NLCS_FFTW_WISDOM=$WORK/wisdom  # timed plans shared by every run below (optics/fft.h)
export TMPDIR=$WORK/tmp && mkdir -p "$TMPDIR"
fail() { echo "FAIL: $*"; exit 1; }
BACKGROUND=()
cleanup() {
  for pid in "${BACKGROUND[@]}"; do kill -9 -- "-$pid" 2>/dev/null || true; done
}
trap cleanup EXIT

# Rows of two summaries equal, but for the time columns.
same_rows() {
  $PY - "$1" "$2" <<'PY' || fail "$1 and $2 differ"
import csv, sys
def rows(path):
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    drop = {i for i, name in enumerate(r[0]) if name in ("time_s", "solver_seconds", "fit_seconds")}
    return [[v for i, v in enumerate(row) if i not in drop] for row in r]
a, b = rows(sys.argv[1]), rows(sys.argv[2])
if a != b:
    for x, y in zip(a, b):
        if x != y:
            print("first difference:\n ", x, "\n ", y)
            break
    sys.exit(1)
PY
}

"$NLCS" sweep --help | grep -q "usage: nlcs sweep STUDY.toml -o DIR"
"$NLCS" --help | grep -q "sweep"
set +e
"$NLCS" sweep "$STUDY" > usage.log 2>&1; code=$?
set -e
[ $code -eq 2 ] && grep -q "missing -o DIR" usage.log || fail "no -o: expected exit 2, got $code"

# 1. In this process.
"$NLCS" sweep "$STUDY" -o serial -q > serial.log 2> serial.err || { cat serial.log serial.err; fail "serial sweep"; }
grep -q "6 points (0 kept from an earlier run, 6 run now): 4 ok, 2 failed" serial.log || { cat serial.log; fail "serial counts"; }
grep -q "warning: 2 point(s) failed" serial.err || fail "no warning about the failed points"
for p in 0000 0001 0002 0003; do
  for f in run.h5 result.h5 scene.toml point.json measured.png retrieved.png residual.png; do
    [ -s serial/points/$p/$f ] || fail "serial/points/$p/$f missing"
  done
done
[ -z "$(find serial -name '*.tmp.*')" ] || fail "temporary file left behind"
$PY - <<'PY' || fail "serial summary"
import csv, json, h5py, math
rows = list(csv.DictReader(open("serial/summary.csv")))
assert [r["point"] for r in rows] == [str(i) for i in range(6)], rows
assert [r["seed"] for r in rows] == ["1", "2"] * 3
assert [r["status"] for r in rows] == ["ok"] * 4 + ["failed"] * 2
for r in rows[4:]:
    # The scene's own one-line error about the refused flux.
    assert "saturates" in r["error"] and "source.photons_per_frame" in r["error"], r["error"]
    assert r["residual_rms_waves"] == ""
for r in rows[:4]:
    assert r["error"] == ""
    # loop-small's residual is some hundredths of a wave; a broken retrieval gives ~0.3 or NaN.
    assert 0 < float(r["residual_rms_waves"]) < 0.2, r
# The two seeds differ (the seed reached the scene); the same seed at two fluxes too.
assert rows[0]["residual_rms_waves"] != rows[1]["residual_rms_waves"]
m = json.load(open("serial/points/0001/point.json"))
assert m["seed"] == 2 and m["status"] == "ok" and m["axes"][0]["key"] == "source.photons_per_frame"
assert "turbulence.seed=2" in m["overrides"] and "simulation.noise_seed=2" in m["overrides"]
assert m["provenance"]["git_commit"] and m["provenance"]["command_line"].startswith("nlcs sweep")
assert "seed = 2" in open("serial/points/0001/scene.toml").read()
with h5py.File("serial/summary.h5") as f:
    assert f.attrs["default"] == b"entry" or f.attrs["default"] == "entry"
    e = f["entry"]
    assert e.attrs["NX_class"] in (b"NXentry", "NXentry")
    d = e["summary"]
    assert d.attrs["NX_class"] in (b"NXdata", "NXdata")
    assert d.attrs["signal"] in (b"residual_rms_waves", "residual_rms_waves")
    for name in ("point", "seed", "source.photons_per_frame", "status", "error", "residual_rms_waves",
                 "z4", "iterations", "time_s", "warnings"):
        assert d[name].shape == (6,), name
    assert d["source.photons_per_frame"].attrs["key"] in (b"source.photons_per_frame", "source.photons_per_frame")
    assert list(d["source.photons_per_frame"][:]) == [1e6, 1e6, 1e7, 1e7, 1e19, 1e19]
    assert d["residual_rms_waves"].attrs["units"] in (b"waves", "waves")
    assert [s.decode() if isinstance(s, bytes) else s for s in d["status"][:]] == ["ok"] * 4 + ["failed"] * 2
    csv_res = [float(r["residual_rms_waves"]) for r in rows[:4]]
    assert list(d["residual_rms_waves"][:4]) == csv_res
    assert all(math.isnan(v) for v in d["residual_rms_waves"][4:])
PY

# 2. The same command again: everything kept, nothing run, the same table.
cp serial/summary.csv serial-first.csv
"$NLCS" sweep "$STUDY" -o serial -q > again.log
grep -q "6 points (6 kept from an earlier run, 0 run now): 4 ok, 2 failed" again.log || { cat again.log; fail "rerun"; }
cmp -s serial/summary.csv serial-first.csv || fail "a rerun with nothing to do changed the summary"

# 3. A changed study is refused with one line; the folder is untouched.
set +e
"$NLCS" sweep "$STUDY" -o serial -q --set 'lens.focal_length="510 mm"' > changed.log 2>&1; code=$?
set -e
[ $code -eq 1 ] && [ "$(wc -l < changed.log)" -eq 1 ] && grep -q "holds the points of another study.*--force" changed.log \
  || { cat changed.log; fail "a changed study: expected one line and exit 1, got $code"; }
cmp -s serial/summary.csv serial-first.csv || fail "a refused study changed the summary"

# --force starts the changed study over: the old points go, every point runs again.
cp -r serial forced
"$NLCS" sweep "$STUDY" -o forced -q --force --set 'retrieval.iterations=20' > forced.log 2>&1
grep -q "6 points (0 kept from an earlier run, 6 run now): 4 ok, 2 failed" forced.log || { cat forced.log; fail "--force"; }
grep -q "retrieval.iterations=20" forced/points/0000/point.json || fail "--force kept an old point"
# A folder of other files (no study.json) is not taken over.
mkdir -p other && echo keep > other/notes.txt
set +e
"$NLCS" sweep "$STUDY" -o other -q > other.log 2>&1; code=$?
set -e
[ $code -eq 1 ] && grep -q "already holds files (notes.txt) and no study.json" other.log && [ "$(cat other/notes.txt)" = keep ] \
  || { cat other.log; fail "a foreign folder: got $code"; }

# 4. Two worker processes: the same rows.
"$NLCS" sweep "$STUDY" -o jobs --jobs 2 -q > jobs.log 2>&1 || { cat jobs.log; fail "--jobs 2"; }
same_rows serial/summary.csv jobs/summary.csv

# 5. A worker killed mid-study: its point is recorded as crashed, the rerun redoes it.
setsid "$NLCS" sweep "$STUDY" -o killed --jobs 2 -q > killed.log 2>&1 &
BACKGROUND+=($!)
parent=$!
victim=""
for _ in $(seq 1 600); do
  victim=$(pgrep -P "$parent" | head -1 || true)
  [ -n "$victim" ] && break
  sleep 0.02
done
[ -n "$victim" ] || fail "no worker process appeared"
kill -9 "$victim"
wait "$parent" || true
crashed=$($PY -c "
import csv; rows = list(csv.DictReader(open('killed/summary.csv')))
print(sum('killed by signal 9' in r['error'] for r in rows))")
[ "$crashed" -eq 1 ] || { cat killed/summary.csv; fail "expected 1 point killed by signal 9, found $crashed"; }
"$NLCS" sweep "$STUDY" -o killed --jobs 2 -q > resumed.log 2>&1
grep -q "6 points (5 kept from an earlier run, 1 run now): 4 ok, 2 failed" resumed.log || { cat resumed.log; fail "resume"; }
same_rows serial/summary.csv killed/summary.csv

# 6. The plot, of a finished folder.
"$NLCS" sweep --plot -o serial > plot.log
grep -q "wrote serial/residual_rms_waves-vs-source.photons_per_frame.svg" plot.log || { cat plot.log; fail "plot"; }
$PY - <<'PY' || fail "plot is not an SVG with a line"
import xml.etree.ElementTree as ET
root = ET.parse("serial/residual_rms_waves-vs-source.photons_per_frame.svg").getroot()
ns = "{http://www.w3.org/2000/svg}"
assert root.tag == ns + "svg"
series = [g for g in root.iter(ns + "g") if g.get("class") == "series"]
assert len(series) == 1, len(series)
assert len(list(series[0].iter(ns + "polyline"))) == 1
assert len(list(series[0].iter(ns + "circle"))) == 2   # the two fluxes that ran, each a mean over 2 seeds
text = {t.get("class"): t.text for t in root.iter(ns + "text") if t.get("class")}
assert text["y-label"] == "residual_rms_waves (waves)", text
assert text["x-label"].startswith("source.photons_per_frame"), text
x_ticks = [t.text for t in root.iter(ns + "text") if t.get("class") == "x-tick"]
assert len(x_ticks) >= 2, x_ticks
PY
set +e
"$NLCS" sweep --plot -o serial --metric nothing > badplot.log 2>&1; code=$?
set -e
[ $code -eq 1 ] && grep -q "metric 'nothing' is not one of the study's: residual_rms_waves" badplot.log \
  || { cat badplot.log; fail "an unknown metric: got $code"; }

# 7. A design study: the command's own metrics and outputs.
"$NLCS" sweep "$SRC/tests/scenes/studies/design.toml" -o design -q > design.log
for f in design.json design.svg scene.toml point.json; do [ -s design/points/0001/$f ] || fail "design/points/0001/$f"; done
$PY - <<'PY' || fail "design summary"
import csv
rows = list(csv.DictReader(open("design/summary.csv")))
assert [r["status"] for r in rows] == ["ok", "ok"], rows
# The shipped 60 mm design is feasible; at 45 mm the far plane nears focus and nlcs design warns.
assert rows[0]["feasible"] == "1" and rows[0]["design_warnings"] == "0", rows[0]
assert rows[1]["feasible"] == "0" and int(rows[1]["design_warnings"]) > 0, rows[1]
assert float(rows[0]["sensor_length_m"]) > 0.04
PY

# A loop study: the loop's telemetry and curves per point, its residual and Strehl in the table.
"$NLCS" sweep "$SRC/tests/scenes/studies/loop.toml" -o loop --jobs 2 -q > loop.log
for f in loop.h5 residual.svg strehl.svg point.json; do [ -s loop/points/0001/$f ] || fail "loop/points/0001/$f"; done
$PY - <<'PY' || fail "loop summary"
import csv
rows = list(csv.DictReader(open("loop/summary.csv")))
assert [r["status"] for r in rows] == ["ok", "ok"], rows
for r in rows:
    # The closed loop corrects: below its open loop, Strehl in (0, 1].
    assert float(r["residual_rms_waves"]) < float(r["open_loop_rms_waves"]), r
    assert 0 < float(r["strehl"]) <= 1 and r["diverged"] == "0" and r["loop_frames"] == "10", r
assert rows[0]["residual_rms_waves"] != rows[1]["residual_rms_waves"]  # the seeds reached the loop
PY

# A calibrate study: simulated pokes of a built sensor fitted from the drawing,
# per point, its two points at once in worker processes (in turn and in
# workers giving the same rows is part 4's, on the run study; the fits are
# the slow part of this test under the sanitizers).
"$NLCS" sweep "$SRC/tests/scenes/studies/calibrate.toml" -o calib --jobs 2 -q > calib.log 2>&1 \
  || { cat calib.log; fail "calibrate study"; }
for f in scene.toml nominal.toml calibrated.toml calibrated.report.txt point.json; do
  [ -s calib/points/0001/$f ] || fail "calib/points/0001/$f"
done
$PY - <<'PY' || fail "calibrate summary"
import csv, json, h5py, tomllib
rows = list(csv.DictReader(open("calib/summary.csv")))
assert [r["status"] for r in rows] == ["ok", "ok"], rows
names = ("focal_length_m", "focal_length_error_m", "focal_length_sigma_m", "plane_error_max_m",
         "initial_reduced_chi2", "reduced_chi2", "evaluations", "fit_seconds")
for r in rows:
    # The truth is the study's built sensor: f = 492 mm, planes off by up to 3 mm,
    # the fit starting at the drawing's 500 mm. Issue 6's tolerances, which
    # nlcs calibrate meets on this sensor at 4e7 photons (tests/cli/calibrate.sh):
    # f within 0.2 %, every plane within 0.1 mm. The fit moved from the 8 mm
    # and 3 mm it started off: its chi^2 per dof fell.
    assert abs(float(r["focal_length_error_m"])) < 0.002 * 0.492, r
    assert abs(float(r["focal_length_m"]) - 0.492 - float(r["focal_length_error_m"])) < 1e-12, r
    assert 0 < float(r["focal_length_sigma_m"]) < 1e-3, r
    assert 0 <= float(r["plane_error_max_m"]) < 1e-4, r
    assert float(r["reduced_chi2"]) < float(r["initial_reduced_chi2"]), r
    assert int(r["evaluations"]) > 150 and float(r["fit_seconds"]) > 0, r
m = json.load(open("calib/points/0001/point.json"))
assert m["command"] == "calibrate" and set(names) <= set(m["metrics"]), m
assert "lens.focal_length='492 mm'" in m["overrides"]
def focal(name):  # the scene's focal length, SceneToToml writing SI ("0.5 m")
    value, unit = tomllib.load(open(f"calib/points/0001/{name}", "rb"))["lens"]["focal_length"].split()
    assert unit == "m", unit
    return float(value)
assert focal("nominal.toml") == 0.5 and focal("scene.toml") == 0.492  # the drawing; the truth
assert focal("calibrated.toml") == float(rows[1]["focal_length_m"])
with h5py.File("calib/summary.h5") as f:
    d = f["entry"]["summary"]
    for name in names:
        assert d[name].shape == (2,), name
    assert d["focal_length_error_m"].attrs["units"] in (b"m", "m")
    assert list(d["focal_length_m"][:]) == [float(r["focal_length_m"]) for r in rows]
print("calibrate study: f error", [r["focal_length_error_m"] for r in rows], "m, planes",
      [r["plane_error_max_m"] for r in rows], "m, chi2/dof", [(r["initial_reduced_chi2"], r["reduced_chi2"]) for r in rows],
      "fit s", [r["fit_seconds"] for r in rows])
PY

# 8. MPI: two ranks, the same rows; rank 1 killed mid-study, then resumed.
if ! ldd "$NLCS" | grep libmpi > /dev/null; then  # not -q: under pipefail its early exit fails ldd (SIGPIPE)
  echo "nlcs is built without MPI: the MPI part is skipped"
  exit 77
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
MPIRUN=(mpirun --oversubscribe -np 2 --mca btl self,vader --mca oob_tcp_if_include lo
        --mca btl_vader_single_copy_mechanism none)
"${MPIRUN[@]}" "$NLCS" sweep "$STUDY" -o mpi -q > mpi.log 2>&1 || { cat mpi.log; fail "mpirun -np 2"; }
grep -q "6 points (0 kept from an earlier run, 6 run now, over 2 MPI ranks): 4 ok, 2 failed" mpi.log \
  || { cat mpi.log; fail "mpi counts"; }
same_rows serial/summary.csv mpi/summary.csv

setsid "${MPIRUN[@]}" "$NLCS" sweep "$STUDY" -o mpi-killed -q > mpi-killed.log 2>&1 &
BACKGROUND+=($!)
launcher=$!
rank1=""
for _ in $(seq 1 1000); do
  for pid in $(pgrep -f "nlcs sweep $STUDY -o mpi-killed" || true); do
    if tr '\0' '\n' < /proc/$pid/environ 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=1"; then rank1=$pid; fi
  done
  # Kill it once it is running a point (its first marker written or not).
  [ -n "$rank1" ] && [ -d mpi-killed/points ] && break
  sleep 0.02
done
[ -n "$rank1" ] || fail "no MPI rank 1 appeared"
kill -9 "$rank1"
wait "$launcher" && fail "mpirun went on after a rank was killed" || true
before=$(ls mpi-killed/points/*/point.json 2>/dev/null | wc -l)
[ "$before" -lt 6 ] || fail "every point finished before rank 1 was killed"
"${MPIRUN[@]}" "$NLCS" sweep "$STUDY" -o mpi-killed -q > mpi-resumed.log 2>&1 || { cat mpi-resumed.log; fail "MPI resume"; }
grep -q "6 points ($before kept from an earlier run, $((6 - before)) run now, over 2 MPI ranks): 4 ok, 2 failed" \
  mpi-resumed.log || { cat mpi-resumed.log; fail "MPI resume counts (before: $before)"; }
same_rows serial/summary.csv mpi-killed/summary.csv
echo "cli:sweep passed"
