#!/usr/bin/env bash
# Damaged files end to end (issue 16): a dataset and a poke file, damaged the
# way disks and copies damage them (bytes flipped inside a poke's chunk,
# the file cut short) or holding values no run produces (NaN truth, ADU a
# 12-bit camera cannot give, written through h5py so HDF5's checksums stay
# valid). nlcs info lists each problem with its HDF5 path and exits 1; the
# commands that read them (retrieve, imat) stop with one line naming it.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }
# refused NAME NEEDLE COMMAND...: exit 1, one stderr line holding NEEDLE.
refused() {
  local name=$1 needle=$2
  shift 2
  if "$@" > "$name.out" 2> "$name.err"; then fail "$name: accepted"; fi
  one_line "$name.err"
  grep -qF -- "$needle" "$name.err" || { cat "$name.err"; fail "$name: the error does not name '$needle'"; }
}

small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4)
"$NLCS" simulate "$SRC/scenes/lab-f500.toml" -o lab.h5 --frames 2 "${small[@]}" > /dev/null
"$NLCS" info lab.h5 > info.txt
grep -q "^data: .* with checksums, .* value(s) read: all finite, ADU within \[0, 4095\]$" info.txt \
  || { cat info.txt; fail "nlcs info does not report the data check"; }

# Bytes flipped inside frame 1's deflated, checksummed chunk of one channel.
cp lab.h5 flipped.h5
$PY - << 'PY'
import h5py
with h5py.File("flipped.h5", "r") as f:
    info = f["entry/channels/z250/data"].id.get_chunk_info(1)
with open("flipped.h5", "r+b") as out:
    out.seek(info.byte_offset + info.size // 2)
    b = out.read(1)
    out.seek(info.byte_offset + info.size // 2)
    out.write(bytes([b[0] ^ 0x10]))
PY
refused info-flipped "flipped.h5:/entry/channels/z250/data: cannot read entry 1 (checksum mismatch" \
  "$NLCS" info flipped.h5
grep -q "^problem: flipped.h5:/entry/channels/z250/data" info-flipped.out || fail "no problem line on stdout"
refused retrieve-flipped "flipped.h5:/entry/channels/z250/data: cannot read entry 1 (checksum mismatch" \
  "$NLCS" retrieve flipped.h5 --frame 1 -o flipped-result.h5 --algorithm gs --iterations 2
[ ! -e flipped-result.h5 ] || fail "a result was written from a damaged frame"
# Frame 0 is whole, and is still retrieved.
"$NLCS" retrieve flipped.h5 --frame 0 -o frame0.h5 --algorithm gs --iterations 2 > /dev/null 2>&1 \
  || fail "the undamaged frame 0 was refused"

# NaN in the truth, ADU beyond 12 bits: HDF5 recomputes the checksums, the value checks must catch them.
cp lab.h5 nan-truth.h5
cp lab.h5 hot.h5
$PY - << 'PY'
import h5py, numpy as np
with h5py.File("nan-truth.h5", "r+") as f:
    d = f["entry/truth/pupil_phase"]
    d[0, 40, 41] = np.nan
with h5py.File("hot.h5", "r+") as f:
    d = f["entry/channels/z300/data"]
    d[0, 100, 200] = 1.5e12
PY
refused retrieve-nan "nan-truth.h5:/entry/truth/pupil_phase: frame 0: the value at (x 41, y 40) is nan rad" \
  "$NLCS" retrieve nan-truth.h5 -o nan-result.h5 --algorithm gs --iterations 2
refused info-nan "nan-truth.h5:/entry/truth/pupil_phase: frame 0" "$NLCS" info nan-truth.h5
refused retrieve-hot "hot.h5:/entry/channels/z300/data: frame 0: pixel (x 200, y 100) = 1.500000027e+12 ADU is outside the detector's range [0, 4095]" \
  "$NLCS" retrieve hot.h5 -o hot-result.h5 --algorithm gs --iterations 2
refused info-hot "hot.h5:/entry/channels/z300/data: frame 0" "$NLCS" info hot.h5

# Cut short: said at once, with both sizes.
head -c 1000000 lab.h5 > cut.h5
refused retrieve-cut "cut.h5: truncated or damaged (1000000 bytes, HDF5 expects" \
  "$NLCS" retrieve cut.h5 -o cut-result.h5
refused info-missing "missing.h5: the HDF5 file does not exist" "$NLCS" info missing.h5

# A poke file: a flipped byte in a compressed frame chunk (HDF5's Fletcher-32)
# and in a journal's unfiltered chunk (--no-compress: nlcs's CRC-32), a
# read-back off the plan, a cut journal.
SCENE=$SRC/tests/scenes/imat-small.toml
"$NLCS" acquire "$SCENE" -o pokes.h5 --noiseless --amplitude 25nm --settle 0 > /dev/null
"$NLCS" acquire "$SCENE" -o journal.h5 --noiseless --amplitude 25nm --settle 0 --no-compress > /dev/null
"$NLCS" info pokes.h5 | grep -q "65 of 65 poke(s)" || fail "nlcs info does not summarise the poke file"
cp pokes.h5 flipped-pokes.h5
cp journal.h5 flipped-journal.h5
cp pokes.h5 readback.h5
$PY - << 'PY'
import h5py
for name in ("flipped-pokes.h5", "flipped-journal.h5"):
    with h5py.File(name, "r") as f:
        info = f["entry/channels/z200/data"].id.get_chunk_info(7)
    with open(name, "r+b") as out:
        at = info.byte_offset + info.size // 2  # inside the poke's chunk
        out.seek(at)
        b = out.read(1)
        out.seek(at)
        out.write(bytes([b[0] ^ 0x01]))
with h5py.File("readback.h5", "r+") as f:
    d = f["entry/pokes/applied_command"]
    row = d[9]
    row[4] = row[4] * 1.22 + 1e-7  # the DM 'read back' a command 0.1 um off
    d[9] = row
PY
refused imat-flipped "flipped-pokes.h5:/entry/channels/z200/data: cannot read entry 7 (checksum mismatch" \
  "$NLCS" imat "$SCENE" flipped-pokes.h5 -o imat.h5 --poke-iterations 2
[ ! -e imat.h5 ] || fail "an interaction matrix was written from a damaged poke"
refused info-flipped-pokes "flipped-pokes.h5:/entry/channels/z200/data: cannot read entry 7 (checksum mismatch" \
  "$NLCS" info flipped-pokes.h5
refused imat-flipped-journal "flipped-journal.h5:/entry/channels/z200/data: poke 7: checksum mismatch (CRC-32 /entry/pokes/crc32)" \
  "$NLCS" imat "$SCENE" flipped-journal.h5 -o imat.h5 --poke-iterations 2
[ ! -e imat.h5 ] || fail "an interaction matrix was written from a damaged poke"
refused info-flipped-journal "flipped-journal.h5:/entry/channels/z200/data: poke 7: checksum mismatch (CRC-32 /entry/pokes/crc32)" \
  "$NLCS" info flipped-journal.h5
refused imat-readback "readback.h5:/entry/pokes/applied_command: poke 9, actuator 4: the DM read back" \
  "$NLCS" imat "$SCENE" readback.h5 -o imat.h5 --poke-iterations 2
half=$(($(stat -c %s journal.h5) / 2))
head -c "$half" journal.h5 > cut-pokes.h5
start=$(date +%s)
refused imat-cut "cut-pokes.h5: truncated or damaged ($half bytes, HDF5 expects" \
  "$NLCS" imat "$SCENE" cut-pokes.h5 -o imat.h5
[ $(($(date +%s) - start)) -lt 5 ] || fail "a truncated poke file was waited for"
echo "damaged files CLI ok"
