# libFuzzer targets, one per reader of untrusted input (docs/fuzzing.md).
# Built only with NLCS_FUZZ=ON (clang); fuzz/run.sh configures, builds and runs them.
add_library(nlcs_fuzz_util STATIC fuzz_util.cc h5_tree.cc h5_baselines.cc)
target_link_libraries(nlcs_fuzz_util PUBLIC nlcs::io)

add_custom_target(nlcs_fuzzers)
# nlcs_add_fuzzer(<name> <libraries...>): fuzz/<name>.cc defines LLVMFuzzerTestOneInput.
function(nlcs_add_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE nlcs_fuzz_util ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(nlcs_fuzzers ${name})
endfunction()

nlcs_add_fuzzer(fuzz_scene nlcs::scene)
nlcs_add_fuzzer(fuzz_units nlcs::scene)
nlcs_add_fuzzer(fuzz_run nlcs::io)
nlcs_add_fuzzer(fuzz_pokes nlcs::io nlcs::hw)
nlcs_add_fuzzer(fuzz_imat nlcs::io)
nlcs_add_fuzzer(fuzz_fits nlcs::io)
nlcs_add_fuzzer(fuzz_manifest nlcs::hw)
