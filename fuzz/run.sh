#!/usr/bin/env bash
# Builds the libFuzzer targets (build-fuzz: clang, -fsanitize=fuzzer,address,undefined)
# and runs each for SECONDS from its seed corpus, fuzz/corpus/<target>/ (copied
# to a temporary folder, so the repository's corpus does not grow). Fails if
# any target finds a crash, a sanitizer report, a hang past -timeout, or an
# out-of-memory; the reproducer is saved in build-fuzz/findings/ (docs/fuzzing.md).
#
#   fuzz/run.sh SECONDS [TARGET...]      e.g. fuzz/run.sh 30, fuzz/run.sh 600 fuzz_scene
#
# Environment: NLCS_FUZZ_BUILD (build folder, default build-fuzz),
# NLCS_FUZZ_ARGS (extra libFuzzer flags, e.g. "-jobs=2").
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 1 ] || ! [[ "$1" =~ ^[0-9]+$ ]]; then
  echo "usage: fuzz/run.sh SECONDS [TARGET...]" >&2
  exit 2
fi
seconds=$1
shift
all=(fuzz_scene fuzz_units fuzz_run fuzz_pokes fuzz_imat fuzz_fits fuzz_manifest)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
build=${NLCS_FUZZ_BUILD:-build-fuzz}

# -O1 without -DNDEBUG: assert() and Eigen's bounds checks stay on.
cmake -S . -B "$build" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DNLCS_FUZZ=ON -DNLCS_BUILD_TESTS=OFF -DNLCS_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" >/dev/null
cmake --build "$build" --target "${targets[@]}"

work=$(mktemp -d)
# The targets' scratch files, in memory when /dev/shm is there; removed
# with the corpus copies even after a finding aborted a target.
scratch=$(mktemp -d /dev/shm/nlcs-fuzz.XXXXXX 2>/dev/null || mktemp -d)
trap 'rm -rf "$work" "$scratch"' EXIT
export NLCS_FUZZ_SCRATCH=$scratch
findings="$build/findings"
logs="$build/fuzz-logs"
mkdir -p "$findings" "$logs"
# Leaks are findings too; a UBSan report stops the run like an ASan one.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

passed=0
failed=0
printf '%-14s %10s %8s %8s %8s  %s\n' target execs exec/s cov corpus result
for t in "${targets[@]}"; do
  corpus="$work/$t"
  mkdir -p "$corpus"
  cp fuzz/corpus/"$t"/* "$corpus"/
  dict=()
  [ -f "fuzz/$t.dict" ] && dict=("-dict=fuzz/$t.dict")
  log="$logs/$t.log"
  # -timeout: one input past 10 s is a hang; -rss_limit_mb: past 2 GiB (and
  # any single allocation that large) an out-of-memory. Inputs grow up to
  # the largest seed (libFuzzer's default -max_len).
  set +e
  "$build/fuzz/$t" "$corpus" "${dict[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$findings/$t-" ${NLCS_FUZZ_ARGS:-} \
    >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  size=$(grep -o 'corp: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)  # inputs in the final corpus
  if [ $rc -eq 0 ]; then
    result=ok
    passed=$((passed + 1))
  else
    result="FAILED (exit $rc; log $log, reproducer in $findings/)"
    failed=$((failed + 1))
    grep -m1 -E 'ERROR: (AddressSanitizer|libFuzzer)|runtime error|nlcs fuzz finding' "$log" >&2 || tail -5 "$log" >&2
  fi
  printf '%-14s %10s %8s %8s %8s  %s\n' "$t" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${size:-?}" "$result"
done
echo "fuzz: $passed passed, $failed failed"
[ $failed -eq 0 ]
