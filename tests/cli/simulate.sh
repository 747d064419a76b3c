#!/usr/bin/env bash
# CLI end-to-end for `nlcs simulate`: h5py and h5dump read the dataset; the
# stored scene parses back to the same design; same seed, same data; a run
# killed with SIGKILL leaves no file under the final name and an existing
# file untouched, and the next run removes its leftover; no output replaces
# a device, a FIFO, an input or (without --force) an existing file; sizes
# beyond the machine are refused before any work.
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

# SIGKILL mid-run: an existing file is untouched (it is replaced only with
# --force, and only when complete), a new name never appears.
echo "precious results" > keep.h5
for target in keep.h5 new.h5; do
  "$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o "$target" --force --frames 100000 "${small[@]}" \
    > /dev/null 2>&1 &
  pid=$!
  for _ in $(seq 100); do
    ls "$target".tmp.* > /dev/null 2>&1 && break
    sleep 0.1
  done
  sleep 1
  kill -9 "$pid"
  wait "$pid" 2> /dev/null || true
  ls "$target".tmp.* > /dev/null 2>&1 || { echo "no leftover $target.tmp.PID to clean up"; exit 1; }
done
[ "$(cat keep.h5)" = "precious results" ] || { echo "keep.h5 was changed"; exit 1; }
[ ! -e new.h5 ] || { echo "new.h5 exists after SIGKILL"; exit 1; }
# The next run onto that name removes the killed run's leftover and says so.
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o new.h5 "${small[@]}" > /dev/null 2> leftover.txt
grep -q "warning: removed new.h5.tmp.[0-9]*, left by an earlier run that stopped before it finished" \
  leftover.txt || { cat leftover.txt; echo "the leftover was not reported"; exit 1; }
! ls new.h5.tmp.* > /dev/null 2>&1 || { echo "the leftover new.h5.tmp.* is still there"; exit 1; }

# Outputs that would destroy something: one line, exit 1, the thing unchanged.
refused() {  # refused TEXT args... (nlcs must fail at once, with TEXT in one line)
  local text=$1
  shift
  local rc=0
  timeout 120 "$NLCS" "$@" > /dev/null 2> err.txt || rc=$?
  [ "$rc" -eq 1 ] || { echo "nlcs $*: expected exit 1, got $rc"; cat err.txt; exit 1; }
  [ "$(wc -l < err.txt)" -eq 1 ] || { cat err.txt; exit 1; }
  grep -qF -- "$text" err.txt || { echo "expected '$text' in:"; cat err.txt; exit 1; }
}
cp "$SRC/scenes/lab-f500.toml" scene.toml
cp scene.toml scene.orig
refused "scene.toml: is also an input of this command" simulate scene.toml -o scene.toml "${small[@]}"
refused "scene.toml: is also an input of this command" simulate scene.toml -o scene.toml --force "${small[@]}"
cmp scene.toml scene.orig || { echo "simulate -o SCENE replaced the scene"; exit 1; }
ln -f scene.toml hardlink.toml
refused "is also an input of this command" simulate scene.toml -o hardlink.toml --force "${small[@]}"
# An include is an input too.
printf 'include = ["scene.toml"]\nname = "outer"\n' > outer.toml
refused "scene.toml: is also an input of this command (scene.toml)" \
  simulate outer.toml -o scene.toml --force "${small[@]}"
cmp scene.toml scene.orig || { echo "simulate -o INCLUDE replaced the include"; exit 1; }
# Existing output: refused without --force, replaced with it.
refused "b.h5: exists; give --force to replace it" simulate scene.toml -o b.h5 "${small[@]}"
"$NLCS" simulate scene.toml -o b.h5 --force "${small[@]}" > /dev/null
$CHECK b.h5
# A FIFO and (as root) a character device made here like /dev/null (1, 3) stay what they are.
mkfifo pipe.h5
refused "pipe.h5: is a FIFO (named pipe), not a regular file" simulate scene.toml -o pipe.h5 --force "${small[@]}"
[ -p pipe.h5 ] || { echo "the FIFO was replaced"; exit 1; }
if [ "$(id -u)" -eq 0 ]; then
  mknod null.h5 c 1 3
  refused "null.h5: is a character device, not a regular file" simulate scene.toml -o null.h5 --force "${small[@]}"
  [ -c null.h5 ] || { echo "the device node was replaced"; exit 1; }
  rm -f null.h5
fi
rm -f pipe.h5

# Sizes the schema allows but no machine here holds: refused at once, one
# line naming the estimate, the machine, the keys and --force; nothing written.
# (~50 GB by the estimate; skipped on a machine that holds it.)
avail_kb=$(awk '/^MemAvailable:/ {print $2}' /proc/meminfo)
if [ "$avail_kb" -lt 45000000 ]; then
refused "the simulation needs about" simulate scene.toml -o huge.h5 --set simulation.pupil_samples=4096 \
  --set simulation.pixel_oversample=8 --set 'detector.size=[32768, 32768]' --set detector.roi_margin=10
grep -qF "of memory (simulation.pupil_samples = 4096, simulation.pixel_oversample = 8, ROIs of up to" err.txt
grep -qF "detector.size = [32768, 32768]), this machine has" err.txt
grep -qF "give --force to run it anyway" err.txt
[ ! -e huge.h5 ] || { echo "a refused simulation wrote huge.h5"; exit 1; }
fi
# A million frames of the 2448 x 2048 detector: ~10 TB of run file.
refused "the simulation writes about" simulate scene.toml -o long.h5 --frames 1000000 "${small[@]}"
grep -qF -- "(--frames 1000000, detector.size = [2448, 2048], simulation.pupil_samples = 96), the file system of long.h5 has" err.txt
[ ! -e long.h5 ] || { echo "a refused simulation wrote long.h5"; exit 1; }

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
