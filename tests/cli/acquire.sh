#!/usr/bin/env bash
# CLI end-to-end for `nlcs acquire` (issue 6, item 4): injected faults are
# retried or reported with the poke index; a SIGKILL mid-acquisition leaves a
# file h5py opens with every completed poke; --resume completes it to exactly
# an uninterrupted run; replay from the HDF5 file and from a FITS folder
# reproduces the poke set; an existing file is replaced only with --force and
# never when it is an input; two processes never write one journal; a
# manifest whose poke file cannot fit the disk is refused before it is made.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
CHECK="$PY $SRC/tests/cli/check_pokes.py"
SCENE=$SRC/tests/scenes/acquire-small.toml
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }

"$NLCS" acquire --help | grep -q "usage: nlcs acquire SCENE.toml -o POKES.h5"
"$NLCS" --help | grep -q "acquire"

# The reference: an uninterrupted run (65 pokes of a 32-actuator DM, 2 frames each).
"$NLCS" acquire "$SCENE" -o clean.h5 --frames 2 --settle 0 > clean.log
grep -q "wrote clean.h5: 65 pokes (pushpull, 50 nm, 2 frame(s) each)" clean.log
$CHECK valid clean.h5 --complete
h5dump -H clean.h5 > /dev/null
# Schema 2: the ROIs' integer sums (12-bit, 2 frames: uint16), one chunk per
# poke, compressed once complete (allocated at creation and unfiltered with
# --no-compress: the journal's layout, the same bits); whole frames only with
# --full-frames (the same ROIs, bit for bit: without it the camera reads only
# the ROIs, with it whole frames); a noiseless camera's expected ADU as
# float32 means.
grep -q "; compressed .* -> .* in " clean.log || { cat clean.log; fail "no compression reported"; }
$CHECK layout clean.h5
"$NLCS" acquire "$SCENE" -o journal.h5 --frames 2 --settle 0 --no-compress > journal.log
$CHECK layout journal.h5 --journal
$CHECK same clean.h5 journal.h5
# A resume of a complete journal compresses it, and only that.
"$NLCS" acquire "$SCENE" -o journal.h5 --resume > journal.log
grep -q "all acquired before; compressed" journal.log || { cat journal.log; fail "resume did not compress"; }
$CHECK layout journal.h5
$CHECK same clean.h5 journal.h5
"$NLCS" acquire "$SCENE" -o full.h5 --frames 2 --settle 0 --full-frames > /dev/null
$CHECK layout full.h5 --full-frames
$CHECK same clean.h5 full.h5
"$NLCS" acquire "$SCENE" -o expected.h5 --settle 0 --noiseless > /dev/null
$CHECK layout expected.h5 --means

# An existing file without --resume is refused and left as it was.
echo "precious results" > keep.h5
if "$NLCS" acquire "$SCENE" -o keep.h5 2> err.txt; then fail "an existing file was overwritten"; fi
one_line err.txt
grep -q "keep.h5: already exists" err.txt
[ "$(cat keep.h5)" = "precious results" ] || fail "keep.h5 was changed"
if "$NLCS" acquire "$SCENE" -o clean.h5 2> err.txt; then fail "a complete poke file was overwritten"; fi
$CHECK same clean.h5 clean.h5
# --force replaces it (with a complete new journal), --resume and --force exclude each other.
"$NLCS" acquire "$SCENE" -o keep.h5 --force --frames 2 --settle 0 > /dev/null
$CHECK same clean.h5 keep.h5
set +e
"$NLCS" acquire "$SCENE" -o keep.h5 --force --resume 2> err.txt; code=$?
set -e
[ "$code" -eq 2 ] || fail "--force --resume: exit $code, expected 2"
one_line err.txt
# A recording is an input: never the journal, --force or not.
cp clean.h5 recording.h5
if "$NLCS" acquire "$SCENE" -o recording.h5 --replay recording.h5 --force 2> err.txt; then
  fail "the replayed recording was overwritten"
fi
one_line err.txt
grep -q "recording.h5: is also an input of this command" err.txt || { cat err.txt; fail "replay onto itself"; }
$CHECK same clean.h5 recording.h5

# Faults retried: the data are those of the clean run, the faults recorded.
"$NLCS" acquire "$SCENE" -o retried.h5 --frames 2 --settle 0 --inject-fault timeout@3 \
  --inject-fault dropped@4 --inject-fault corrupted@6x2 --inject-fault dm-refused@9 \
  --inject-fault stuck-actuator@11 > retried.log
grep -q "6 fault(s) retried" retried.log
$CHECK same clean.h5 retried.h5
$CHECK faults retried.h5 6 timeout dropped corrupted dm-refused stuck-actuator

# A fault beyond the retries: one line naming the poke, exit 1, earlier pokes kept;
# --resume then finishes the plan to exactly the clean run.
if "$NLCS" acquire "$SCENE" -o fatal.h5 --frames 2 --settle 0 --inject-fault timeout@5x3 \
  2> err.txt > /dev/null; then fail "a persistent timeout was not reported"; fi
one_line err.txt
grep -q "poke 5 of 65 failed 3 time(s), last: timeout" err.txt
grep -q "rerun with --resume" err.txt
[ "$($PY $SRC/tests/cli/check_pokes.py valid fatal.h5 && $PY -c "import h5py; print(h5py.File('fatal.h5')['entry'].attrs['completed'])")" = 5 ]
$CHECK prefix fatal.h5 clean.h5
"$NLCS" acquire "$SCENE" -o fatal.h5 --resume > resume.log
grep -q "resumed after poke 4" resume.log
$CHECK same clean.h5 fatal.h5

# A viewer holding the file open (HDF5 locks it) makes the writer wait, not fail.
"$NLCS" acquire "$SCENE" -o held.h5 --frames 2 --settle 0 --inject-fault timeout@5x3 > /dev/null 2>&1 || true
$PY -c "import h5py, time; f = h5py.File('held.h5', 'r'); time.sleep(1.5)" &
viewer=$!
sleep 0.5
"$NLCS" acquire "$SCENE" -o held.h5 --resume > /dev/null
wait "$viewer"
$CHECK same clean.h5 held.h5

# SIGKILL mid-acquisition (50 ms settle: 65 pokes take > 3 s), a few times over.
for attempt in 1 2 3; do
  rm -f killed.h5
  "$NLCS" acquire "$SCENE" -o killed.h5 --frames 2 --settle 50ms > /dev/null 2>&1 &
  pid=$!
  for _ in $(seq 100); do [ -e killed.h5 ] && break; sleep 0.05; done
  sleep 0.$((3 + 2 * attempt))
  kill -9 "$pid"
  wait "$pid" 2> /dev/null || true
  [ -e killed.h5 ] || fail "no poke file after SIGKILL"
  $CHECK valid killed.h5 --min-completed 1
  $CHECK prefix killed.h5 clean.h5
  "$NLCS" acquire "$SCENE" -o killed.h5 --resume --settle 0 > /dev/null
  $CHECK valid killed.h5 --complete
  $CHECK same clean.h5 killed.h5
done
if "$NLCS" acquire "$SCENE" -o killed.h5 --resume 2> err.txt; then fail "resuming a complete file succeeded"; fi
one_line err.txt
grep -q "already complete" err.txt

# Two resumes of one journal: the second is refused in one line while the
# first holds the journal's lock, and the first finishes it as usual.
"$NLCS" acquire "$SCENE" -o twice.h5 --frames 2 --settle 0 --inject-fault timeout@2x3 > /dev/null 2>&1 || true
"$NLCS" acquire "$SCENE" -o twice.h5 --resume --settle 100ms > first.log 2> first.err &
first=$!
inode=$(stat -c %i twice.h5)
for _ in $(seq 200); do grep -q "OFDLCK.*:$inode " /proc/locks && break; sleep 0.05; done
grep -q "OFDLCK.*:$inode " /proc/locks || fail "the first resume never locked twice.h5"
if "$NLCS" acquire "$SCENE" -o twice.h5 --resume --settle 0 2> err.txt > /dev/null; then
  fail "a second resume ran beside the first"
fi
one_line err.txt
grep -q "twice.h5: poke file is in use by another nlcs process; wait for it to finish or stop it" err.txt \
  || { cat err.txt; fail "second resume message"; }
wait "$first" || { cat first.err; fail "the first resume failed"; }
grep -q "resumed after poke 1" first.log || { cat first.log; fail "the first resume did not finish"; }
$CHECK same clean.h5 twice.h5

# Resuming with another plan or seed is refused.
"$NLCS" acquire "$SCENE" -o short.h5 --settle 0 --inject-fault timeout@2x3 > /dev/null 2>&1 || true
if "$NLCS" acquire "$SCENE" -o short.h5 --resume --amplitude 60nm 2> err.txt; then fail "resume with another amplitude"; fi
one_line err.txt
grep -q "planned DM commands differ" err.txt
if "$NLCS" acquire "$SCENE" -o short.h5 --resume --set simulation.noise_seed=9 2> err.txt; then
  fail "resume with another seed"
fi
grep -q "resume with the same seed" err.txt
if "$NLCS" acquire "$SCENE" -o short.h5 --resume --noiseless 2> err.txt; then fail "resume without noise"; fi
grep -q "resume with the same back end" err.txt
if "$NLCS" acquire "$SCENE" -o short.h5 --resume --set detector.read_noise=5 2> err.txt; then
  fail "resume with another scene"
fi
one_line err.txt
grep -q "was acquired with another scene" err.txt

# Replay: from the HDF5 poke file, and from a lab's FITS folder.
"$NLCS" acquire "$SCENE" -o replay-h5.h5 --replay clean.h5 > /dev/null
$CHECK same clean.h5 replay-h5.h5
$CHECK fits clean.h5 lab-fits
"$NLCS" acquire "$SCENE" -o replay-fits.h5 --replay lab-fits > /dev/null
$CHECK same clean.h5 replay-fits.h5
# A broken folder: one line naming the file, exit 1.
rm lab-fits/poke0007.fits
if "$NLCS" acquire "$SCENE" -o bad-fits.h5 --replay lab-fits 2> err.txt; then fail "a missing FITS file was accepted"; fi
one_line err.txt
grep -q "lab-fits/poke0007.fits: listed in lab-fits/manifest.csv but missing" err.txt
sed -i 's/^poke0003.fits,[^,]*,/poke0003.fits,oops,/' lab-fits/manifest.csv
if "$NLCS" acquire "$SCENE" -o bad-fits.h5 --replay lab-fits 2> err.txt; then fail "a bad manifest was accepted"; fi
one_line err.txt
grep -q "lab-fits/manifest.csv:.*: column a0: 'oops' is not a finite number" err.txt

# A manifest of 100 001 pokes on a 8192 x 8192 detector, whole frames kept,
# may take a ~27 TB poke file: refused before it is made, in one line.
mkdir -p big-fits
cp lab-fits/poke0000.fits big-fits/frame.fits
$PY - <<'PYEOF'
zeros = ",".join(["0"] * 32)
with open("big-fits/manifest.csv", "w") as m:
    m.write("# amplitude_m = 5e-8\nfile," + ",".join(f"a{k}" for k in range(32)) + "\n")
    m.write(f"frame.fits,{zeros}\n" * 100001)
PYEOF
if timeout 60 "$NLCS" acquire "$SCENE" -o huge.h5 --replay big-fits --full-frames --set 'detector.size=[8192, 8192]' \
  2> err.txt > /dev/null; then fail "a 27 TB poke file was started"; fi
one_line err.txt
grep -q "the poke file writes about .* TB (100001 pokes, detector.size = \[8192, 8192\]), the file system of huge.h5 has .* free" err.txt \
  || { cat err.txt; fail "huge manifest message"; }
[ ! -e huge.h5 ] && ! ls huge.h5.tmp.* > /dev/null 2>&1 || fail "a refused acquisition left a file"

# Bad command lines: one line, exit 2.
for bad in "--inject-fault fire@3" "--amplitude 5um" "--pattern zigzag" "--frames 0" "--amplitude 50parsecs"; do
  # shellcheck disable=SC2086
  if "$NLCS" acquire "$SCENE" -o bad.h5 $bad 2> err.txt; then fail "accepted: $bad"; fi
  one_line err.txt
  [ ! -e bad.h5 ] || fail "$bad left bad.h5"
done
if "$NLCS" acquire "$SCENE" -o absent.h5 --resume 2> err.txt; then fail "resumed a missing file"; fi
grep -q "absent.h5: does not exist, nothing to resume" err.txt
echo "acquire CLI ok"
