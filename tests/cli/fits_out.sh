#!/usr/bin/env bash
# CLI end-to-end for FITS (issue 19, item 1): `nlcs retrieve --fits-out` and
# `nlcs run --fits-out` write FITS images whose data are the HDF5 result's,
# whose headers carry BUNIT, a WCS astropy parses to the right pixel scale,
# the wavelength and the provenance; existing images are refused without
# --force. On input, a cube's plane and an image section read as the frame
# itself, and a bad section is one line.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3 TO_FITS=$4  # TO_FITS: tests/cli/run_to_fits.cc, a dataset frame as FITS
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }
$PY -c "import astropy" 2> /dev/null || fail "astropy is missing: apt-get install python3-astropy (tools/install-deps.sh)"
# The coarse lab case of cli:retrieve, a few GS iterations: this checks files, not accuracy.
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 "${small[@]}" > /dev/null
"$NLCS" retrieve lab.h5 -o result.h5 --algorithm gs --iterations 10 --fits-out fits > /dev/null 2>&1

check_fits() {  # RESULT.h5 FITS_DIR RUN.h5
$PY - "$@" <<'PYEOF'
import sys
import h5py, numpy as np
from astropy.io import fits
from astropy.wcs import WCS
from astropy.wcs.utils import proj_plane_pixel_scales
result, folder, run = sys.argv[1:4]
f = h5py.File(result, "r")
e = f["entry"]
prov = e["provenance"].attrs
pitch = e["phase/unwrapped"].attrs["pitch_m"]
def long_string(h, key):
    # A string over several cards (CONTINUE). Joined here from the raw cards: Debian's astropy
    # 5.2 drops text after a '' (a quote) in a CONTINUE card (astropy issue 14581, fixed in 5.3).
    cards = [h.tostring()[i:i + 80] for i in range(0, len(h.tostring()), 80)]
    k = next(i for i, c in enumerate(cards) if c.startswith(f"{key:8}= "))
    parts, text = [], cards[k][10:]
    while True:
        value = text.strip()
        assert value.startswith("'"), value
        value = value[1:value.rindex("'")].rstrip().replace("''", "'")
        if not value.endswith("&"):
            parts.append(value)
            break
        parts.append(value[:-1])
        k += 1
        assert cards[k].startswith("CONTINUE"), cards[k]
        text = cards[k][8:]
    joined = "".join(parts)
    if "'" not in joined:
        assert h[key] == joined, (h[key], joined)  # astropy reads it itself
    return joined
def header_ok(h, bunit):
    assert h["BUNIT"] == bunit, (h["BUNIT"], bunit)
    assert h["WAVELEN"] == e.attrs["wavelength_m"], h["WAVELEN"]
    assert h["NLCSVER"] == prov["nlcs_version"] and h["GITCOMMT"] == prov["git_commit"], (h["NLCSVER"], h["GITCOMMT"])
    assert long_string(h, "CMDLINE") == prov["command_line"], long_string(h, "CMDLINE")
    assert h["DATE"] == prov["utc_time"].rstrip("Z"), h["DATE"]
    assert h["OBJECT"] == e.attrs["title"] and h["INPUT"] == e.attrs["input"]
    assert h["SCENE"], h["SCENE"]
    assert h["CUNIT1"] == "m" and h["CTYPE1"] == "X" and h["CTYPE2"] == "Y"
def pupil_wcs_ok(h, shape):
    w = WCS(h)
    scales = proj_plane_pixel_scales(w.celestial if w.has_celestial else w)
    assert np.allclose(scales[:2], pitch, rtol=1e-12), (scales, pitch)
    assert h["PIXSCALE"] == pitch
    ny, nx = shape[-2:]
    # Pixel j (0-based) is at the grid's X(j): the HDF5 x and y axes.
    coords = w.pixel_to_world_values(*([np.arange(nx), np.zeros(nx)] + ([np.zeros(nx)] if w.naxis == 3 else [])))
    assert np.allclose(coords[0], e["phase/x"][...], rtol=0, atol=1e-12 * pitch * nx), (coords[0][:3], e["phase/x"][:3])
    coords = w.pixel_to_world_values(*([np.zeros(ny), np.arange(ny)] + ([np.zeros(ny)] if w.naxis == 3 else [])))
    assert np.allclose(coords[1], e["phase/y"][...], rtol=0, atol=1e-12 * pitch * ny)
    assert str(w.wcs.cunit[0]) == "m"
for name, path, bunit in [("phase.fits", "phase/unwrapped", "rad"), ("phase-wrapped.fits", "phase/wrapped", "rad"),
                          ("residual.fits", "residual/data", "rad"),
                          ("pupil-amplitude.fits", "solver_input/pupil_amplitude", ""),
                          ("stretched.fits", "solver_input/amplitude", ""),
                          ("stretched-weight.fits", "solver_input/weight", "")]:
    with fits.open(f"{folder}/{name}") as hdul:
        h, data = hdul[0].header, hdul[0].data
        assert data.dtype.byteorder in ">=" and data.dtype.kind == "f" and data.dtype.itemsize == 8, data.dtype
        assert np.array_equal(data, e[path][...]), name  # float64: bit for bit
        header_ok(h, bunit)
        pupil_wcs_ok(h, data.shape)
        if data.ndim == 3:
            names = list(e["solver_input"].attrs["names"])
            assert [h[f"PLANE{k + 1}"] for k in range(len(names))] == names
            assert [h[f"ZEFF{k + 1}"] for k in range(len(names))] == list(e["solver_input/z_eff"][...])
            assert [h[f"SCALE{k + 1}"] for k in range(len(names))] == list(e["solver_input/scale"][...])
assert fits.getheader(f"{folder}/residual.fits")["RMSWAVES"] == e["residual"].attrs["rms_waves"]
# Measured planes: one per channel, electrons, at the detector pitch, the axis at ROI pixel (n/2, n/2).
r = h5py.File(run, "r")
for name in e["planes"].attrs["names"]:
    with fits.open(f"{folder}/measured-{name}.fits") as hdul:
        h, data = hdul[0].header, hdul[0].data
        roi = r[f"entry/channels/{name}/data"]
        n = roi.shape[-1]
        assert data.shape == (n, n) and data.sum() > 0, data.shape
        header_ok(h, "electron")
        assert h["CHANNEL"] == name
        w = WCS(h)
        assert np.allclose(proj_plane_pixel_scales(w), roi.attrs["pitch_m"], rtol=1e-12)
        x, y = w.pixel_to_world_values(n // 2, n // 2)
        assert abs(x) < 1e-15 and abs(y) < 1e-15, (x, y)
        # Electrons from the dataset's ADU (its gain and bias), dark removed: the same image up to
        # a constant (the mean dark signal), so the differences are constant to rounding.
        det = r["entry/detector"].attrs
        d = data - (roi[0].astype(float) - det["bias_adu"]) * det["gain_e_per_adu"]
        assert np.ptp(d) < 1e-9 * np.abs(data).max(), np.ptp(d)
print("FITS ok:", sorted(__import__("os").listdir(folder)))
PYEOF
}
check_fits result.h5 fits lab.h5

# Existing images are refused before any work, one line naming the file and --force.
if "$NLCS" retrieve lab.h5 -o again.h5 --algorithm gs --iterations 10 --fits-out fits > again.out 2> again.err; then
  fail "retrieve --fits-out over existing images succeeded without --force"
fi
[ "$(wc -l < again.err)" -eq 1 ] && grep -qE "fits/phase.fits: (already )?exists; .*--force" again.err \
  || { cat again.err; fail "the refusal does not name fits/phase.fits and --force"; }
[ ! -e again.h5 ] || fail "the refused retrieve wrote again.h5"
"$NLCS" retrieve lab.h5 -o result.h5 --algorithm gs --iterations 10 --fits-out fits --force > /dev/null 2>&1
check_fits result.h5 fits lab.h5 > /dev/null

# nlcs run writes them too.
"$NLCS" run "$SRC/scenes/lab-f500.toml" -o run "${small[@]}" --set retrieval.iterations=10 --algorithm gs \
  --fits-out run/fits > /dev/null 2>&1
check_fits run/result.h5 run/fits run/run.h5 > /dev/null

# On input: the frame as plane 2 of a cube, and as the section that is the whole frame,
# retrieve exactly as the frame itself.
mkdir -p lab && "$TO_FITS" lab.h5 lab
$PY - <<'PYEOF'
import numpy as np
from astropy.io import fits
frame = fits.getdata("lab/frame.fits").astype(np.float64)
fits.PrimaryHDU(np.stack([np.zeros_like(frame), frame]).astype(np.float32)).writeto("lab/cube.fits")
ext = fits.HDUList([fits.PrimaryHDU(), fits.ImageHDU(frame.astype(np.float32), name="SCI")])
ext.writeto("lab/ext.fits")
PYEOF
read -r NY NX < <($PY -c "from astropy.io import fits; print(*fits.getdata('lab/frame.fits').shape)")
scene=(--scene "$SRC/scenes/lab-f500.toml" "${small[@]}" --algorithm gs --iterations 10)
"$NLCS" retrieve "${scene[@]}" --fits lab/frame.fits -o frame.h5 > /dev/null 2>&1
"$NLCS" retrieve "${scene[@]}" --fits "lab/cube.fits[*,*,2]" -o cube.h5 > /dev/null 2>&1
"$NLCS" retrieve "${scene[@]}" --fits "lab/ext.fits[SCI][1:$NX,1:$NY]" -o ext.h5 > /dev/null 2>&1
$PY - <<'PYEOF'
import h5py, numpy as np
ref = h5py.File("frame.h5", "r")["entry/phase/unwrapped"][...]
for name in ("cube.h5", "ext.h5"):
    assert np.array_equal(h5py.File(name, "r")["entry/phase/unwrapped"][...], ref), name
print("cube and section input ok")
PYEOF
# A bad section: one line naming the file, exit 1.
expect_input_error() {  # MESSAGE FITS...
  local message=$1; shift
  local status=0
  "$NLCS" retrieve "${scene[@]}" --fits "$@" -o bad.h5 > bad.out 2> bad.err || status=$?
  [ "$status" -eq 1 ] || { cat bad.err; fail "$*: exit status $status, expected 1"; }
  [ "$(wc -l < bad.err)" -eq 1 ] || { cat bad.err; fail "$*: not one line"; }
  grep -qF -- "$message" bad.err || { cat bad.err; fail "$*: expected '$message'"; }
}
expect_input_error "lab/cube.fits: HDU 0 is a cube of 2 planes of $NX x $NY; pick one plane" lab/cube.fits
expect_input_error "the section's x range 1:$((NX + 1)) is outside the image's 1..$NX" "lab/frame.fits[1:$((NX + 1)),*]"
expect_input_error "lab/frame.fits[1:10,1:10]: the image is 10 x 10 pixels (x by y)" "lab/frame.fits[1:10,1:10]"
expect_input_error "lab/ext.fits[2]: HDU 2 does not exist (the file has HDUs 0..1)" "lab/ext.fits[2]"
echo "cli:fits-out ok"
