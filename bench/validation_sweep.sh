#!/usr/bin/env bash
# Reproduces the retrieval tables of docs/validation.md: the paper's scene
# over 10 turbulence seeds with both algorithms (noiseless), and the residual
# against flux with the scene's photon and read noise.
# usage: bench/validation_sweep.sh [build dir]   (prints markdown)
set -euo pipefail
BUILD=${1:-build}
NLCS=$BUILD/tools/nlcs
SCENE=scenes/paper-sim-f300.toml
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
field() { /usr/bin/python3 -c "import json,sys; d=json.load(open('$1')); print(d['$2'])"; }

echo "| seed | algorithm | residual (waves RMS) | without tip/tilt | iterations | time (s) | stopped |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for seed in ${SEEDS:-1 2 3 4 5 6 7 8 9 10}; do
  for algorithm in lbfgs gs; do
    "$NLCS" run "$SCENE" -o "$WORK/s$seed" --force --noiseless --algorithm "$algorithm" \
      --set turbulence.seed=$seed --json -q > "$WORK/r.json" 2> /dev/null
    printf "| %s | %s | %.4f | %.4f | %s | %.1f | %s |\n" "$seed" "$algorithm" \
      "$(field "$WORK/r.json" residual_rms_waves)" "$(field "$WORK/r.json" residual_rms_waves_no_tilt)" \
      "$(field "$WORK/r.json" iterations)" "$(field "$WORK/r.json" seconds)" \
      "$(field "$WORK/r.json" termination | sed "s/line search stalled at the cost's round-off.*/converged (round-off)/")"
  done
done
echo
echo "| photons per frame | residual (waves RMS) | without tip/tilt |"
echo "| --- | --- | --- |"
for photons in 1e5 1e6 1e7 1e8 1e9; do
  "$NLCS" run "$SCENE" -o "$WORK/f" --force --set source.photons_per_frame=$photons \
    --set turbulence.seed=1 --json -q > "$WORK/r.json" 2> /dev/null
  printf "| %s | %.4f | %.4f |\n" "$photons" "$(field "$WORK/r.json" residual_rms_waves)" \
    "$(field "$WORK/r.json" residual_rms_waves_no_tilt)"
done
