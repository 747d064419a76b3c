#!/usr/bin/env bash
# CLI end-to-end for `nlcs loop` (issue 7): a short closed loop and an open
# loop from the same seeds on the small loop scene -> loop.h5 (schema
# nlcs.loop, checked with h5py) and, with --png, the mean residual phase and
# the residual and Strehl plots against time; a gain above the stable limit
# stops the loop with one clear line and exit code 1, the telemetry still
# written; usage errors exit 2.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
SCENE=$SRC/tests/scenes/loop-small.toml
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }

"$NLCS" loop --help | grep -q "usage: nlcs loop SCENE.toml -o LOOP.h5"
"$NLCS" --help | grep -q "loop"

# 10 frames: the loop settles in about 5 (tests/physics/loop_test.cc).
"$NLCS" loop "$SCENE" -o closed.h5 --frames 10 --gain 0.5 --png pictures > closed.log
grep -q "wrote closed.h5" closed.log
for picture in mean_residual.png residual.svg strehl.svg; do
  grep -q "wrote pictures/$picture" closed.log || fail "no 'wrote pictures/$picture'"
  [ -s pictures/$picture ] || fail "no pictures/$picture"
done
head -c 8 pictures/mean_residual.png | od -An -tx1 | grep -q "89 50 4e 47" || fail "mean_residual.png is not a PNG"
[ ! -e pictures/residual.png ] && [ ! -e pictures/strehl.png ] || fail "PNG line plots written"
[ -z "$(find pictures -name '*.tmp.*')" ] || fail "temporary picture left behind"
"$NLCS" loop "$SCENE" -o open.h5 --frames 10 --open-loop > open.log
[ ! -e closed.h5.partial ] && [ ! -e open.h5.partial ] || fail "temporary file left behind"

$PY - <<'PY'
import h5py, numpy as np
def load(path):
    f = h5py.File(path, "r")
    assert f.attrs["nlcs_schema"] == "nlcs.loop" and f.attrs["nlcs_schema_version"] == 1
    e = f["entry"]
    assert e.attrs["frames_run"] == 10 and e.attrs["diverged"] == 0, dict(e.attrs)
    t = e["telemetry"]
    for name in ("residual_rms_rad", "residual_rms_waves", "residual_rms_nm", "open_loop_rms_rad",
                 "fitting_rms_rad", "strehl", "iterations", "retrieval_seconds", "saturated_actuators"):
        assert t[name].shape == (10,), name
        assert "units" in t[name].attrs, name
    assert e["dm_command"].shape == (10, 32) and e["dm_command"].attrs["units"] == "m"
    assert "[turbulence]" in e["scene"][()].decode()
    assert "command_line" in e["provenance"].attrs
    return e, t
ce, c = load("closed.h5")
oe, o = load("open.h5")
assert oe.attrs["open_loop"] == 1 and oe.attrs["gain"] == 0.0
m = ce["mean_residual_phase"]
assert m.ndim == 2 and m.attrs["units"] == "rad" and m.attrs["pitch_m"] > 0 and m.attrs["mean_from"] == 5
assert m.attrs["plane"] == "pupil" and np.isfinite(m[:]).all()
r = c["residual_rms_rad"][:]
# Same seeds: the open-loop residual is the same turbulence in both files.
assert np.allclose(o["residual_rms_rad"][:], c["open_loop_rms_rad"][:], rtol=1e-12)
assert np.allclose(r / (2 * np.pi), c["residual_rms_waves"][:])
assert np.allclose(c["strehl"][:], np.exp(-r ** 2))
# The last frames against the open loop: the physics test asks for more
# (frames 10..39); after 5-9 frames 2x is a safe floor (measured ~2.8x).
assert r[5:].mean() * 2 < o["residual_rms_rad"][5:].mean(), (r, o["residual_rms_rad"][:])
# The open loop never moves the DM.
d = oe["dm_command"][:]
assert np.all(d == d[0])
# The line plots: SVG with one series a curve (closed loop, open loop, and the
# DM fitting floor on the residual plot), axis labels with units, a legend.
import xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
# The fitting floor is drawn where the telemetry has one (> 0, not the -1 of "not computed").
floor = int(bool(np.any(c["fitting_rms_rad"][:] > 0)))
for name, curves, y_label in (("residual", 2 + floor, "residual wavefront RMS (nm)"), ("strehl", 2, "Strehl ratio")):
    root = ET.parse(f"pictures/{name}.svg").getroot()
    assert root.tag == ns + "svg", name
    series = [g for g in root.iter(ns + "g") if g.get("class") == "series"]
    assert len(series) == curves, (name, len(series))
    assert all(len(list(g.iter(ns + "polyline"))) >= 1 for g in series), name
    assert [g.get("data-label") for g in series][:2] == ["closed loop, gain 0.5", "open loop, same turbulence"]
    text = {t.get("class"): t.text for t in root.iter(ns + "text") if t.get("class")}
    assert text["x-label"] == "time (ms)" and text["y-label"] == y_label, (name, text)
    frame = next(r for r in root.iter(ns + "rect") if r.get("class") == "frame")
    assert frame.get("data-y-log") == ("1" if name == "residual" else "0"), name
    # 10 frames at the scene's frame rate: x spans frame 0 to frame 9.
    assert float(frame.get("data-x-min")) == 0 and float(frame.get("data-x-max")) > 0, name
    assert any(g.get("class") == "legend" for g in root.iter(ns + "g")), name
PY

# The real-time path (--realtime): float GS with its own push-pull matrix, recorded as the sensor.
"$NLCS" loop "$SCENE" -o realtime.h5 --frames 10 --gain 0.5 --realtime > realtime.log
$PY - <<'PY'
import h5py, numpy as np
e = h5py.File("realtime.h5", "r")["entry"]
assert e.attrs["sensor"] == "realtime" and e.attrs["sensor_iterations"] == 10, dict(e.attrs)
assert h5py.File("closed.h5", "r")["entry"].attrs["sensor"] == "retrieval"
r = e["telemetry"]["residual_rms_rad"][:]
o = e["telemetry"]["open_loop_rms_rad"][:]
# Measured ~3x after 5-9 frames (as the retrieval sensor); 2x is the floor here too.
assert r[5:].mean() * 2 < o[5:].mean(), (r, o)
assert (e["telemetry"]["iterations"][1:] == 10).all()
PY

# Above the stable gain: stopped, reported in one line, exit code 1, file written.
set +e
# (The real-time sensor: its matrix takes a second, the retrieval's a minute;
# the stopping and reporting are the loop's, whatever the sensor.)
"$NLCS" loop "$SCENE" -o unstable.h5 --frames 20 --gain 2.5 --realtime > unstable.log 2> unstable.err
code=$?
set -e
[ "$code" -eq 1 ] || { cat unstable.err; fail "gain 2.5: exit code $code, expected 1"; }
grep -q "loop diverged at frame" unstable.err || { cat unstable.err; fail "no divergence message"; }
$PY -c "
import h5py; e = h5py.File('unstable.h5', 'r')['entry']
assert e.attrs['diverged'] == 1 and e.attrs['frames_run'] < 20, dict(e.attrs)
"

# Usage errors: exit code 2, one line naming the option.
set +e
"$NLCS" loop "$SCENE" -o bad.h5 --delay 0 2> delay.err; code=$?
set -e
[ "$code" -eq 2 ] || fail "--delay 0: exit code $code, expected 2"
grep -q "loop.delay = 0" delay.err || { cat delay.err; fail "--delay 0 message"; }
[ "$(wc -l < delay.err)" -eq 1 ] || fail "--delay 0: more than one line"
[ ! -e bad.h5 ] || fail "bad.h5 written on a usage error"
set +e
"$NLCS" loop "$SRC/tests/scenes/imat-small.toml" -o bad.h5 --frames 2 2> noturb.err; code=$?
set -e
[ "$code" -eq 1 ] || fail "scene without turbulence: exit code $code"
grep -q "no \[turbulence\]" noturb.err || { cat noturb.err; fail "no-turbulence message"; }
# No output replaces an input, a file in the picture folder's place or
# (without --force) an earlier one: exit 1, one line, before the interaction matrix.
cp closed.h5 closed.orig
set +e
"$NLCS" loop "$SCENE" -o closed.h5 --frames 10 2> again.err; code=$?
set -e
[ "$code" -eq 1 ] || fail "rerun onto closed.h5: exit code $code"
[ "$(wc -l < again.err)" -eq 1 ] && grep -q "closed.h5: exists; give --force to replace it" again.err \
  || { cat again.err; fail "rerun onto closed.h5 message"; }
cmp closed.h5 closed.orig || fail "a refused loop changed closed.h5"
echo "not a folder" > pictures.txt
set +e
"$NLCS" loop "$SCENE" -o other.h5 --frames 10 --png pictures.txt 2> png.err; code=$?
"$NLCS" loop "$SCENE" -o other.h5 --frames 10 --png pictures 2> pictures.err; code2=$?
set -e
[ "$code" -eq 1 ] && grep -q "pictures.txt: is a file, not a folder" png.err || { cat png.err; fail "--png onto a file"; }
[ "$code2" -eq 1 ] && grep -q "pictures/mean_residual.png: exists; give --force" pictures.err \
  || { cat pictures.err; fail "--png onto earlier pictures"; }
[ ! -e other.h5 ] || fail "a refused loop wrote other.h5"
# The shipped lab loop scene runs as the README says (5 frames of the
# real-time path; its interaction matrix is most of the time) and closes the loop.
"$NLCS" loop "$SRC/scenes/loop-lab.toml" -o lab.h5 --realtime --frames 5 --gain 0.35 --quiet > lab.log
grep -q "wrote lab.h5" lab.log || { cat lab.log; fail "the shipped loop scene"; }
$PY - <<'PY'
import h5py
t = h5py.File("lab.h5", "r")["entry/telemetry"]
closed, open_ = t["residual_rms_rad"][-1], t["open_loop_rms_rad"][-1]
# After 4 corrections at gain 0.35 the residual is well below the open loop (about 4x here).
assert closed < 0.5 * open_, (closed, open_)
PY
echo "loop CLI OK"
