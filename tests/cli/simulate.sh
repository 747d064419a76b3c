#!/usr/bin/env bash
# CLI end-to-end for `nlcs simulate`: h5py and h5dump read the dataset; the
# stored scene parses back to the same design; same seed, same data; a run
# killed with SIGKILL leaves no file under the final name and an existing
# file untouched.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
CHECK="$PY $SRC/tests/cli/check_dataset.py"
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
# Coarse sampling keeps the test quick; the physics tests use the full sampling.
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1)

"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 --frames 2 "${small[@]}" > lab.log
grep -q "DM fit residual" lab.log
h5dump -H lab.h5 > /dev/null
$CHECK lab.h5 --scene-out lab-scene.toml
"$NLCS" design lab-scene.toml --json > stored.json
"$NLCS" design "$SRC/scenes/lab-f500.toml" "${small[@]}" --json > original.json
cmp stored.json original.json

"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o a.h5 --frames 3 "${small[@]}" > /dev/null
"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o b.h5 --frames 3 "${small[@]}" > /dev/null
"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o c.h5 --frames 3 "${small[@]}" \
  --set turbulence.seed=2 > /dev/null
$CHECK a.h5 --same b.h5 --differ c.h5
"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o quiet.h5 --noiseless "${small[@]}" > /dev/null
$CHECK quiet.h5

# SIGKILL mid-run: an existing file is untouched, a new name never appears.
echo "precious results" > keep.h5
for target in keep.h5 new.h5; do
  "$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o "$target" --frames 100000 "${small[@]}" \
    > /dev/null 2>&1 &
  pid=$!
  for _ in $(seq 100); do
    ls "$target".tmp.* > /dev/null 2>&1 && break
    sleep 0.1
  done
  sleep 1
  kill -9 "$pid"
  wait "$pid" 2> /dev/null || true
  rm -f "$target".tmp.*
done
[ "$(cat keep.h5)" = "precious results" ] || { echo "keep.h5 was changed"; exit 1; }
[ ! -e new.h5 ] || { echo "new.h5 exists after SIGKILL"; exit 1; }

# Derived ROIs off the chip: one line at detector.size, exit 1, no dataset.
if "$NLCS" simulate "$SRC/tests/scenes/bad/derived-rois-off-chip.toml" -o offchip.h5 2> err.txt; then
  echo "a scene whose ROIs leave the chip was simulated"; exit 1
fi
grep -q "derived-rois-off-chip.toml:5:8: channel 1 ROI .* leaves the 600x400 detector; give the channels room" err.txt
[ "$(wc -l < err.txt)" -eq 1 ]
[ ! -e offchip.h5 ] || { echo "offchip.h5 was written"; exit 1; }

# nlcs info reads the dataset; a damaged one is refused with the HDF5 path.
"$NLCS" info lab.h5 | grep -q "scene lab-f500, 2 frame(s)"
cp lab.h5 damaged.h5
$PY -c "import h5py; f = h5py.File('damaged.h5', 'r+'); del f['entry/channels/z250/data'].attrs['pitch_m']"
if "$NLCS" info damaged.h5 2> err.txt; then echo "a damaged dataset was accepted"; exit 1; fi
grep -q "damaged.h5:/entry/channels/z250/data: attribute pitch_m is missing" err.txt
[ "$(wc -l < err.txt)" -eq 1 ]
cp lab.h5 wrong-version.h5
$PY -c "import h5py; f = h5py.File('wrong-version.h5', 'r+'); f.attrs['nlcs_schema_version'] = 99"
if "$NLCS" info wrong-version.h5 2> err.txt; then echo "a wrong schema version was accepted"; exit 1; fi
grep -q "schema version 99, this nlcs reads version 1" err.txt
if "$NLCS" info lab.log 2> err.txt; then echo "a text file was accepted"; exit 1; fi
grep -q "lab.log: not an HDF5 file" err.txt

# Bad input: one line, non-zero, nothing written.
if "$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o /nonexistent/x.h5 "${small[@]}" 2> err.txt; then
  echo "writing into a missing folder succeeded"; exit 1
fi
[ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
grep -q "/nonexistent/x.h5" err.txt
echo "simulate CLI ok"
