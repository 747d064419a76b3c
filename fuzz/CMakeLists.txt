# Fuzz targets, one per reader of untrusted input (docs/fuzzing.md).
# NLCS_FUZZ=ON (clang): libFuzzer executables; fuzz/run.sh configures, builds
# and runs them. Otherwise, with the tests: each target without libFuzzer
# (replay_main.cc) replays its seed corpus, reproducers of fixed findings
# included, as a badinput test.
add_library(nlcs_fuzz_util STATIC fuzz_util.cc h5_tree.cc h5_baselines.cc)
target_link_libraries(nlcs_fuzz_util PUBLIC nlcs::io)

add_custom_target(nlcs_fuzzers)
# nlcs_add_fuzzer(<name> <libraries...>): fuzz/<name>.cc defines LLVMFuzzerTestOneInput.
function(nlcs_add_fuzzer name)
  if(NLCS_FUZZ)
    add_executable(${name} ${name}.cc)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(nlcs_fuzzers ${name})
    set(exe ${name})
  else()
    set(exe ${name}_replay)
    add_executable(${exe} ${name}.cc replay_main.cc)
    add_test(NAME badinput:fuzz-corpus-${name} COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    # Scratch files in the build folder: a finding that aborts leaves them there, not in /dev/shm.
    set_tests_properties(badinput:fuzz-corpus-${name} PROPERTIES LABELS badinput
                         ENVIRONMENT NLCS_FUZZ_SCRATCH=${CMAKE_CURRENT_BINARY_DIR})
  endif()
  target_link_libraries(${exe} PRIVATE nlcs_fuzz_util ${ARGN})
endfunction()

nlcs_add_fuzzer(fuzz_scene nlcs::scene)
nlcs_add_fuzzer(fuzz_units nlcs::scene)
nlcs_add_fuzzer(fuzz_run nlcs::io)
nlcs_add_fuzzer(fuzz_pokes nlcs::io nlcs::hw)
nlcs_add_fuzzer(fuzz_imat nlcs::io)
nlcs_add_fuzzer(fuzz_fits nlcs::io)
nlcs_add_fuzzer(fuzz_manifest nlcs::hw)
