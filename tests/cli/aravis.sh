#!/usr/bin/env bash
# CLI end-to-end for the Aravis camera (issue 17, item 4) against Aravis's own
# GigE Vision camera simulator, started here on 127.0.0.1 only and stopped on
# exit, pass or fail: a push-pull set through the camera (with the simulated
# DM) has frames of the scene's window size, pixel format and count; the
# simulator's lost-packet option (-r) gives "dropped" faults the retries
# recover; killing the simulator mid-acquisition gives "lost" faults, a
# one-line failure that keeps the completed pokes, and --resume with the
# simulator restarted completes every poke. Settings the camera refuses (a
# pixel format it lacks, a window off its sensor, a device it cannot find)
# each give one line.
#
# Skipped (exit 77) only when arv-fake-gv-camera-0.8 (Debian: aravis-tools)
# is missing, or nlcs was built without Aravis (then its one-line refusal is
# checked first).
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
CHECK="$PY $SRC/tests/cli/check_aravis.py"
FAKE=arv-fake-gv-camera-0.8
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }

# The scene: the small acquisition scene, its 320x80 detector read as a window
# of the simulator's 2048x2048 sensor.
cp "$SRC/tests/scenes/acquire-small.toml" scene.toml
cat >> scene.toml <<'TOML'

[camera]
driver = "aravis"
device = "Aravis-Fake-GV01"
pixel_format = "Mono16"
exposure = "2 ms"
gain = 3
offset_x = 16
offset_y = 8
TOML

# Built without Aravis: one line saying how to get it, and nothing else to test.
set +e
"$NLCS" acquire scene.toml -o none.h5 --set camera.device='"nobody-here"' 2> err.txt; code=$?
set -e
if grep -q "built without Aravis" err.txt; then
  one_line err.txt
  [ "$code" -ne 0 ] || fail "built without Aravis, yet acquire succeeded"
  echo "SKIP: nlcs was built without Aravis (install libaravis-dev and rebuild)"
  exit 77
fi
if ! command -v "$FAKE" > /dev/null; then
  echo "SKIP: $FAKE not found (Debian: apt-get install aravis-tools; tools/install-deps.sh)"
  exit 77
fi

FAKE_PID=
stop_fake() {
  if [ -n "$FAKE_PID" ]; then
    kill "$FAKE_PID" 2> /dev/null || true
    wait "$FAKE_PID" 2> /dev/null || true
    FAKE_PID=
  fi
}
trap stop_fake EXIT
# GVCP listens on UDP 3956 (0F74): wait until the simulator has bound 127.0.0.1:3956.
start_fake() {
  if grep -q "0100007F:0F74" /proc/net/udp; then fail "another GigE Vision camera holds 127.0.0.1:3956"; fi
  "$FAKE" -i 127.0.0.1 -s GV01 "$@" > fake.log 2>&1 &
  FAKE_PID=$!
  for _ in $(seq 50); do
    grep -q "0100007F:0F74" /proc/net/udp && return 0
    kill -0 "$FAKE_PID" 2> /dev/null || { cat fake.log; fail "$FAKE did not start"; }
    sleep 0.1
  done
  cat fake.log
  fail "$FAKE did not listen on 127.0.0.1:3956 within 5 s"
}

start_fake
# The device not found: one line naming what Aravis sees.
set +e
"$NLCS" acquire scene.toml -o none.h5 --set camera.device='"Aravis-Fake-GV99"' 2> err.txt; code=$?
set -e
[ "$code" -eq 1 ] || { cat err.txt; fail "a missing camera: exit $code, expected 1"; }
one_line err.txt
grep -q 'Aravis-Fake-GV99.*Aravis-Fake-GV01' err.txt || { cat err.txt; fail "the message lists no camera"; }
[ ! -e none.h5 ] || fail "a poke file was made without a camera"
# A pixel format the simulator lacks (it sends Mono8 and Mono16), a window off its sensor.
set +e
"$NLCS" acquire scene.toml -o none.h5 --set camera.pixel_format='"Mono12"' --set detector.bit_depth=12 \
  2> err.txt; code=$?
set -e
[ "$code" -ne 0 ] || fail "Mono12 was accepted by a camera without it"
one_line err.txt
grep -q 'camera.pixel_format = "Mono12": the camera offers .*Mono16' err.txt || { cat err.txt; fail "Mono12"; }
set +e
"$NLCS" acquire scene.toml -o none.h5 --set camera.offset_x=1800 2> err.txt; code=$?
set -e
[ "$code" -ne 0 ] || fail "a window off the sensor was accepted"
one_line err.txt
grep -q "leaves the camera's 2048x2048 sensor" err.txt || { cat err.txt; fail "window off the sensor"; }
# Mono8 holds fewer bits than the scene's 16-bit detector: refused before the camera opens.
set +e
"$NLCS" acquire scene.toml -o none.h5 --set camera.pixel_format='"Mono8"' 2> err.txt; code=$?
set -e
[ "$code" -ne 0 ] || fail "Mono8 was accepted for a 16-bit detector"
one_line err.txt
grep -q "holds 8 bits, detector.bit_depth = 16" err.txt || { cat err.txt; fail "Mono8 for 16 bits"; }

# A whole push-pull set (65 pokes of a 32-actuator DM): size, format, count,
# of whole frames (--full-frames); the other sets keep the ROIs cut from them.
"$NLCS" acquire scene.toml -o clean.h5 --settle 0 --full-frames > clean.log
grep -q "wrote clean.h5: 65 pokes (pushpull, 50 nm, 1 frame(s) each)" clean.log || { cat clean.log; fail "clean run"; }
$CHECK frames clean.h5 320 80 16 "Aravis camera Aravis Fake GV01 (320x80 at (16, 8), Mono16)"
$CHECK faults clean.h5 none 0
# Mono8 for an 8-bit detector.
"$NLCS" acquire scene.toml -o mono8.h5 --settle 0 --set camera.pixel_format='"Mono8"' \
  --set detector.bit_depth=8 --set detector.bias=10 --set detector.gain=100 > /dev/null
$CHECK frames mono8.h5 320 80 8 "Mono8)"
stop_fake

# Lost packets: the simulator drops 1 packet in 100; a frame spans about 35
# packets, so about 30 % of frames lose some. Each is a "dropped" fault (or a
# "timeout" when the frame's last packet was the one lost), retried; 20 attempts per poke make a failed poke (0.3^20) practically
# impossible while 65 pokes without any fault (0.7^65) are too.
start_fake -r 10
"$NLCS" acquire scene.toml -o lossy.h5 --settle 0 --max-attempts 20 > lossy.log
grep -q "wrote lossy.h5: 65 pokes" lossy.log || { cat lossy.log; fail "lossy run"; }
grep -q "fault(s) retried" lossy.log || { cat lossy.log; fail "no fault reported"; }
$CHECK frames lossy.h5 320 80 16 "Mono16)"
$CHECK faults lossy.h5 dropped,timeout 1
stop_fake

# The camera goes away mid-acquisition: "lost" faults, then one line naming
# the poke; the completed pokes stay.
start_fake
set +e
"$NLCS" acquire scene.toml -o killed.h5 --settle 50ms --max-attempts 2 > killed.log 2> err.txt &
ACQ_PID=$!
sleep 2
stop_fake
wait "$ACQ_PID"; code=$?
set -e
[ "$code" -eq 1 ] || { cat killed.log err.txt; fail "a vanished camera: exit $code, expected 1"; }
one_line err.txt
grep -q "failed 2 time(s), last: lost: .*rerun with --resume" err.txt || { cat err.txt; fail "lost camera message"; }
$CHECK partial killed.h5
$CHECK faults killed.h5 lost 2 --open
# The simulator back: --resume finishes the set, with every poke.
start_fake
"$NLCS" acquire scene.toml -o killed.h5 --resume --settle 50ms > resumed.log
grep -q "wrote killed.h5: 65 pokes.*resumed after poke" resumed.log || { cat resumed.log; fail "resume"; }
$CHECK frames killed.h5 320 80 16 "Mono16)"
$CHECK faults killed.h5 lost 2 --open
stop_fake
echo "PASS"
