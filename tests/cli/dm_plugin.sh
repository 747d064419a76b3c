#!/usr/bin/env bash
# CLI end-to-end for the DM plugin ABI (issue 17, item 5): `nlcs acquire`
# with dm.driver = "plugin" and nlcs's simulated DM plugin writes the poke
# file of the in-process simulated DM; dm.plugin resolves relative to the
# scene file that sets it (and from --set, to the working directory); bad
# plugins (not a shared library, a missing symbol, another ABI version, a
# failing apply) each exit 1 with one line and write no poke file.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3 SIMULATED=$4 PLUGINS=$5
PY=/usr/bin/python3
CHECK="$PY $SRC/tests/cli/check_pokes.py"
SCENE=$SRC/tests/scenes/acquire-small.toml
rm -rf "$WORK" && mkdir -p "$WORK/bench/plugins" "$WORK/elsewhere" && cd "$WORK"
fail() { echo "FAIL: $*"; exit 1; }
one_line() { [ "$(wc -l < "$1")" -eq 1 ] || { cat "$1"; fail "expected one line of error in $1"; }; }

# A lab's scene: the small scene with its DM driven through a plugin next to it.
cp "$SIMULATED" bench/plugins/
cat > bench/scene.toml <<TOML
include = ["$SCENE"]
[dm]
actuators = 6
pitch = "400 um"
stroke = "3.5 um"
dead_actuators = [3, 17]
driver = "plugin"
plugin = "plugins/$(basename "$SIMULATED")"
TOML

"$NLCS" acquire "$SCENE" -o reference.h5 --frames 2 --settle 0 --set 'dm.dead_actuators=[3, 17]' > /dev/null
(cd elsewhere && "$NLCS" acquire ../bench/scene.toml -o ../plugin.h5 --frames 2 --settle 0 > ../plugin.log)
grep -q "wrote ../plugin.h5: 65 pokes" plugin.log || { cat plugin.log; fail "plugin acquisition"; }
$CHECK valid plugin.h5 --complete
$CHECK same reference.h5 plugin.h5
# The journal records the plugin by its absolute path.
$PY - "$WORK/bench/plugins/$(basename "$SIMULATED")" <<'PYEOF'
import sys, h5py
text = h5py.File("plugin.h5", "r")["entry/scene"][()].decode()
assert 'driver = "plugin"' in text and f'plugin = "{sys.argv[1]}"' in text, text
PYEOF

# From --set, a relative dm.plugin is relative to the working directory.
(cd bench && "$NLCS" acquire "$SCENE" -o ../set.h5 --frames 2 --settle 0 --set 'dm.dead_actuators=[3, 17]' \
  --set dm.driver=plugin --set dm.plugin=plugins/$(basename "$SIMULATED") > /dev/null)
$CHECK same reference.h5 set.h5

# Bad plugins: exit 1, one line saying what, and no poke file.
echo "not an ELF file" > libfake.so
refused() {  # PLUGIN EXPECTED-TEXT [more --set]
  local plugin=$1 expected=$2
  shift 2
  rm -f bad.h5
  set +e
  "$NLCS" acquire "$SCENE" -o bad.h5 --settle 0 --set dm.driver=plugin --set "dm.plugin=$plugin" "$@" \
    > /dev/null 2> err.txt
  local code=$?
  set -e
  [ "$code" -eq 1 ] || { cat err.txt; fail "$plugin: exit $code, expected 1"; }
  one_line err.txt
  grep -qF "$expected" err.txt || { cat err.txt; fail "$plugin: expected '$expected'"; }
  [ ! -e bad.h5 ] || fail "$plugin: a poke file was written"
}
refused "$WORK/libfake.so" "DM plugin $WORK/libfake.so: cannot be loaded as a shared library ("
refused "$WORK/libabsent.so" "libabsent.so"
refused "$PLUGINS/libnlcs_test_dm_missing.so" \
  "libnlcs_test_dm_missing.so: lacks the symbol nlcs_dm_read_back of the DM plugin ABI"
refused "$PLUGINS/libnlcs_test_dm_version.so" \
  "implements DM plugin ABI version 2, this nlcs needs version 1; rebuild the plugin"
refused "$PLUGINS/libnlcs_test_dm_apply.so" \
  "failed the flat command before the acquisition began (dm-refused: DM plugin libnlcs_test_dm_apply.so: nlcs_dm_apply failed: amplifier 2 reports an over-current (test plugin) second line); no poke file was written"
refused "$PLUGINS/libnlcs_test_dm.so" "nlcs_dm_open failed: cannot reach the mirror: no USB" \
  --set 'dm.plugin_settings.fail_open="no USB"'
# Scene mistakes are scene errors, before any plugin is loaded.
set +e
"$NLCS" acquire "$SCENE" -o bad.h5 --set dm.driver=plugin 2> err.txt; code=$?
set -e
[ "$code" -eq 1 ] || fail "dm.driver = plugin without dm.plugin: exit $code"
one_line err.txt
grep -q 'dm.driver = "plugin" needs dm.plugin' err.txt || { cat err.txt; fail "no dm.plugin"; }
[ ! -e bad.h5 ] || fail "a poke file was written"
# A replay never commands a plugin's mirror.
set +e
"$NLCS" acquire bench/scene.toml -o bad.h5 --replay reference.h5 2> err.txt; code=$?
set -e
[ "$code" -eq 1 ] || fail "--replay with a plugin DM: exit $code"
one_line err.txt
grep -q -- '--replay plays a recording' err.txt || { cat err.txt; fail "--replay with a plugin DM"; }
[ ! -e bad.h5 ] || fail "a poke file was written"
echo "PASS"
