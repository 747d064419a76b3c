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
grid=(--set retrieval.grid=128 --set retrieval.pitch=32um)
# Stages long enough for intermediate lines: run out to their evaluation limit
# (no convergence rule, which ends them after tens of evaluations).
long=(--set retrieval.grid=256 --set retrieval.pitch=32um --set retrieval.stage_tolerance=0
      --set retrieval.final_stage_tolerance=0)
scene="$SRC/scenes/paper-sim-f300.toml"

# Off a terminal, a line at most every 0.3 s (the default is 5 s; the test
# shortens it to stay quick) and one as each stage ends.
NLCS_PROGRESS_INTERVAL=0.3 "$NLCS" simulate "$scene" -o sim.h5 --frames 2 "${small[@]}" > /dev/null 2> simulate.txt
grep -q "^simulate: frames 2/2, done in " simulate.txt || { cat simulate.txt; echo "no final simulate line"; exit 1; }
# The retrieval: four L-BFGS stages of up to 300 evaluations on 256^2, 0.5-1.5 s each on an idle 2-core machine.
NLCS_PROGRESS_INTERVAL=0.3 "$NLCS" retrieve sim.h5 -o lbfgs.h5 --iterations 300 "${long[@]}" > /dev/null 2> plain.txt
$PY - simulate.txt plain.txt <<'PYEOF'
import re, sys
line = re.compile(r"^(simulate: frames|retrieve: lbfgs stage \d/4) (\d+)/(\d+)(?:, [a-z ]+[0-9.e+-]+)?, "
                  r"(?:([\d.]+) s elapsed, (?:about [\d.]+ s left|less than 1 s left|time left not known yet)"
                  r"|done in ([\d.]+) s)$")
for name in sys.argv[1:]:
    text = open(name).read()
    assert "\r" not in text, name + ": a carriage return off a terminal"
    stages = {}
    for l in text.splitlines():
        if l.startswith("warning: "):
            continue
        m = line.match(l)
        assert m, "%s: unexpected stderr line: %r" % (name, l)
        stages.setdefault(m.group(1), []).append(m)
    assert stages, name + ": no progress line off a terminal"
    for stage, ms in stages.items():
        # Exactly one final line per stage, the last.
        assert [m.group(5) is not None for m in ms] == [False] * (len(ms) - 1) + [True], (stage, ms)
        took = float(ms[-1].group(5))
        elapsed = [float(m.group(4)) for m in ms[:-1]]
        # Throttled: intermediate lines 0.3 s apart (elapsed is printed to 0.1 s),
        # so no more of them than the stage's length allows.
        assert all(b - a >= 0.3 - 0.1 - 1e-9 for a, b in zip(elapsed, elapsed[1:])), (stage, elapsed)
        assert len(elapsed) <= took / 0.3 + 1e-9, (stage, elapsed, took)
        evaluations = int(ms[-1].group(2))
        assert len(ms) < evaluations or evaluations <= 2, "a line per unit: not throttled"
    if name == "plain.txt":
        assert sorted(stages) == ["retrieve: lbfgs stage %d/4" % k for k in range(1, 5)], sorted(stages)
        assert any(len(ms) > 1 for ms in stages.values()), "no intermediate line in ~1 s stages"
PYEOF

# GS: its iterations and cost.
"$NLCS" retrieve sim.h5 -o gs.h5 --algorithm gs --iterations 30 "${grid[@]}" > /dev/null 2> gs.txt
grep -q "^retrieve: gs [0-9]*/30, cost [0-9.e+-]*, done in " gs.txt || { cat gs.txt; echo "no GS line"; exit 1; }

# --quiet / -q: no progress (a warning, which this grid gives, still prints).
"$NLCS" simulate "$scene" -o quiet.h5 --quiet "${small[@]}" > /dev/null 2> quiet.txt
[ ! -s quiet.txt ] || { cat quiet.txt; echo "--quiet printed progress"; exit 1; }
"$NLCS" retrieve sim.h5 -o gs-quiet.h5 --algorithm gs --iterations 30 "${grid[@]}" -q > /dev/null 2> gs-quiet.txt
if grep -v "^warning: " gs-quiet.txt; then echo "-q printed progress"; exit 1; fi
grep -q "^warning: channel" gs-quiet.txt || { cat gs.txt; echo "-q silenced a warning"; exit 1; }
"$NLCS" simulate --help | grep -q -- "--quiet"

# On a terminal: the live bar, redrawn in place ("\r"), each stage ended by a newline.
if command -v script > /dev/null; then
  script -qec "'$NLCS' retrieve sim.h5 -o tty.h5 --force --iterations 300 ${grid[*]} > /dev/null" /dev/null \
    < /dev/null > tty.txt
  $PY <<'PYEOF'
text = open("tty.txt", "rb").read().decode()
for k in range(1, 5):
    stage = "\rretrieve: lbfgs stage %d/4 " % k
    assert text.count(stage) >= 2, "stage %d: no redrawn bar on a terminal: %r" % (k, text[:300])
assert "done in" in text and "elapsed" in text, text[-300:]
# Redrawn in place: a line per stage (and the warning), not one per update.
assert text.count("\n") <= 6, text.count("\n")
PYEOF
  script -qec "'$NLCS' retrieve sim.h5 -o tty-quiet.h5 --quiet --iterations 30 ${grid[*]} > /dev/null" /dev/null \
    < /dev/null > tty-quiet.txt
  if grep -q "retrieve: " tty-quiet.txt; then cat tty-quiet.txt; echo "--quiet drew the bar"; exit 1; fi
else
  echo "util-linux script not found: the terminal half of this test did not run"
fi
echo ok
