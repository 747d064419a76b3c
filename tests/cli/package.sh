#!/usr/bin/env bash
# nlcs as an installed package (issue 18, item 4): `cmake --install` into a
# prefix of the test's own, moved elsewhere afterwards (the package must be
# relocatable); the layout checked; the outside project tests/package built
# with find_package(nlcs CONFIG) (main.cc against nlcs::pipeline alone and
# against nlcs::nlcs, every installed header in one translation unit; a C
# project with the DM plugin ABI header alone) and with
# `pkg-config --cflags --libs nlcs` and g++; each program's z_eff and S must equal the installed `nlcs design --json`,
# and the run file it simulates must pass the installed `nlcs info`; the
# installed simulated DM plugin drives the installed `nlcs acquire`; a version
# the package does not provide is refused.
# Writes only in WORK, removed at the end, pass or fail (unless KEEP_WORK=1,
# to look at it). `cmake --install` writes BUILD/install_manifest.txt: an
# earlier one is put back, a new one removed.
# usage: package.sh BUILD SRC WORK CMAKE GENERATOR CC CXX FLAGS
set -euo pipefail
BUILD=$1 SRC=$2 WORK=$3 CMAKE=$4 GENERATOR=$5 CC=$6 CXX=$7 FLAGS=$8
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
manifest=$BUILD/install_manifest.txt
[ -e "$manifest" ] && cp -p "$manifest" "$WORK/install_manifest.saved"
cleanup() {
  if [ -e "$WORK/install_manifest.saved" ]; then
    cp -p "$WORK/install_manifest.saved" "$manifest"
  else
    rm -f "$manifest"
  fi
  cd / && [ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }
export NLCS_FFTW_WISDOM=$WORK/fftw-wisdom
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1)  # as main.cc loads it

"$CMAKE" --install "$BUILD" --prefix "$WORK/staging" > install.log
mv staging prefix  # relocated: nothing may still point at staging/
P=$WORK/prefix
export PKG_CONFIG_PATH=$P/lib/pkgconfig
for f in bin/nlcs lib/nlcs/plugins/libnlcs_simulated_dm.so include/nlcs/hw/dm_plugin_abi.h \
         include/nlcs/optics/grid.h include/nlcs/scene/parse.h include/nlcs/pipeline/simulate.h \
         lib/cmake/nlcs/nlcsConfig.cmake lib/cmake/nlcs/nlcsConfigVersion.cmake lib/cmake/nlcs/nlcsTargets.cmake \
         lib/pkgconfig/nlcs.pc share/nlcs/scenes/paper-sim-f300.toml share/nlcs/scenes/common/paper.toml \
         share/doc/nlcs/README.md share/doc/nlcs/docs/scene-format.md share/doc/nlcs/docs/dm-plugin.md; do
  [ -f "$P/$f" ] || fail "the install lacks $f"
done
[ -x "$P/bin/nlcs" ] || fail "bin/nlcs is not executable"
# The Python module, when the build has it, imports from the relocated prefix.
if [ -d "$BUILD/python" ] && ls "$BUILD"/python/nlcs*.so > /dev/null 2>&1; then
  ls "$P"/lib/python3/dist-packages/nlcs*.so > /dev/null 2>&1 || fail "the install lacks the Python module"
  [ -f "$P/lib/python3/dist-packages/nlcs.pyi" ] || fail "the install lacks the Python stubs"
  env -u LD_LIBRARY_PATH PYTHONPATH=$P/lib/python3/dist-packages /usr/bin/python3 -c "
import nlcs, sys
assert nlcs.__file__.startswith(sys.argv[1]), nlcs.__file__
s = nlcs.Scene.load(sys.argv[2])
print(len(s.channels()['name']))" "$P" "$P/share/nlcs/scenes/paper-sim-f300.toml" > python.out \
    || { cat python.out; fail "the installed Python module does not load a scene"; }
  [ "$(cat python.out)" = 4 ] || fail "the installed Python module: $(cat python.out) channels, expected 4"
fi
libs=$(pkg-config --libs-only-l nlcs | tr ' ' '\n' | sed -n 's/^-l\(nlcs_.*\)/\1/p')
[ "$(echo "$libs" | wc -l)" -ge 10 ] || fail "nlcs.pc names too few nlcs libraries: $libs"
for lib in $libs; do
  [ -f "$P/lib/lib$lib.a" ] || [ -f "$P/lib/lib$lib.so" ] || fail "nlcs.pc links -l$lib, not installed in lib/"
done
! find "$P/include" -name internal -o -name '*.cc' | grep -q . || fail "internal headers or sources installed"
! grep -rIl -e "$SRC" -e "$BUILD" -e "$WORK/staging" "$P/lib/cmake" "$P/lib/pkgconfig" \
  || fail "the package files above point into the source, build or staging folder"

# Without LD_LIBRARY_PATH: every installed program, module and plugin finds
# what it links through its own RUNPATH, relative to itself ($ORIGIN: the
# prefix was moved), and the system's folders; none names the build, source
# or staging folder, and an nlcs library it loads comes from the prefix.
for f in "$P/bin/nlcs" "$P"/lib/nlcs/plugins/*.so "$P"/lib/python3/dist-packages/nlcs*.so "$P"/lib/libnlcs_*.so; do
  [ -e "$f" ] || continue
  readelf -d "$f" > dynamic.out || fail "$f: not an ELF file"
  runpath=$(sed -n 's/.*(\(RUNPATH\|RPATH\)).*\[\(.*\)\]/\2/p' dynamic.out)
  for entry in ${runpath//:/ }; do
    case $entry in
      '$ORIGIN'|'$ORIGIN/'*) ;;
      *) fail "$f: RUNPATH entry $entry is not relative to \$ORIGIN" ;;
    esac
  done
  env -u LD_LIBRARY_PATH ldd "$f" > ldd.out || { cat ldd.out; fail "$f: ldd failed"; }
  ! grep -q "not found" ldd.out || { cat ldd.out; fail "$f: a library is not found without LD_LIBRARY_PATH"; }
  ! grep -q -e "$BUILD" -e "$SRC" -e "$WORK/staging" ldd.out || { cat ldd.out; fail "$f: loads a library from the build, source or staging folder"; }
  grep 'libnlcs_' ldd.out > nlcs-libs.out || true
  ! grep -v -q "=> $P/lib/" nlcs-libs.out || { cat ldd.out; fail "$f: loads an nlcs library from outside the prefix"; }
done
# The RUNPATHs the install gives (docs/package.md), which a shared build needs.
readelf -d "$P/bin/nlcs" > dynamic.out
grep -q 'R.*PATH.*\[\$ORIGIN/\.\./lib\]' dynamic.out || { cat dynamic.out; fail "bin/nlcs: RUNPATH is not \$ORIGIN/../lib"; }
if ls "$P"/lib/python3/dist-packages/nlcs*.so > /dev/null 2>&1; then
  readelf -d "$P"/lib/python3/dist-packages/nlcs*.so > dynamic.out
  grep -q 'R.*PATH.*\[\$ORIGIN/\.\./\.\.\]' dynamic.out \
    || { cat dynamic.out; fail "the Python module: RUNPATH is not \$ORIGIN/../.. (lib/)"; }
fi
env -u LD_LIBRARY_PATH "$P/bin/nlcs" design "$P/share/nlcs/scenes/paper-sim-f300.toml" --json "${small[@]}" > design.json

# CMake: the version the package provides is accepted, one it does not is refused.
version=$(pkg-config --modversion nlcs)
"$CMAKE" -S "$SRC/tests/package" -B consumer -G "$GENERATOR" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$P" -DNLCS_VERSION_WANTED="$version" -DCMAKE_C_COMPILER="$CC" \
  -DCMAKE_CXX_COMPILER="$CXX" -DCMAKE_C_FLAGS="$FLAGS" -DCMAKE_CXX_FLAGS="$FLAGS" \
  -DCMAKE_EXE_LINKER_FLAGS="$FLAGS" > configure.log 2>&1 || { cat configure.log; fail "configure against the package"; }
grep -q "nlcs $version from $P/lib/cmake/nlcs" configure.log || { cat configure.log; fail "not the installed package"; }
"$CMAKE" --build consumer --parallel 2 > build.log || { cat build.log; fail "build against the package"; }
if "$CMAKE" -S "$SRC/tests/package" -B consumer-99 -G "$GENERATOR" -DCMAKE_PREFIX_PATH="$P" \
     -DNLCS_VERSION_WANTED=99 -DCMAKE_C_COMPILER="$CC" -DCMAKE_CXX_COMPILER="$CXX" > v99.log 2>&1; then
  fail "find_package(nlcs 99) accepted version $version"
fi
flat() { tr -s ' \n' '  ' < "$1"; }  # CMake wraps its messages
flat v99.log | grep -q 'compatible with requested version "99"' || { cat v99.log; fail "nlcs 99: not refused for its version"; }
# A C++ project without C: FindHDF5 cannot run; the package says so in one line.
if "$CMAKE" -S "$SRC/tests/package" -B consumer-cxx -G "$GENERATOR" -DCMAKE_PREFIX_PATH="$P" \
     -DNLCS_CONSUMER_LANGUAGES=CXX -DCMAKE_CXX_COMPILER="$CXX" > cxx.log 2>&1; then
  fail "find_package(nlcs) without the C language was accepted"
fi
flat cxx.log | grep -q "nlcs links HDF5's C library, which FindHDF5 finds only with the C language enabled" \
  || { cat cxx.log; fail "no C language: not the package's message"; }

# A C project (a DM plugin): the ABI header alone, no C++ dependency looked up.
"$CMAKE" -S "$SRC/tests/package" -B consumer-c -G "$GENERATOR" -DCMAKE_PREFIX_PATH="$P" \
  -DNLCS_CONSUMER_LANGUAGES=C -DCMAKE_C_COMPILER="$CC" -DCMAKE_C_FLAGS="$FLAGS" > c.log 2>&1 \
  && "$CMAKE" --build consumer-c >> c.log 2>&1 || { cat c.log; fail "a C project against the package"; }
nm -D --defined-only consumer-c/libconsumer_abi.so | grep -q nlcs_consumer_abi_version || fail "the C module"

# pkg-config and the compiler alone.
# shellcheck disable=SC2046  # pkg-config's flags are words
"$CXX" -std=c++20 -O0 $FLAGS "$SRC/tests/package/main.cc" -o consumer-pc \
  -DNLCS_SCENES_DIR="\"$(pkg-config --variable=scenesdir nlcs)\"" -DNLCS_PACKAGE_VERSION="\"$version\"" \
  $(pkg-config --cflags --libs nlcs) 2> pc-build.log || { cat pc-build.log; fail "g++ with pkg-config nlcs"; }

consumer/nlcs_consumer paper-sim-f300.toml cmake.h5 > cmake.out
consumer/nlcs_consumer_pipeline paper-sim-f300.toml > pipeline.out
./consumer-pc paper-sim-f300.toml pc.h5 > pc.out
cat cmake.out
grep -q "^simulated 1 frame of 4 channels into cmake.h5$" cmake.out || fail "nlcs_consumer did not simulate"
grep -q "^simulated 1 frame of 4 channels into pc.h5$" pc.out || fail "consumer-pc did not simulate"
cmp <(grep -v '^simulated' cmake.out) pipeline.out || fail "nlcs::pipeline alone and nlcs::nlcs differ"
cmp <(grep -v '^simulated' cmake.out) <(grep -v '^simulated' pc.out) || fail "pkg-config and CMake builds differ"
for f in cmake.h5 pc.h5; do
  "$P/bin/nlcs" info "$f" > "$f.info" || { cat "$f.info"; fail "installed nlcs info refuses $f"; }
done
/usr/bin/python3 - design.json cmake.out "$version" <<'PY'
import json, sys
design = json.load(open(sys.argv[1]))
lines = open(sys.argv[2]).read().splitlines()
assert lines[0] == f"nlcs {sys.argv[3]}, paper-sim-f300.toml: 4 channels", lines[0]
printed = [line.split() for line in lines if line.startswith("channel ")]
channels = design["channels"]
assert len(printed) == len(channels) == 4, (printed, channels)
for words, channel in zip(printed, channels):
    name, z_eff, scale, regime = words[1], float(words[3]), float(words[5]), words[7]
    assert name == channel["name"], (name, channel)
    # The same library derives both: equal to the digits JSON prints (repr of a double).
    assert z_eff == channel["z_eff_m"] and scale == channel["S"], (words, channel)
    assert regime == channel["regime"], (regime, channel)
PY

# The installed simulated DM plugin, loaded by the installed nlcs.
"$P/bin/nlcs" acquire "$SRC/tests/scenes/acquire-small.toml" -o pokes.h5 --frames 1 --settle 0 --quiet \
  --set dm.driver=plugin --set dm.plugin="$P/lib/nlcs/plugins/libnlcs_simulated_dm.so" > acquire.log \
  || { cat acquire.log; fail "installed nlcs acquire with the installed DM plugin"; }
"$P/bin/nlcs" info pokes.h5 > pokes.info || { cat pokes.info; fail "installed nlcs info refuses pokes.h5"; }
echo "package: installed, relocated, built with CMake and pkg-config, all agree"
