#!/usr/bin/env bash
# No silent overwrite (issue 19, item 8): every command that writes refuses
# an existing output, before any work, with one line naming it and --force,
# and leaves it as it was; with --force it is replaced.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
# refused NAME FILE COMMAND...: FILE exists ("keep"); the command exits 1 with
# one stderr line "FILE: exists; ... --force ..." and FILE is unchanged.
refused() {
  local name=$1 file=$2
  shift 2
  [ -e "$file" ] || echo keep > "$file"
  local before
  before=$(md5sum < "$file")
  local rc=0
  "$@" > "$name.out" 2> "$name.err" || rc=$?
  [ "$rc" -eq 1 ] || { cat "$name.err"; fail "$name: exit $rc, expected 1"; }
  [ "$(wc -l < "$name.err")" -eq 1 ] || { cat "$name.err"; fail "$name: expected one line of error"; }
  # "FILE: exists; give --force to replace it" (nlcs acquire: "FILE: already exists; ... --force").
  grep -qE -- "$file: (already )?exists; .*--force" "$name.err" \
    || { cat "$name.err"; fail "$name: the error does not name $file and --force"; }
  [ "$(md5sum < "$file")" = "$before" ] || fail "$name: $file was changed"
}

small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
LAB=$SRC/scenes/lab-f500.toml
POKES=$SRC/tests/scenes/imat-small.toml
"$NLCS" simulate "$LAB" -o run.h5 "${small[@]}" -q > /dev/null
"$NLCS" acquire "$POKES" -o pokes.h5 --noiseless --amplitude 25nm --settle 0 -q > /dev/null

refused simulate sim.h5 "$NLCS" simulate "$LAB" -o sim.h5 "${small[@]}"
refused simulate-onto-run run.h5 "$NLCS" simulate "$LAB" -o run.h5 "${small[@]}"
refused retrieve result.h5 "$NLCS" retrieve run.h5 -o result.h5 --algorithm gs --iterations 2
mkdir -p pictures
refused retrieve-png pictures/retrieved.png \
  "$NLCS" retrieve run.h5 -o fresh.h5 --png pictures --algorithm gs --iterations 2
[ ! -e fresh.h5 ] || fail "retrieve wrote its result although a picture was refused"
mkdir -p out
refused run-dataset out/run.h5 "$NLCS" run "$LAB" -o out "${small[@]}" --algorithm gs
rm out/run.h5
refused run-result out/result.h5 "$NLCS" run "$LAB" -o out "${small[@]}" --algorithm gs
rm out/result.h5
refused run-report out/report.html "$NLCS" run "$LAB" -o out "${small[@]}" --algorithm gs
refused design-svg layout.svg "$NLCS" design "$SRC/scenes/paper-sim-f300.toml" --svg layout.svg
refused design-optimize opt.toml "$NLCS" design "$SRC/tests/scenes/compact-poor.toml" --optimize -o opt.toml
refused acquire again.h5 "$NLCS" acquire "$POKES" -o again.h5 --noiseless --settle 0
refused imat imat.h5 "$NLCS" imat "$POKES" pokes.h5 -o imat.h5 --space intensity
refused calibrate calibrated.toml "$NLCS" calibrate "$POKES" pokes.h5 -o calibrated.toml --max-pokes 4
refused calibrate-report report.txt \
  "$NLCS" calibrate "$POKES" pokes.h5 -o fresh.toml --report report.txt --max-pokes 4
refused loop loop.h5 "$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop.h5 --frames 2

# --force replaces them.
"$NLCS" simulate "$LAB" -o sim.h5 "${small[@]}" --force -q > /dev/null
"$NLCS" info sim.h5 > /dev/null || fail "simulate --force did not write a dataset"
"$NLCS" retrieve run.h5 -o result.h5 --algorithm gs --iterations 2 --force -q > /dev/null
"$NLCS" info result.h5 > /dev/null || fail "retrieve --force did not write a result"
rm -f out/*
"$NLCS" run "$LAB" -o out "${small[@]}" --algorithm gs -q > /dev/null
"$NLCS" run "$LAB" -o out "${small[@]}" --algorithm gs --force -q > /dev/null \
  || fail "run --force onto an earlier run"
"$NLCS" report out -o page.html > /dev/null
refused report page.html "$NLCS" report out -o page.html
"$NLCS" report out -o page.html --force > /dev/null || fail "report --force onto an earlier page"
"$NLCS" loop "$SRC/tests/scenes/loop-small.toml" -o loop.h5 --frames 2 --force -q > /dev/null
"$NLCS" info loop.h5 > /dev/null || fail "loop --force did not write telemetry"
echo "cli:overwrite: all checks passed"
