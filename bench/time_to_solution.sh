#!/usr/bin/env bash
# Time to solution of `nlcs retrieve` (issue 21, items 1-2): the whole
# command's wall time, median of REPEATS runs, on the paper's scene (default
# noise and noiseless), the lab scene and a 20-iteration GS, each beside its
# baseline run in the same script: the L-BFGS stages run out (no convergence
# rule: retrieval.stage_tolerance = retrieval.final_stage_tolerance = 0, the
# default before issue 21), and for the GS the process floor (`nlcs --version`,
# loading the program and its libraries). The FFT wisdom store is the
# user's (warm after the first run). Prints markdown (docs/performance.md).
# usage: bench/time_to_solution.sh [BUILD_DIR] [REPEATS=3]
set -euo pipefail
BUILD=${1:-build}
REPEATS=${2:-3}
NLCS=$(realpath "$BUILD/tools/nlcs")
SRC=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o paper.h5 -q
"$NLCS" simulate "$SRC/scenes/paper-sim-f300.toml" -o paper-noiseless.h5 --noiseless -q
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 -q
run_out=(--set retrieval.stage_tolerance=0 --set retrieval.final_stage_tolerance=0)

# median wall seconds of REPEATS runs of "$@"; the last run's --json in last.json
median() {
  local times=()
  for _ in $(seq "$REPEATS"); do
    local t0 t1
    t0=$(date +%s.%N)
    "$@" > last.json 2> /dev/null
    t1=$(date +%s.%N)
    times+=("$(awk "BEGIN {print $t1 - $t0}")")
  done
  printf "%s\n" "${times[@]}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'
}
field() { /usr/bin/python3 -c "import json; d=json.load(open('last.json')); print(d['$1'])"; }

echo "| case | command | wall (s) | solving (s) | evaluations | residual (waves RMS) | baseline | baseline wall (s) | its evaluations, residual | ratio |"
echo "| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | --- | ---: |"
row() {  # name, file, extra args...
  local name=$1 file=$2
  shift 2
  local t e r s tb eb rb
  t=$(median "$NLCS" retrieve "$file" -o out.h5 --force --json "$@")
  e=$(field iterations) r=$(field residual_rms_waves) s=$(field seconds)
  tb=$(median "$NLCS" retrieve "$file" -o out.h5 --force --json "$@" "${run_out[@]}")
  eb=$(field iterations) rb=$(field residual_rms_waves)
  printf "| %s | \`nlcs retrieve RUN.h5%s\` | %.2f | %.3f | %s | %.4f | stages run out | %.2f | %s, %.4f | %.1fx |\n" \
    "$name" "${*:+ $*}" "$t" "$s" "$e" "$r" "$tb" "$eb" "$rb" "$(awk "BEGIN {print $tb / $t}")"
}
row "paper's scene, default noise" paper.h5
row "paper's scene, noiseless" paper-noiseless.h5
row "lab scene, one noisy frame" lab.h5
t=$(median "$NLCS" retrieve paper.h5 -o out.h5 --force --json --algorithm gs --iterations 20)
s=$(field seconds) r=$(field residual_rms_waves)
tv=$(median "$NLCS" --version)
printf "| paper's scene, 20 GS iterations | \`nlcs retrieve RUN.h5 --algorithm gs --iterations 20\` | %.2f | %.3f | 20 | %.4f | \`nlcs --version\` (process floor) | %.3f | - | %.1fx the floor |\n" \
  "$t" "$s" "$r" "$tv" "$(awk "BEGIN {print $t / $tv}")"
