#!/usr/bin/env bash
# `nlcs sweep` wall time on 1 and on 2 MPI ranks (issue 20, item 5): a study of
# 8 points of the small closed-loop scene (tests/scenes/loop-small.toml, 2
# fluxes x 4 seeds), each way in a fresh folder of a scratch directory after
# one warm-up run that fills the FFT wisdom store (400 iterations per stage,
# so that a point takes seconds and mpirun's start-up is small beside it);
# prints both times and
# their ratio. usage: bench/sweep_ranks.sh BUILD_DIR
set -euo pipefail
BUILD=$(cd "$1" && pwd)
SRC=$(cd "$(dirname "$0")/.." && pwd)
NLCS=$BUILD/tools/nlcs
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cat > "$WORK/study.toml" <<TOML
[study]
scene = "$SRC/tests/scenes/loop-small.toml"
seeds = {from = 1, count = 4}
[[axis]]
key = "source.photons_per_frame"
values = [1e6, 1e7]
[set]
"retrieval.iterations" = 400
TOML
export NLCS_FFTW_WISDOM=$WORK/wisdom OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
MPIRUN=(mpirun --oversubscribe --mca btl self,vader --mca oob_tcp_if_include lo
        --mca btl_vader_single_copy_mechanism none)
"$NLCS" sweep "$WORK/study.toml" -o "$WORK/warm" -q > /dev/null
seconds() {  # seconds RANKS: wall time of the study on RANKS ranks, one thread per point
  local start end
  start=$(date +%s.%N)
  "${MPIRUN[@]}" -np "$1" "$NLCS" sweep "$WORK/study.toml" -o "$WORK/np$1" -q --threads-per-point 1 > /dev/null
  end=$(date +%s.%N)
  echo "$end - $start" | bc -l
}
t1=$(seconds 1)
t2=$(seconds 2)
printf "8 points: 1 rank %.1f s, 2 ranks %.1f s, ratio %.2f (load average %s)\n" "$t1" "$t2" \
  "$(echo "$t1 / $t2" | bc -l)" "$(cut -d' ' -f1-3 /proc/loadavg)"
