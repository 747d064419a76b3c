#!/usr/bin/env bash
# The lab calibration workflow of docs/calibration.md ("At the bench"), timed
# end to end on scenes/lab-f500.toml with the simulated camera:
#   nlcs acquire   (flat + 280 push-pull pokes of 50 nm, then compression)
#   nlcs calibrate (the fit of focal length, planes, shifts, DM registration)
#   nlcs imat      (phase + intensity interaction matrices, control matrices)
# then the calibrated values against the scene's truth (the simulated camera
# is the nominal scene) and the phase-space matrix against the DM model
# (bench_imat --check). Prints markdown; measures, never asserts.
# usage: bench/lab_workflow.sh [build dir] [work dir]   (work dir kept if given)
# ACQUIRE="--noiseless" or "--frames 4" adds options to nlcs acquire (the
# default: the scene's photon and read noise, one frame per poke).
set -euo pipefail
BUILD=$(cd "${1:-build}" && pwd)
NLCS=$BUILD/tools/nlcs
SCENE=$(cd "$(dirname "$0")/.." && pwd)/scenes/lab-f500.toml
if [ -n "${2:-}" ]; then WORK=$2; mkdir -p "$WORK"; else WORK=$(mktemp -d); trap 'rm -rf "$WORK"' EXIT; fi
cd "$WORK"
rm -f pokes.h5 lab-cal.toml lab-cal.report.txt imat.h5

# step NAME ARGS...: runs nlcs ARGS under /usr/bin/time -v; prints one table row.
total=0
step() {
  local name=$1; shift
  /usr/bin/time -v "$NLCS" "$@" --quiet > "$name.out" 2> "$name.time"
  local wall cpu rss
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,t,":"); s=0; for(i=1;i<=n;i++) s=s*60+t[i]; print s}' "$name.time")
  cpu=$(awk -F': ' '/User time|System time/ {s+=$2} END {print s}' "$name.time")
  rss=$(awk -F': ' '/Maximum resident/ {printf "%.2f", $2/1048576}' "$name.time")
  total=$(awk -v a="$total" -v b="$wall" 'BEGIN {print a+b}')
  printf "| nlcs %s | %.1f | %.1f | %s |\n" "$name" "$wall" "$cpu" "$rss"
}

echo "acquire options: ${ACQUIRE:-none}"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| step | wall (s) | CPU (s) | peak memory (GB) |"
echo "| --- | ---: | ---: | ---: |"
# shellcheck disable=SC2086  # ACQUIRE holds several words
step acquire acquire "$SCENE" -o pokes.h5 ${ACQUIRE:-}
step calibrate calibrate "$SCENE" pokes.h5 -o lab-cal.toml
step imat imat lab-cal.toml pokes.h5 -o imat.h5
printf "| **total** | **%.1f** | | |\n" "$total"
echo
sed -n 's/^wrote pokes.h5: /acquire: /p' acquire.out
printf "poke file: %s bytes\n" "$(stat -c %s pokes.h5)"
echo
echo "calibrated against the truth (the nominal scene; the fit's 1-sigma beside):"
/usr/bin/python3 - lab-cal.report.txt <<'EOF'
import sys
for line in open(sys.argv[1]):
    f = line.split()
    if len(f) >= 4 and (f[0] == "focal_length" or f[0].startswith("z_offset")):
        nominal, fitted, sigma = float(f[1]), float(f[2]), f[3]
        if f[0] == "focal_length":
            print(f"  focal length: {100 * (fitted - nominal) / nominal:+.4f} % (1-sigma {float(sigma) / nominal * 100:.4f} %)")
        else:
            print(f"  {f[0]}: {1e6 * (fitted - nominal):+.1f} um (1-sigma {float(sigma) * 1e6:.1f} um)")
EOF
echo
"$BUILD/bench/bench_imat" --check imat.h5 "$SCENE"
