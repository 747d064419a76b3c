#!/usr/bin/env bash
# Every nlcs writer onto a full file system (issue 16): a small tmpfs this
# test mounts inside its own folder is filled (fallocate) to leave a little
# room, or none, and each writer is run onto it. Each must exit 1 (no
# signal, no crash in HDF5's exit handler) with exactly one line on stderr
# saying the disk is full, leave a file that existed before byte-identical,
# and leave no temporary file. The poke journal, filled mid-acquisition,
# must stay valid and resumable. The tmpfs is unmounted on every way out.
# Needs root (mount); otherwise the test is skipped (exit 77).
set -uo pipefail
NLCS=$1 SRC=$2 WORK=$3 TO_FITS=$4
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1
MNT=$WORK/full
mkdir -p "$MNT"
if ! mount -t tmpfs -o size=64m,mode=0755 nlcs-enospc "$MNT" 2> mount.err; then
  echo "SKIP: cannot mount a tmpfs here ($(cat mount.err)); run as root to test full disks"
  exit 77
fi
trap 'cd "$WORK"; umount "$MNT" 2> /dev/null || umount -l "$MNT"' EXIT
trap 'exit 1' INT TERM HUP  # through the EXIT trap: unmounted however the test ends
fail() { echo "FAIL: $*"; exit 1; }

# --force where the command has it (another change adds it; older ones replace anyway).
force() { "$NLCS" "$1" --help 2>&1 | grep -q -- "--force" && echo "--force"; }

# Leaves `$1` bytes free on the tmpfs (fallocate: no data is written).
fill() {
  rm -f "$MNT/filler"
  local avail need
  avail=$(df --output=avail -B1 "$MNT" | tail -1)
  need=$((avail - $1))
  [ "$need" -gt 0 ] && fallocate -l "$need" "$MNT/filler"
  return 0
}

# expect_full NAME KEPT... -- COMMAND...: COMMAND must fail cleanly on the
# full disk; each KEPT file (made before the disk was filled) must be unchanged.
expect_full() {
  local name=$1 kept=()
  shift
  while [ "$1" != "--" ]; do kept+=("$1"); shift; done
  shift
  local k
  for k in "${kept[@]}"; do cp "$k" "$WORK/$name.before.$(basename "$k")"; done
  # nlcs --quiet: a stage that finished before the disk filled has its progress line.
  [ "$1" != "$NLCS" ] || set -- "$@" --quiet
  "$@" > "$WORK/$name.out" 2> "$WORK/$name.all"
  local rc=$?
  # nlcs loop announces its interaction matrix on stderr; everything else counts.
  grep -v "^interaction matrix: [0-9]* push-pull pokes \.\.\.$" "$WORK/$name.all" > "$WORK/$name.err"
  [ "$rc" -eq 1 ] || { cat "$WORK/$name.err"; fail "$name: exit $rc on a full disk, expected 1"; }
  [ "$(wc -l < "$WORK/$name.err")" -eq 1 ] || { cat "$WORK/$name.err"; fail "$name: expected one line on stderr"; }
  grep -q "No space left on device" "$WORK/$name.err" || { cat "$WORK/$name.err"; fail "$name: the error does not say the disk is full"; }
  for k in "${kept[@]}"; do
    cmp -s "$k" "$WORK/$name.before.$(basename "$k")" || fail "$name: $k was changed"
  done
  [ -z "$(find "$MNT" -name '*.tmp.*')" ] || { find "$MNT" -name '*.tmp.*'; fail "$name: temporary file left behind"; }
  echo "ok: $name: $(cat "$WORK/$name.err")"
}

# Inputs, made on the ordinary disk.
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 "${small[@]}" > /dev/null || fail "simulate lab.h5"
IMAT=$SRC/tests/scenes/imat-small.toml
"$NLCS" acquire "$IMAT" -o pokes.h5 --noiseless --amplitude 25nm --settle 0 > /dev/null || fail "acquire pokes.h5"
"$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop.h5 --frames 2 > /dev/null || fail "loop"

# On the tmpfs: an old output of every kind the writers below replace.
mkdir -p "$MNT/pictures" "$MNT/run" "$MNT/fits"
for f in simulate.h5 result.h5 imat.h5 loop.h5 calibrated.toml calibrated.report.txt layout.svg \
         optimised.toml pictures/measured.png pictures/residual.png pictures/residual.svg run/run.h5 \
         fits/frame.fits; do
  echo "the old $f, which must survive" > "$MNT/$f"
done
ROOM=16384  # a little room: the HDF5 and PNG writers fail part-way through

fill $ROOM
expect_full simulate "$MNT/simulate.h5" -- \
  "$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o "$MNT/simulate.h5" $(force simulate) "${small[@]}"
# Without --force the disk estimate refuses at once; with it the writer meets the full disk.
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o "$MNT/new.h5" "${small[@]}" 2> estimate.err \
  && fail "simulate-new: the disk estimate let a 15 MB dataset onto a full disk"
grep -q -- "--force" estimate.err || { cat estimate.err; fail "simulate-new: the estimate's refusal does not name --force"; }
[ "$(wc -l < estimate.err)" -eq 1 ] || { cat estimate.err; fail "simulate-new: the refusal is not one line"; }
expect_full simulate-new -- \
  "$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o "$MNT/new.h5" $(force simulate) "${small[@]}"
[ ! -e "$MNT/new.h5" ] || fail "simulate-new: a partial new.h5 was left"

fill $ROOM
expect_full retrieve "$MNT/result.h5" -- \
  "$NLCS" retrieve lab.h5 -o "$MNT/result.h5" $(force retrieve) --algorithm gs --iterations 5
fill $ROOM
expect_full retrieve-pictures "$MNT/pictures/measured.png" "$MNT/pictures/residual.png" -- \
  "$NLCS" retrieve lab.h5 -o result-on-disk.h5 $(force retrieve) --algorithm gs --iterations 5 \
  --png "$MNT/pictures"
fill $ROOM
expect_full run "$MNT/run/run.h5" -- \
  "$NLCS" run "$SRC/scenes/lab-f500.toml" -o "$MNT/run" $(force run) "${small[@]}" --algorithm gs

fill $ROOM
expect_full imat "$MNT/imat.h5" -- \
  "$NLCS" imat "$IMAT" pokes.h5 -o "$MNT/imat.h5" $(force imat) --poke-iterations 5 --modes 30

fill $ROOM
expect_full loop "$MNT/loop.h5" -- \
  "$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o "$MNT/loop.h5" $(force loop) --frames 2
fill $ROOM
expect_full loop-pictures "$MNT/pictures/residual.svg" -- \
  "$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop-on-disk.h5 $(force loop) --frames 2 \
  --png "$MNT/pictures"

# Text outputs are small: no room at all.
fill 0
expect_full calibrate "$MNT/calibrated.toml" "$MNT/calibrated.report.txt" -- \
  "$NLCS" calibrate "$IMAT" pokes.h5 -o "$MNT/calibrated.toml" $(force calibrate) --max-pokes 2 \
  --global-evaluations 4 --local-evaluations 4 --no-rotation --no-registration
fill 0
expect_full design-svg "$MNT/layout.svg" -- \
  "$NLCS" design "$SRC/scenes/paper-sim-f300.toml" --svg "$MNT/layout.svg" $(force design)
fill 0
expect_full design-optimize "$MNT/optimised.toml" -- \
  "$NLCS" design "$SRC/tests/scenes/compact-poor.toml" --optimize -o "$MNT/optimised.toml" $(force design)

fill $ROOM
expect_full fits "$MNT/fits/frame.fits" -- "$TO_FITS" lab.h5 "$MNT/fits"

# The poke journal, full part-way through the acquisition: room for the
# journal's header and a few pokes, measured on the ordinary disk (an
# acquisition stopped by a fault at poke 0 leaves just the header).
"$NLCS" acquire "$IMAT" -o header.h5 --noiseless --amplitude 25nm --settle 0 \
  --inject-fault timeout@0x3 > /dev/null 2>&1 && fail "the injected fault did not stop the acquisition"
"$NLCS" acquire "$IMAT" -o whole-journal.h5 --noiseless --amplitude 25nm --settle 0 --no-compress > /dev/null \
  || fail "acquire whole-journal.h5"
header=$(du -B1 header.h5 | cut -f1)
whole=$(du -B1 whole-journal.h5 | cut -f1)
per_poke=$(((whole - header) / 65))
rm -f "$MNT"/*.h5 "$MNT/filler"
fill $((header + 5 * per_poke / 2 + ROOM))
expect_full acquire -- \
  "$NLCS" acquire "$IMAT" -o "$MNT/journal.h5" $(force acquire) --noiseless --amplitude 25nm --settle 0
grep -q "nlcs acquire --resume finishes it" acquire.err || fail "acquire: the error does not say how to finish"
$PY "$SRC/tests/cli/check_pokes.py" valid "$MNT/journal.h5" --min-completed 1 || fail "acquire: the journal is damaged"
"$NLCS" info "$MNT/journal.h5" > /dev/null || fail "acquire: nlcs info refuses the journal"
rm -f "$MNT/filler"
"$NLCS" acquire "$IMAT" -o "$MNT/journal.h5" --noiseless --amplitude 25nm --settle 0 --resume > /dev/null \
  || fail "acquire --resume after freeing space"
$PY "$SRC/tests/cli/check_pokes.py" same pokes.h5 "$MNT/journal.h5" || fail "the resumed journal differs"
$PY "$SRC/tests/cli/check_pokes.py" valid "$MNT/journal.h5" --complete || fail "the resumed journal is incomplete"

# A complete journal whose compressed copy does not fit: the journal is kept
# as it was, complete and usable, with one warning, and the command succeeds
# (every poke is in); a later --resume with room compresses it.
rm -f "$MNT"/*.h5 "$MNT/filler"
cp whole-journal.h5 "$MNT/journal.h5"
fill $ROOM
"$NLCS" acquire "$IMAT" -o "$MNT/journal.h5" --resume --quiet > compress.out 2> compress.err \
  || { cat compress.err; fail "compressing onto a full disk: exit $?, expected 0"; }
[ "$(wc -l < compress.err)" -eq 1 ] || { cat compress.err; fail "compress: expected one warning line"; }
grep -q "complete, but not compressed (.*No space left on device" compress.err \
  || { cat compress.err; fail "compress: the warning does not say why"; }
cmp -s whole-journal.h5 "$MNT/journal.h5" || fail "compress: the journal was changed"
[ -z "$(find "$MNT" -name '*.tmp.*')" ] || fail "compress: temporary file left behind"
rm -f "$MNT/filler"
"$NLCS" acquire "$IMAT" -o "$MNT/journal.h5" --resume --quiet > /dev/null || fail "compress with room"
$PY "$SRC/tests/cli/check_pokes.py" layout "$MNT/journal.h5" --means || fail "not compressed"
$PY "$SRC/tests/cli/check_pokes.py" same pokes.h5 "$MNT/journal.h5" || fail "the compressed journal differs"
echo "ok: compress: $(cat compress.err)"
echo "enospc CLI ok"
