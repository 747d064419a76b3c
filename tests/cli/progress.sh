#!/usr/bin/env bash
# CLI end-to-end for the progress display (tools/progress.h): off a terminal
# (stderr to a file) plain lines, no more than one per NLCS_PROGRESS_INTERVAL
# plus one at the end of each stage, for simulate and for the retrieval's
# stages; --quiet prints none; under a pseudo-terminal (util-linux `script`)
# the bar is redrawn in place with carriage returns.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1)
scene="$SRC/scenes/paper-sim-f300.toml"
frames=40

# Off a terminal, a line at most every 0.3 s (the default is 5 s; the test
# shortens it to stay quick): fewer lines than frames, each well apart.
start=$(date +%s.%N)
NLCS_PROGRESS_INTERVAL=0.3 "$NLCS" simulate "$scene" -o sim.h5 --frames $frames "${small[@]}" > /dev/null 2> plain.txt
end=$(date +%s.%N)
$PY - "$start" "$end" $frames <<'PYEOF'
import re, sys
start, end, frames = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
text = open("plain.txt").read()
assert "\r" not in text, "a carriage return off a terminal"
lines = text.splitlines()
assert lines, "no progress line off a terminal"
pattern = re.compile(r"^simulate: frames (\d+)/%d, (?:([\d.]+) s elapsed, (?:about .* left|less than 1 s left|"
                     r"time left not known yet)|done in .*)$" % frames)
for line in lines:
    assert pattern.match(line), "unexpected stderr line: %r" % line
assert lines[-1].startswith("simulate: frames %d/%d, done in " % (frames, frames)), lines[-1]
assert sum("done in" in l for l in lines) == 1, "one final line per stage"
# Throttled: no more lines than the run's length allows (one per 0.3 s and
# the final one), and fewer than one per frame.
wall = end - start
assert len(lines) <= wall / 0.3 + 1, (len(lines), wall)
assert len(lines) < frames, "one line per frame: not throttled"
# Consecutive intermediate lines at least 0.3 s apart (elapsed is shown to 0.1 s).
elapsed = [float(pattern.match(l).group(2)) for l in lines[:-1]]
for a, b in zip(elapsed, elapsed[1:]):
    assert b - a >= 0.3 - 0.1 + 1e-9, elapsed
PYEOF

# --quiet: nothing on stderr (this run has no warning to give).
"$NLCS" simulate "$scene" -o quiet.h5 --frames 3 --quiet "${small[@]}" > /dev/null 2> quiet.txt
[ ! -s quiet.txt ] || { cat quiet.txt; echo "--quiet printed progress"; exit 1; }
"$NLCS" simulate --help | grep -q -- "--quiet"

# The retrieval's stages, each ending with its line: L-BFGS per band, then GS.
"$NLCS" retrieve sim.h5 -o lbfgs.h5 --iterations 20 --set retrieval.grid=128 > /dev/null 2> retrieve.txt
for stage in 1 2 3 4; do
  grep -q "^retrieve: lbfgs stage $stage/4 [0-9]*/20, best cost [0-9.e+-]*, done in " retrieve.txt \
    || { cat retrieve.txt; echo "no final line for L-BFGS stage $stage"; exit 1; }
done
"$NLCS" retrieve sim.h5 -o gs.h5 --algorithm gs --iterations 30 --set retrieval.grid=128 > /dev/null 2> gs.txt
grep -q "^retrieve: gs [0-9]*/30, cost [0-9.e+-]*, done in " gs.txt || { cat gs.txt; echo "no GS line"; exit 1; }
"$NLCS" retrieve sim.h5 -o gs-quiet.h5 --algorithm gs --iterations 30 --set retrieval.grid=128 -q \
  > /dev/null 2> gs-quiet.txt
[ ! -s gs-quiet.txt ] || { cat gs-quiet.txt; echo "-q printed progress"; exit 1; }

# On a terminal: the live bar, redrawn in place ("\r"), its stage ended by a newline.
if command -v script > /dev/null; then
  script -qec "'$NLCS' simulate '$scene' -o tty.h5 --frames $frames ${small[*]} > /dev/null" /dev/null \
    < /dev/null > tty.txt
  $PY - $frames <<'PYEOF'
import sys
frames = int(sys.argv[1])
text = open("tty.txt", "rb").read().decode()
bars = text.count("\rsimulate: frames [")
assert bars >= 2, "no redrawn bar on a terminal: %r" % text[:300]
assert ("] %d/%d  done in " % (frames, frames)) in text, text[-300:]
# Redrawn, not one line per update: the bar's drawings share one line.
assert text.count("\n") <= 2, text.count("\n")
PYEOF
  script -qec "'$NLCS' simulate '$scene' -o tty-quiet.h5 --frames 3 --quiet ${small[*]} > /dev/null" /dev/null \
    < /dev/null > tty-quiet.txt
  if grep -q "simulate: frames" tty-quiet.txt; then cat tty-quiet.txt; echo "--quiet drew the bar"; exit 1; fi
else
  echo "util-linux script not found: the terminal half of this test did not run"
fi
echo ok
