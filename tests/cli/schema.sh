#!/usr/bin/env bash
# Every kind of file nlcs writes against docs/hdf5-schema.md (issue 19,
# item 2): run dataset, retrieval result (with truth, so with a residual),
# poke files (ROIs only and with whole frames, each as a journal and
# compressed), interaction matrices (both spaces, and phase only) and loop
# telemetry, made from small scenes, then walked by tests/cli/schema.py,
# which reads the tables from the page itself: every path documented and
# present, the NeXus default chain, NXdata axes and dimension scales, units.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
DOC=$SRC/docs/hdf5-schema.md
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
walk() { $PY "$SRC/tests/cli/schema.py" "$DOC" "$@" || fail "$1 files do not match $DOC"; }

small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o run.h5 --frames 2 "${small[@]}" -q > /dev/null 2>> warnings.log
"$NLCS" retrieve run.h5 -o result.h5 --algorithm gs --iterations 5 -q > /dev/null 2>> warnings.log
"$NLCS" retrieve run.h5 -o result-lbfgs.h5 --algorithm lbfgs --iterations 5 -q > /dev/null 2>> warnings.log
POKES=$SRC/tests/scenes/imat-small.toml
acquire=(--noiseless --amplitude 25nm --settle 0 -q)
"$NLCS" acquire "$POKES" -o pokes.h5 "${acquire[@]}" > /dev/null 2>> warnings.log
"$NLCS" acquire "$POKES" -o full.h5 "${acquire[@]}" --full-frames > /dev/null 2>> warnings.log
"$NLCS" acquire "$POKES" -o journal.h5 "${acquire[@]}" --no-compress > /dev/null
"$NLCS" acquire "$POKES" -o journal-full.h5 "${acquire[@]}" --no-compress --full-frames > /dev/null
for f in pokes full journal journal-full; do
  want=1
  case $f in journal*) want=0 ;; esac
  $PY -c "import h5py,sys; sys.exit(int(h5py.File('$f.h5','r')['entry'].attrs['compressed'] != $want))" \
    || fail "$f.h5: not the layout asked for"
done
"$NLCS" imat "$POKES" pokes.h5 -o imat.h5 --space both --poke-iterations 10 --modes 20 -q > /dev/null 2>> warnings.log
"$NLCS" imat "$POKES" pokes.h5 -o imat-phase.h5 --space phase --poke-iterations 10 --modes 20 -q > /dev/null 2>> warnings.log
"$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop.h5 --frames 4 -q > /dev/null 2>> warnings.log

walk nlcs.run run.h5
walk nlcs.result result.h5 result-lbfgs.h5
walk nlcs.pokes pokes.h5 full.h5 journal.h5 journal-full.h5
walk nlcs.imat imat.h5 imat-phase.h5
walk nlcs.loop loop.h5

# The walker itself: an undocumented dataset, a missing one, an axis that is
# not attached as a dimension scale and an array without units are caught.
cp result.h5 extra.h5
$PY - <<'PY'
import h5py, numpy as np
with h5py.File("extra.h5", "r+") as f:
    f["entry/phase/extra"] = np.zeros(3)
    f["entry/phase/extra"].attrs["units"] = "m"
    del f["entry/zernike/noll"]
    f["entry/planes/edge_light"].attrs["units"] = ""
    d = f["entry/residual/data"]
    d.dims[1].detach_scale(f["entry/residual/x"])
PY
if $PY "$SRC/tests/cli/schema.py" "$DOC" nlcs.result extra.h5 > extra.log; then
  cat extra.log; fail "the walker passed a damaged file"
fi
for needle in "/entry/phase/extra: not in the schema table" "/entry/zernike/noll: documented" \
              "/entry/planes/edge_light: a numeric dataset without units" \
              "/entry/residual/data: dimension 1 has no dimension scale /entry/residual/x"; do
  grep -qF "$needle" extra.log || { cat extra.log; fail "the walker missed: $needle"; }
done
echo "schema: every kind of file matches docs/hdf5-schema.md"
