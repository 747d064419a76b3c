#!/usr/bin/env bash
# CLI: the same inputs and seeds give the same numbers (issue 16, item 7).
# Every command below runs twice, in folders a/ and b/ with the same relative
# paths (so even the recorded command lines agree), and each pair of outputs
# must hold the same bytes in every dataset and attribute except the
# time-dependent ones docs/hdf5-schema.md lists (tests/cli/same_numbers.py):
# simulate (turbulence, DM, detector noise), retrieve (L-BFGS and GS, double
# and float), acquire and imat, calibrate (its calibrated scene), loop (the
# retrieval sensor and --realtime).
# The two runs fill fresh heap memory with different bytes (glibc's
# MALLOC_PERTURB_), so a result that read memory never written would differ.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
SAME=$SRC/tests/cli/same_numbers.py
SCENES=$SRC/tests/scenes
rm -rf "$WORK" && mkdir -p "$WORK/a" "$WORK/b" && cd "$WORK"
# A fresh FFT wisdom store: run a times every timed plan and stores it, run b
# rebuilds the same plans from it (optics/fft.h), as a first and a later run do.
export NLCS_FFTW_WISDOM=$WORK/wisdom
fail() { echo "FAIL: $*"; exit 1; }

# A text output without its time stamps: calibrate's "Calibrated by nlcs ... at
# TIME" line and its report's ", 5.2 s" (docs/hdf5-schema.md, Reproducibility).
without_times() { sed -E -e '/Calibrated by nlcs .* at [0-9T:-]+Z$/d' -e 's/, [0-9.]+ s$//' "$1"; }

twice() {  # twice OUTPUT nlcs-arguments...: runs them in a/ and b/, then compares a/OUTPUT and b/OUTPUT
  # (HDF5 with same_numbers.py, text without its time stamps)
  local output=$1
  shift
  local run perturb
  for run in a b; do
    perturb=$([ "$run" = a ] && echo 85 || echo 170)
    (cd "$run" && MALLOC_PERTURB_=$perturb "$NLCS" "$@" > "$output.log" 2>&1) \
      || { cat "$run/$output.log"; fail "nlcs $* (in $run/)"; }
  done
  if [[ $output == *.h5 ]]; then
    $PY "$SAME" "a/$output" "b/$output" || fail "nlcs $*: the two runs differ"
  else
    diff <(without_times "a/$output") <(without_times "b/$output") \
      || fail "nlcs $*: the two runs wrote different $output"
  fi
}

# Turbulence screens (FFT), the DM fit, the Collins operators and Poisson + read noise.
twice run.h5 simulate "$SCENES/loop-small.toml" -o run.h5 --frames 2
for algorithm in lbfgs gs; do
  for precision in double float; do
    twice "$algorithm-$precision.h5" retrieve run.h5 -o "$algorithm-$precision.h5" --frame 1 \
      --algorithm "$algorithm" --precision "$precision" --iterations 30
  done
done
twice pokes.h5 acquire "$SCENES/imat-small.toml" -o pokes.h5 --noiseless --amplitude 25nm --settle 0
twice imat.h5 imat "$SCENES/imat-small.toml" pokes.h5 -o imat.h5 --poke-iterations 20 --modes 30
twice calib-pokes.h5 acquire "$SCENES/calib-small.toml" -o calib-pokes.h5 --frames 1 --amplitude 100nm \
  --settle 0 --set 'lens.focal_length="492 mm"'
twice calibrated.toml calibrate "$SCENES/calib-small.toml" calib-pokes.h5 -o calibrated.toml --max-pokes 2 \
  --global-evaluations 30 --local-evaluations 60
diff <(without_times a/calibrated.report.txt) <(without_times b/calibrated.report.txt) \
  || fail "nlcs calibrate: the two runs wrote different reports"
twice loop.h5 loop "$SCENES/loop-small.toml" -o loop.h5 --frames 4 --gain 0.5
twice loop-realtime.h5 loop "$SCENES/loop-small.toml" -o loop-realtime.h5 --frames 4 --gain 0.5 --realtime

# The comparison can fail: float and double GS differ by round-off, and say so.
if $PY "$SAME" a/gs-double.h5 a/gs-float.h5 > mismatch.txt; then
  fail "same_numbers.py found no difference between double and float GS"
fi
grep -q "/entry/phase/wrapped: data differ" mismatch.txt || { cat mismatch.txt; fail "no phase difference reported"; }
# The retrievals' timed plans went through the store.
for wisdom in measure.fftw measure.fftwf patient.fftwf; do
  [ -s "wisdom/$wisdom" ] || fail "no wisdom/$wisdom: the timed plans bypassed the store"
done
echo "determinism ok: simulate, retrieve x4, acquire x2, imat, calibrate, loop x2 each gave the same bytes twice"
