#!/usr/bin/env bash
# CLI end-to-end for `nlcs bound SCENE.toml` (issue 22, item 2): the
# Cramer-Rao bound of the paper's scene as text and as JSON (strict: no NaN),
# its fall with the photon budget (at least 1/sqrt: read noise weighs more
# at low flux), and one clear line for a bad --modes (exit 2) and a scene
# whose channels hold no light above the noise (exit 1).
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
# The paper's scene on the likelihood test's reduced grid (128^2 of 32 um, the full scene's 4.1 mm).
small=(--set simulation.pupil_samples=128 --set retrieval.grid=128 --set retrieval.pitch="32 um")
scene="$SRC/scenes/paper-sim-f300.toml"

"$NLCS" bound "$scene" "${small[@]}" --modes 21 > text.txt 2> text.err
grep -q "^Cramer-Rao bound, scene paper-sim-f300 at 2e+08 photons per frame, Noll modes 2..21" text.txt \
  || { cat text.txt; fail "text header"; }
grep -q "^residual >= [0-9.e+-]* waves RMS over the pupil ([0-9.e+-]* without tip/tilt)" text.txt \
  || { cat text.txt; fail "text residual line"; }
grep -q " Z21 [0-9.e+-]*$" text.txt || { cat text.txt; fail "per-mode line without Z21"; }

for photons in 1e6 1e8; do
  "$NLCS" bound "$scene" "${small[@]}" --set source.photons_per_frame=$photons --json > bound-$photons.json \
    2> bound-$photons.err
done
$PY - <<'PYEOF'
import json
def strict(path):
    def no_constant(c):
        raise ValueError(f"{path}: {c} is not JSON")
    return json.load(open(path), parse_constant=no_constant)
low, high = strict("bound-1e6.json"), strict("bound-1e8.json")
for b, photons in ((low, 1e6), (high, 1e8)):
    assert b["scene"] == "paper-sim-f300" and b["photons_per_frame"] == photons, b
    assert b["modes"] == 36 and b["noll"] == list(range(2, 37)), b["noll"]
    assert len(b["sigma_waves"]) == 35 and all(s > 0 for s in b["sigma_waves"]), b["sigma_waves"]
    assert 0 < b["rms_waves_no_tilt"] < b["rms_waves"] < b["truth_rms_waves"], b
    # The planes hold the photo-electrons (QE 0.65) but for a few per cent off the grid.
    assert 0.95 * 0.65 * photons <= sum(b["plane_electrons"]) <= 0.65 * photons * (1 + 1e-9), b["plane_electrons"]
    assert b["warnings"] == [] or all(isinstance(w, str) for w in b["warnings"])
# 100x the photons: the bound falls at least 10x (exactly 10x with Poisson noise alone).
ratio = low["rms_waves"] / high["rms_waves"]
assert ratio >= 10 * (1 - 1e-9), ratio
for a, b in zip(low["sigma_waves"], high["sigma_waves"]):
    assert a / b >= 10 * (1 - 1e-9), (a, b)
print(f"bound ok: {low['rms_waves']:.4f} waves at 1e6 photons, {high['rms_waves']:.5f} at 1e8 (ratio {ratio:.2f})")
PYEOF

# Bad input: one line each.
rc=0; "$NLCS" bound "$scene" --modes 1 > modes.out 2> modes.err || rc=$?
[ "$rc" -eq 2 ] || fail "--modes 1: exit $rc, expected 2"
[ "$(wc -l < modes.err)" -eq 1 ] && grep -q "^nlcs bound: error: --modes 1: must be >= 2" modes.err \
  || { cat modes.err; fail "--modes 1: message"; }
rc=0; "$NLCS" bound "$scene" "${small[@]}" --set source.photons_per_frame=100 > faint.out 2> faint.err || rc=$?
[ "$rc" -eq 1 ] || fail "faint scene: exit $rc, expected 1"
[ "$(wc -l < faint.err)" -eq 1 ] && grep -q "^nlcs bound: error: .*z100" faint.err \
  || { cat faint.err; fail "faint scene: message"; }
[ ! -s faint.out ] || fail "faint scene printed a bound"
rc=0; "$NLCS" bound > none.out 2> none.err || rc=$?
[ "$rc" -eq 2 ] && grep -q "missing the scene file" none.err || { cat none.err; fail "no scene"; }
echo "cli bound ok"
