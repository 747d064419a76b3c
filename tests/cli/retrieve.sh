#!/usr/bin/env bash
# CLI end-to-end for `nlcs retrieve` and `nlcs run`: JSON, pictures, the result
# file, one clear line for each kind of broken input, and no output that
# replaces an input, a file in the picture folder's place or (without
# --force) an earlier result.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3 TO_FITS=$4  # TO_FITS: tests/cli/run_to_fits.cc, a dataset frame as FITS
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
# A coarse version of the lab case keeps the test quick (the physics tests use full sampling).
# Its ROIs are the lab scene's earlier, smaller ones (margin 1.4, 488 pixels), which lose
# the light the coma throws outwards: the retrieval must say so.
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 "${small[@]}" > /dev/null

"$NLCS" retrieve lab.h5 -o result.h5 --iterations 60 --png pictures --json > result.json 2> warnings.txt
# Every channel's ROI loses light here: each is reported, on stderr and in the result.
[ "$(grep -c "^warning: channel z[0-9]*: the ROI's 2-pixel border averages .* light leaves the ROI" warnings.txt)" -eq 4 ] \
  || { cat warnings.txt; echo "expected 4 ROI-border warnings"; exit 1; }
$PY - <<'PYEOF'
import json, h5py
r = json.load(open("result.json"))
for key in ("residual_rms_waves", "residual_rms_waves_no_tilt", "iterations", "termination", "zernike_noll"):
    assert key in r, key
assert len(r["zernike_noll"]) == 36
# The coma the DM was asked for dominates the retrieved wavefront.
z = r["zernike_noll"]
assert abs(z[7]) == max(abs(c) for c in z[1:]), z[:11]
f = h5py.File("result.h5", "r")
assert f.attrs["nlcs_schema"] == "nlcs.result"
phase = f["entry/phase/unwrapped"]
assert phase.attrs["units"] == "rad" and phase.attrs["pitch_m"] > 0 and phase.attrs["plane"] == "pupil"
assert "rms_waves" in f["entry/residual"].attrs
assert f["entry/summary"].attrs["iterations"] == r["iterations"]
planes = f["entry/planes"]
assert list(planes.attrs["names"]) == ["z200", "z250", "z300", "z350"], planes.attrs["names"]
assert (planes["edge_light"][...] > 0.05).all() and (planes["unusable_pixels"][...] == 0).all()
assert list(f["entry/summary"].attrs["warnings"]) == r["warnings"] and len(r["warnings"]) == 4
print("retrieve ok: Z8", z[7], "waves, residual", r["residual_rms_waves"])
PYEOF
for picture in measured stretched retrieved retrieved-wrapped truth residual; do
  [ -s "pictures/$picture.png" ] || { echo "missing pictures/$picture.png"; exit 1; }
done
"$NLCS" retrieve lab.h5 -o gs.h5 --algorithm gs --iterations 20 | grep -q "retrieved frame 0"

# --unwrap and --precision: the choices reach the solver and are recorded in the result.
"$NLCS" retrieve lab.h5 -o gs.h5 --algorithm gs --iterations 20 --json --force > gs.json
"$NLCS" retrieve lab.h5 -o gs-ls.h5 --algorithm gs --iterations 20 --unwrap least-squares \
  --precision float --json > gs-ls.json
"$NLCS" retrieve lab.h5 -o lbfgs-float.h5 --iterations 60 --precision float --json > lbfgs-float.json
$PY - <<'PYEOF'
import json, h5py
d = json.load(open("gs.json"))
f = json.load(open("gs-ls.json"))
assert (d["precision"], d["unwrap"]) == ("double", "reliability"), d
assert (f["precision"], f["unwrap"]) == ("float", "least-squares"), f
g = h5py.File("gs-ls.h5", "r")
assert g["entry/summary"].attrs["precision"] == "float"
assert g["entry/phase"].attrs["unwrap"] == "least-squares"
assert "Ghiglia" in g["entry/phase"].attrs["unwrapper"], g["entry/phase"].attrs["unwrapper"]
h = h5py.File("gs.h5", "r")
assert h["entry/summary"].attrs["precision"] == "double"
assert "Herraez" in h["entry/phase"].attrs["unwrapper"]
# The residual is measured on the wrapped phase, so the unwrapper does not change it;
# float GS differs from double by round-off (~1e-7 per transform), far below 1e-3 waves.
assert abs(f["residual_rms_waves"] - d["residual_rms_waves"]) < 1e-3, (f, d)
# Float L-BFGS finds the same coma as double L-BFGS (result.json) to 1 % of it: float
# gradients carry ~1e-7 relative round-off, so L-BFGS takes a slightly different path.
r = json.load(open("result.json"))
l = json.load(open("lbfgs-float.json"))
assert l["precision"] == "float"
assert abs(l["zernike_noll"][7] - r["zernike_noll"][7]) < 0.01 * abs(r["zernike_noll"][7]), (l, r)
print("precision/unwrap ok: GS residual double", d["residual_rms_waves"], "float", f["residual_rms_waves"])
PYEOF

# The default misfit is the likelihood (result.json); --misfit amplitude (and
# retrieval.misfit through --set) reaches the solver and is recorded.
"$NLCS" retrieve lab.h5 -o amplitude.h5 --iterations 20 --misfit amplitude --json > amplitude.json
"$NLCS" retrieve lab.h5 -o amplitude-set.h5 --iterations 20 --set retrieval.misfit='"amplitude"' \
  | grep -q "with lbfgs (amplitude misfit)"
$PY - <<'PYEOF'
import json, h5py
j = json.load(open("amplitude.json"))
assert j["misfit"] == "amplitude", j
assert json.load(open("result.json"))["misfit"] == "likelihood"
for name in ("amplitude.h5", "amplitude-set.h5"):
    assert h5py.File(name, "r")["entry/summary"].attrs["misfit"] == "amplitude", name
assert h5py.File("result.h5", "r")["entry/summary"].attrs["misfit"] == "likelihood"
print("misfit ok: amplitude residual", j["residual_rms_waves"])
PYEOF

# A bad choice: exit 2, one line naming the option and the choices, nothing written.
expect_usage() {  # expect_usage TEXT args...
  local text=$1
  shift
  local rc=0
  "$NLCS" "$@" > /dev/null 2> err.txt || rc=$?
  [ "$rc" -eq 2 ] || { echo "nlcs $*: expected exit 2, got $rc"; cat err.txt; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
}
expect_usage "--unwrap 'bogus': must be 'reliability' or 'least-squares'" \
  retrieve lab.h5 -o bad.h5 --unwrap bogus
expect_usage "--precision 'half': must be 'double' or 'float'" retrieve lab.h5 -o bad.h5 --precision half
expect_usage "--misfit 'poisson': must be 'amplitude' or 'likelihood'" retrieve lab.h5 -o bad.h5 --misfit poisson
[ ! -e bad.h5 ] || { echo "a refused retrieve left bad.h5"; exit 1; }
expect_usage "--precision 'single': must be 'double' or 'float'" \
  run "$SRC/scenes/lab-f500.toml" -o run-bad --precision single
[ ! -e run-bad ] || { echo "a refused run simulated into run-bad"; exit 1; }

# Broken inputs: exit 1, one line naming the problem, no result file.
expect_error() {  # expect_error TEXT DATASET [args]
  local text=$1 dataset=$2
  shift 2
  if "$NLCS" retrieve "$dataset" -o bad.h5 --iterations 5 "$@" 2> err.txt; then
    echo "retrieve $dataset $* succeeded"; exit 1
  fi
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
  [ ! -e bad.h5 ] || { echo "a failed retrieve left bad.h5"; exit 1; }
}
damage() {  # damage NAME PYTHON-STATEMENT (f is the file)
  cp lab.h5 "$1"
  $PY -c "import h5py, numpy as np; f = h5py.File('$1', 'r+'); $2"
}
damage missing.h5 "del f['entry/channels/z250']"
expect_error "missing.h5:/entry/channels/z250: group is missing" missing.h5
damage pitch.h5 "f['entry/channels/z300/data'].attrs['pitch_m'] = -1.0"
expect_error "pitch.h5:/entry/channels/z300/data: attribute pitch_m = -1: must be finite and > 0" pitch.h5
damage zero.h5 "d = f['entry/channels/z200/data']; d[...] = 0"
expect_error "channel z200: the image holds no light" zero.h5
# A scene that sends one channel all the light leaves the others nothing but
# noise: refused when it loads, naming the first dark channel and its scene
# line, rather than simulated and retrieved from noise.
rc=0
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o dark.h5 "${small[@]}" --set 'splitter.channel=[
  {name = "z200", path = [{air = "200 mm"}], flux_fraction = 1.0}, {name = "z250", path = [{air = "250 mm"}]},
  {name = "z300", path = [{air = "300 mm"}]}, {name = "z350", path = [{air = "350 mm"}]}]' > /dev/null 2> dark.err || rc=$?
[ "$rc" -eq 1 ] || { echo "a scene with a dark channel: expected exit 1, got $rc"; cat dark.err; exit 1; }
[ "$(wc -l < dark.err)" -eq 1 ] && grep -qF "channel 2 (z250) collects 0 electrons per frame" dark.err \
  || { cat dark.err; exit 1; }
[ ! -e dark.h5 ] || { echo "a refused simulate wrote dark.h5"; exit 1; }
damage nan.h5 "d = f['entry/channels/z350/data']; d[0, 10, 10] = np.nan"
expect_error "nan.h5:/entry/channels/z350/data: frame 0: pixel (x 10, y 10) is nan, not a finite ADU value" nan.h5
expect_error "channel 1 is 'z100' with a 542-pixel ROI in the scene but 'z200' with 488 pixels" \
  lab.h5 --scene "$SRC/scenes/paper-sim-f300.toml"
expect_error "--frame 3: the dataset has frames 0..0" lab.h5 --frame 3

# FITS lab frames: frame 0 of lab.h5 written as FITS (whole frame, dark, one ROI per channel)
# and retrieved with the scene it was simulated with.
mkdir -p fits && "$TO_FITS" lab.h5 fits
scene=(--scene "$SRC/scenes/lab-f500.toml" "${small[@]}" --iterations 60)
"$NLCS" retrieve "${scene[@]}" --fits fits/frame.fits -o fits-frame.h5 --json > fits-frame.json
"$NLCS" retrieve "${scene[@]}" --fits fits/frame.fits --dark fits/dark.fits -o fits-dark.h5 > /dev/null
"$NLCS" retrieve "${scene[@]}" --fits fits/z200.fits fits/z250.fits fits/z300.fits fits/z350.fits \
  -o fits-rois.h5 > /dev/null
$PY - <<'PYEOF'
import json, h5py, numpy as np
ref = h5py.File("result.h5", "r")["entry"]  # from lab.h5 itself, --iterations 60 as here
mask = ref["phase/mask"][...] > 0.5
truth = ref["phase/unwrapped"][...] - ref["residual/data"][...]  # truth on the retrieval grid
def residual(entry):  # waves RMS against truth, piston removed, like the HDF5 retrieval's
    d = (entry["phase/unwrapped"][...] - truth)[mask]
    return np.sqrt(np.mean((d - d.mean()) ** 2)) / (2 * np.pi)
ref_res = ref["residual"].attrs["rms_waves"]
for name in ("fits-frame.h5", "fits-rois.h5", "fits-dark.h5"):
    e = h5py.File(name, "r")["entry"]
    assert e["summary"].attrs["precision"] == "double"
    assert "residual" not in e  # FITS frames carry no truth
    res = residual(e)
    # The FITS files hold the dataset's ADU exactly (uint16, and float32 of integers) and
    # the dark frame is the bias (the lab scene has no dark current), so the electrons are
    # the dataset's. But FFTW_MEASURE may pick other algorithms in another process, so the
    # round-off differs and L-BFGS can take a slightly different path: up to 9e-4 waves
    # seen between processes; 3e-3 waves is still far below the 0.025-wave residual.
    assert abs(res - ref_res) < 3e-3, (name, res, ref_res)
    print(name, "residual", res, "waves; from the HDF5 run", ref_res)
j = json.load(open("fits-frame.json"))
# The same coma as from the dataset, to 1 % (the same process-to-process round-off as above).
z8 = json.load(open("result.json"))["zernike_noll"][7]
assert abs(j["zernike_noll"][7] - z8) < 0.01 * abs(z8), (j["zernike_noll"][7], z8)
assert "fits/frame.fits" in h5py.File("fits-frame.h5", "r")["entry"].attrs["input"]
PYEOF

# Broken FITS input: one line naming the file and what to do; nothing written.
expect_fits_error() {  # expect_fits_error CODE TEXT args...
  local code=$1 text=$2
  shift 2
  local rc=0
  "$NLCS" retrieve "$@" -o bad.h5 > /dev/null 2> err.txt || rc=$?
  [ "$rc" -eq "$code" ] || { echo "retrieve $*: expected exit $code, got $rc"; cat err.txt; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
  [ ! -e bad.h5 ] || { echo "a failed retrieve left bad.h5"; exit 1; }
}
expect_fits_error 1 "fits/z200.fits: the image is 488 x 488 pixels (x by y) but the scene's detector is" \
  "${scene[@]}" --fits fits/z200.fits
expect_fits_error 1 "fits/frame.fits: the image is" "${scene[@]}" \
  --fits fits/frame.fits fits/z250.fits fits/z300.fits fits/z350.fits
expect_fits_error 2 "--fits: 2 files given; give one whole detector frame or one ROI image per channel (4)" \
  "${scene[@]}" --fits fits/z200.fits fits/z250.fits
expect_fits_error 1 "fits/none.fits: " "${scene[@]}" --fits fits/none.fits
expect_fits_error 2 "--fits needs --scene SCENE.toml" --fits fits/frame.fits
expect_fits_error 2 "--dark: 1 files given for 4 --fits file(s)" "${scene[@]}" --dark fits/dark.fits \
  --fits fits/z200.fits fits/z250.fits fits/z300.fits fits/z350.fits
cp fits/z300.fits fits/nan.fits
$PY - <<'PYEOF'
# A NaN in the first pixel of the float image: the data start after the header block(s).
raw = bytearray(open("fits/nan.fits", "rb").read())
end = next(k for k in range(0, len(raw), 80) if raw[k:k + 8] == b"END     ")
start = (end // 2880 + 1) * 2880
raw[start:start + 4] = b"\x7f\xc0\x00\x00"
open("fits/nan.fits", "wb").write(raw)
PYEOF
expect_fits_error 1 "fits/nan.fits: 1 pixel(s) are NaN, infinite or BLANK (first at x = 1, y = 1" \
  "${scene[@]}" --fits fits/z200.fits fits/z250.fits fits/nan.fits fits/z350.fits

# Outputs that would destroy something: exit 1, one line, nothing changed, no work done.
cp lab.h5 keep.h5
expect_refused() {  # expect_refused TEXT args...
  local text=$1
  shift
  local rc=0
  timeout 60 "$NLCS" "$@" > /dev/null 2> err.txt || rc=$?
  [ "$rc" -eq 1 ] || { echo "nlcs $*: expected exit 1, got $rc"; cat err.txt; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
  ! grep -q "unexpected error" err.txt || { cat err.txt; exit 1; }
}
expect_refused "keep.h5: is also an input of this command" retrieve keep.h5 -o keep.h5 --force
cmp keep.h5 lab.h5 || { echo "retrieve -o DATASET replaced the dataset"; exit 1; }
expect_refused "result.h5: exists; give --force to replace it" retrieve lab.h5 -o result.h5
expect_refused "fits/frame.fits: is also an input of this command" \
  retrieve "${scene[@]}" --fits fits/frame.fits -o fits/frame.fits --force
echo "not a folder" > pictures.txt
expect_refused "pictures.txt: is a file, not a folder; give the picture folder the name of a folder" \
  retrieve lab.h5 -o new.h5 --png pictures.txt
[ "$(cat pictures.txt)" = "not a folder" ] && [ ! -e new.h5 ] || { echo "--png onto a file wrote"; exit 1; }
expect_refused "pictures/measured.png: exists; give --force to replace it" \
  retrieve lab.h5 -o new.h5 --png pictures
[ ! -e new.h5 ] || { echo "a refused retrieve wrote new.h5"; exit 1; }
# A retrieval grid the machine cannot hold (8192^2 L-BFGS in double: ~35 GB
# by the estimate) is refused before any work; skipped on a machine that holds it.
avail_kb=$(awk '/^MemAvailable:/ {print $2}' /proc/meminfo)
if [ "$avail_kb" -lt 30000000 ]; then
  expect_refused "the retrieval needs about" retrieve lab.h5 -o big.h5 --set retrieval.grid=8192 \
    --set 'retrieval.pitch="4 um"'
  grep -qF "(retrieval.grid = 8192, 4 planes), this machine has" err.txt || { cat err.txt; exit 1; }
  grep -qF -- "--force" err.txt
  [ ! -e big.h5 ] || { echo "a refused retrieval wrote big.h5"; exit 1; }
fi
# --help says where the optical axis sits in an ROI.
"$NLCS" retrieve --help | tr '\n' ' ' | grep -qF "The optical axis meets each channel's ROI at the centre of its pixel (n/2, n/2)" \
  || { echo "nlcs retrieve --help does not say where the optical axis sits"; exit 1; }

# nlcs run: simulate + retrieve + pictures in one folder.
"$NLCS" run "$SRC/scenes/lab-f500.toml" -o run-out "${small[@]}" --unwrap least-squares > run.log
grep -q "residual against truth" run.log
$PY -c "import h5py; assert h5py.File('run-out/result.h5', 'r')['entry/phase'].attrs['unwrap'] == 'least-squares'"
[ -s run-out/run.h5 ] && [ -s run-out/result.h5 ] && [ -s run-out/residual.png ]
# Again into the same folder: refused at once without --force; the folder a file.
expect_refused "run-out/run.h5: exists; give --force to replace it" run "$SRC/scenes/lab-f500.toml" -o run-out "${small[@]}"
expect_refused "pictures.txt: is a file, not a folder" run "$SRC/scenes/lab-f500.toml" -o pictures.txt "${small[@]}"
echo "retrieve CLI ok"
