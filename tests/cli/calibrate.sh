#!/usr/bin/env bash
# nlcs calibrate end to end: a "built" sensor (focal length, plane offsets and
# DM registration off the drawing) acquired by the simulated back end, fitted
# from the drawing's scene; the calibrated scene keeps the user's comments,
# reads back in nlcs, and holds the truth within the issue's tolerances. An
# unfinished acquisition is refused with one line.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
SCENE=$SRC/tests/scenes/calib-small.toml
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"

"$NLCS" acquire "$SCENE" -o pokes.h5 --frames 4 --amplitude 100nm --settle 0 \
  --set 'lens.focal_length="492 mm"' \
  --set 'calibration.z_offset=["2 mm", "-1 mm", "3 mm", "-2 mm"]' \
  --set 'dm.registration.shift=[0.2, -0.1]' > /dev/null
"$NLCS" calibrate "$SCENE" pokes.h5 -o calibrated.toml --max-pokes 4 \
  --global-evaluations 150 > report.txt
test -s calibrated.report.txt
grep -q "reduced" report.txt
grep -q "# the drawing's focal length" calibrated.toml   # comments kept
"$NLCS" design calibrated.toml > /dev/null               # nlcs reads it back
$PY - << 'PYEOF'
import tomllib
with open("calibrated.toml", "rb") as f:
    s = tomllib.load(f)
f = float(s["lens"]["focal_length"].split()[0])
assert abs(f / 0.492 - 1) < 0.002, f                      # issue 6: f within 0.2 %
z = [float(v.split()[0]) for v in s["calibration"]["z_offset"]]
truth = [2e-3, -1e-3, 3e-3, -2e-3]
assert max(abs(a - b) for a, b in zip(z, truth)) < 1e-4, z  # every plane within 0.1 mm
reg = s["dm"]["registration"]["shift"]
assert abs(reg[0] - 0.2) < 0.05 and abs(reg[1] + 0.1) < 0.05, reg  # within 0.05 pitch
print(f"calibrate: f {f * 1e3:.4f} mm (truth 492), z offsets {[round(v * 1e3, 4) for v in z]} mm, DM shift {reg}")
PYEOF

# Outputs that would destroy an input or an earlier result: exit 1, one line,
# refused before the fit (in well under the fit's time), nothing changed.
refuse() {  # refuse TEXT args...
  local text=$1
  shift
  local rc=0
  timeout 60 "$NLCS" "$@" > /dev/null 2> err.txt || rc=$?
  [ "$rc" -eq 1 ] || { echo "nlcs $*: expected exit 1, got $rc"; cat err.txt; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
}
cp "$SCENE" own.toml && cp own.toml own.orig && cp pokes.h5 pokes.orig && cp calibrated.toml calibrated.orig
refuse "pokes.h5: is also an input of this command" calibrate "$SCENE" pokes.h5 -o pokes.h5 --force
refuse "own.toml: is also an input of this command" calibrate own.toml pokes.h5 -o new.toml --report own.toml --force
refuse "own.toml: is also an input of this command" calibrate own.toml pokes.h5 -o own.toml --force
refuse "calibrated.toml: exists; give --force to replace it" calibrate "$SCENE" pokes.h5 -o calibrated.toml
refuse "same.txt: given as both the calibrated scene and the report" \
  calibrate "$SCENE" pokes.h5 -o same.txt --report same.txt --force
cmp own.toml own.orig && cmp pokes.h5 pokes.orig && cmp calibrated.toml calibrated.orig \
  || { echo "a refused calibrate changed a file"; exit 1; }
[ ! -e new.toml ] && [ ! -e same.txt ] || { echo "a refused calibrate wrote"; exit 1; }

# An acquisition that failed at poke 5 is refused, naming the file and the fix.
set +e
"$NLCS" acquire "$SCENE" -o broken.h5 --settle 0 --max-attempts 1 \
  --inject-fault dm-refused@5 > /dev/null 2>&1
"$NLCS" calibrate "$SCENE" broken.h5 -o never.toml > out.txt 2> err.txt
rc=$?
set -e
if [ "$rc" -ne 1 ]; then echo "incomplete pokes: expected exit 1, got $rc"; cat err.txt; exit 1; fi
[ "$(wc -l < err.txt)" -eq 1 ] || { echo "expected one error line:"; cat err.txt; exit 1; }
grep -q "broken.h5" err.txt && grep -q -- "--resume" err.txt || { cat err.txt; exit 1; }
test ! -e never.toml
echo "calibrate CLI: ok"
