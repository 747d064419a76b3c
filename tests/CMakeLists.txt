# Tests in tiers, each a CTest label: unit, physics, badinput, cli.
include(${doctest_DIR}/doctest.cmake)

add_library(nlcs_test_main OBJECT test_main.cc)
target_link_libraries(nlcs_test_main PUBLIC nlcs::optics doctest::doctest)

# nlcs_add_test(<name> LABEL <tier> SOURCES <files...> [LIBS <targets...>] [COST <n>])
# One executable per suite; each TEST_CASE becomes its own CTest test. COST
# (CTest's scheduling weight) starts a suite of long tests first under -j, so
# that no long test is left running alone at the end.
function(nlcs_add_test name)
  cmake_parse_arguments(ARG "" "LABEL;COST" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:nlcs_test_main>)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE nlcs::optics doctest::doctest ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  doctest_discover_tests(${name} TEST_PREFIX "${ARG_LABEL}:" PROPERTIES LABELS ${ARG_LABEL} COST ${ARG_COST}
                         ADD_LABELS 0)
endfunction()

nlcs_add_test(unit_tests LABEL unit SOURCES
  unit/core_test.cc unit/grid_test.cc unit/fft_test.cc unit/abcd_test.cc unit/zernike_test.cc
  unit/propagator_test.cc unit/scene_test.cc unit/dm_test.cc unit/h5_test.cc unit/unwrap_test.cc
  unit/png_test.cc unit/svg_plot_test.cc unit/gs_kernels_test.cc unit/band_basis_test.cc unit/fits_test.cc unit/stretch_test.cc
  unit/rules_test.cc unit/sensor_test.cc unit/progress_test.cc unit/result_test.cc unit/json_test.cc
  unit/optimize_text_test.cc unit/html_test.cc
  LIBS nlcs::design nlcs::sim nlcs::io nlcs::retrieval nlcs::sensor)
# The layer rules of DESIGN.md on every include and every layer's links (issue 15, item 5).
add_test(NAME unit:layers
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/unit/layers_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(unit:layers PROPERTIES LABELS unit)
nlcs_add_test(physics_tests LABEL physics SOURCES
  physics/fresnel_test.cc physics/fraunhofer_test.cc physics/gaussian_test.cc
  physics/lens_equivalence_test.cc physics/slab_test.cc physics/turbulence_test.cc
  physics/simulator_test.cc physics/retrieval_test.cc
  LIBS nlcs::sim nlcs::retrieval COST 20)
nlcs_add_test(calibration_tests LABEL physics SOURCES physics/calibration_test.cc
  LIBS nlcs::calib nlcs::sim nlcs::scene COST 15)
nlcs_add_test(badinput_tests LABEL badinput SOURCES
  badinput/library_input_test.cc badinput/scene_files_test.cc LIBS nlcs::scene)
# What the fuzz targets found (fuzz/, docs/fuzzing.md), as regression tests.
nlcs_add_test(fuzz_regression_tests LABEL badinput SOURCES badinput/fuzz_regressions_test.cc
  LIBS nlcs::hw nlcs::io nlcs::scene nlcs_fuzz_util)
# Interaction and control matrices (issue 6, item 3).
nlcs_add_test(imat_physics_tests LABEL physics SOURCES physics/imat_test.cc LIBS nlcs::calib nlcs::sim COST 30)
nlcs_add_test(imat_badinput_tests LABEL badinput SOURCES badinput/imat_input_test.cc LIBS nlcs::calib nlcs::sim)

# The sensor layer on the lab scene: calibrated rotation and shift undone, float L-BFGS (issue 15).
nlcs_add_test(sensor_physics_tests LABEL physics SOURCES physics/sensor_test.cc
  LIBS nlcs::calib nlcs::sensor nlcs::sim COST 25)

# The likelihood misfit: its gradient, the stretch's counts, a noisy retrieval (issue 22, item 1).
nlcs_add_test(likelihood_tests LABEL physics SOURCES physics/likelihood_test.cc
  LIBS nlcs::sensor nlcs::sim COST 20)

# The Cramer-Rao bound of the likelihood's forward model (issue 22, item 2).
nlcs_add_test(bound_tests LABEL physics SOURCES physics/bound_test.cc LIBS nlcs::pipeline COST 10)
nlcs_add_test(bound_badinput_tests LABEL badinput SOURCES badinput/bound_input_test.cc LIBS nlcs::pipeline)

# Closed loop (issue 7, item 1).
nlcs_add_test(loop_tests LABEL physics SOURCES physics/loop_test.cc LIBS nlcs::control nlcs::calib nlcs::sim COST 40)
# The real-time reconstructor (issue 7): its own program, because it counts
# every allocation (a replaced global operator new).
nlcs_add_test(realtime_tests LABEL physics SOURCES physics/realtime_test.cc LIBS nlcs::sensor nlcs::sim)

# Hardware layer and crash-safe acquisition (issue 6, item 4).
# OpenMP: the test runs the simulated camera on 1, 2 and 3 threads.
find_package(OpenMP REQUIRED)
nlcs_add_test(hw_unit_tests LABEL unit SOURCES unit/hw_test.cc LIBS nlcs::hw_simulated OpenMP::OpenMP_CXX)
nlcs_add_test(hw_badinput_tests LABEL badinput SOURCES badinput/hw_input_test.cc LIBS nlcs::hw_simulated nlcs::hw_aravis)
# Damaged files: checksums, ADC ranges, NaN truth, plan vs read-back (issue 16).
find_package(ZLIB REQUIRED)
nlcs_add_test(io_badinput_tests LABEL badinput SOURCES badinput/io_input_test.cc LIBS nlcs::io ZLIB::ZLIB)

# CLI end-to-end: run the real binary and check its output and exit status.
add_test(NAME cli:channels-default
         COMMAND ${CMAKE_COMMAND} -DNLCS=$<TARGET_FILE:nlcs>
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/channels_default.cmake)
add_test(NAME cli:bad-arguments
         COMMAND ${CMAKE_COMMAND} -DNLCS=$<TARGET_FILE:nlcs>
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/bad_arguments.cmake)
add_test(NAME cli:design
         COMMAND ${CMAKE_COMMAND} -DNLCS=$<TARGET_FILE:nlcs> -DSRC=${PROJECT_SOURCE_DIR}
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli-design -DPYTHON=/usr/bin/python3
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/design.cmake)
add_test(NAME cli:simulate
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/simulate.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-simulate)
add_executable(nlcs_run_to_fits cli/run_to_fits.cc)  # a dataset frame as FITS lab frames
target_link_libraries(nlcs_run_to_fits PRIVATE nlcs::io)
add_test(NAME cli:retrieve
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/retrieve.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-retrieve
                 $<TARGET_FILE:nlcs_run_to_fits>)
# FITS output and cube / section input, checked with astropy (issue 19, item 1).
add_test(NAME cli:fits-out
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/fits_out.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-fits-out
                 $<TARGET_FILE:nlcs_run_to_fits>)
set_tests_properties(cli:fits-out PROPERTIES LABELS cli COST 15)
set_tests_properties(cli:channels-default cli:bad-arguments cli:design cli:simulate cli:retrieve
                     PROPERTIES LABELS cli)
# Progress off and on a terminal, and --quiet (issue 17, item 3).
add_test(NAME cli:progress
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/progress.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-progress)
set_tests_properties(cli:progress PROPERTIES LABELS cli)

# Acquisition CLI: faults, SIGKILL, --resume, replay (issue 6, items 4 and 5).
add_test(NAME cli:acquire
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/acquire.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-acquire)
add_test(NAME cli:fits-calibration
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/fits_calibration.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-fits-calibration)
set_tests_properties(cli:acquire cli:fits-calibration PROPERTIES LABELS cli)
# The Aravis camera against Aravis's GigE Vision simulator on 127.0.0.1 (issue
# 17, item 4); exit 77 = skipped without the simulator or without Aravis. The
# simulator holds UDP port 3956: one such test at a time.
add_test(NAME cli:aravis
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/aravis.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-aravis)
set_tests_properties(cli:aravis PROPERTIES LABELS cli SKIP_RETURN_CODE 77 COST 55
                     RESOURCE_LOCK gige_vision_port)

# Interaction-matrix CLI (issue 6, item 3).
add_test(NAME cli:imat
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/imat.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-imat)
set_tests_properties(cli:imat PROPERTIES LABELS cli)
add_test(NAME cli:calibrate
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/calibrate.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-calibrate)
set_tests_properties(cli:calibrate PROPERTIES LABELS cli)
# `nlcs info` on every kind of file, --json, and the refusals; no silent overwrite (issue 19, items 3, 8).
add_test(NAME cli:info
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/info.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-info)
add_test(NAME cli:overwrite
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/overwrite.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-overwrite)
set_tests_properties(cli:info cli:overwrite PROPERTIES LABELS cli)
# The Cramer-Rao bound of the paper's scene (issue 22, item 2).
add_test(NAME cli:bound
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/bound.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-bound)
set_tests_properties(cli:bound PROPERTIES LABELS cli)
# The HTML report in headless Chromium (issue 19, item 5); exit 77 = skipped without chromium.
add_test(NAME cli:report
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/report.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-report)
set_tests_properties(cli:report PROPERTIES LABELS cli SKIP_RETURN_CODE 77 COST 50)
# Every kind of file against the tables of docs/hdf5-schema.md, both ways;
# default plot, axes, dimension scales, units (issue 19, item 2).
add_test(NAME cli:schema
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/schema.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-schema)
set_tests_properties(cli:schema PROPERTIES LABELS cli COST 15)

# Every writer onto a full file system (issue 16): mounts its own tmpfs
# (root); exit 77 = skipped when it cannot.
add_test(NAME cli:enospc
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/enospc.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-enospc
                 $<TARGET_FILE:nlcs_run_to_fits>)
set_tests_properties(cli:enospc PROPERTIES LABELS cli SKIP_RETURN_CODE 77 COST 30)
# Damaged files: flipped bytes, NaN truth, impossible ADU, read-back off the plan, truncation.
add_test(NAME cli:damaged
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/damaged.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-damaged)
set_tests_properties(cli:damaged PROPERTIES LABELS cli COST 20)

# Closed-loop CLI (issue 7).
add_test(NAME cli:loop
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/loop.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-loop)
set_tests_properties(cli:loop PROPERTIES LABELS cli)
# Measured seconds (Release) as scheduling weights: the longest start first.
set_tests_properties(cli:loop PROPERTIES COST 45)
set_tests_properties(cli:calibrate PROPERTIES COST 35)
set_tests_properties(cli:retrieve cli:acquire cli:simulate PROPERTIES COST 22)
set_tests_properties(cli:imat cli:fits-calibration PROPERTIES COST 10)

# Resource checks and the estimates behind them (issue 16, item 3).
nlcs_add_test(resources_tests LABEL unit SOURCES unit/resources_test.cc LIBS nlcs::pipeline nlcs::sim)
# The result file holds what the solver saw (issue 19, item 7).
nlcs_add_test(solver_input_tests LABEL unit SOURCES unit/solver_input_test.cc LIBS nlcs::pipeline nlcs::sim)

# Reproducibility: every command twice, the same bytes (issue 16, item 7).
add_test(NAME cli:determinism
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/determinism.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-determinism)
set_tests_properties(cli:determinism PROPERTIES LABELS cli COST 40)

# The DM plugin ABI (issue 17, item 5): nlcs's simulated DM as a plugin, and
# a plain-C plugin built four ways (working, a missing symbol, another ABI
# version, a failing apply).
foreach(pair "nlcs_test_dm:" "nlcs_test_dm_missing:MISSING_SYMBOL" "nlcs_test_dm_version:WRONG_VERSION"
             "nlcs_test_dm_apply:FAILING_APPLY")
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 target)
  list(LENGTH pair n)
  set(variant "")
  if(n GREATER 1)
    list(GET pair 1 variant)
  endif()
  add_library(${target} MODULE plugins/test_dm.c)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF PREFIX "lib"
                        LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/plugins")
  if(NOT variant STREQUAL "")
    target_compile_definitions(${target} PRIVATE TEST_DM_${variant})
  endif()
endforeach()
# The worked shim of docs/dm-plugin.md, cut from the page as printed and
# built over a stand-in for its vendor SDK (tests/plugins/acme/acme_dm.h).
file(READ ${PROJECT_SOURCE_DIR}/docs/dm-plugin.md nlcs_dm_doc)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/dm-plugin.md)
string(FIND "${nlcs_dm_doc}" "```c\n/* acme_shim.c" nlcs_shim_begin)
if(nlcs_shim_begin LESS 0)
  message(FATAL_ERROR "docs/dm-plugin.md: the worked shim (```c /* acme_shim.c ...) is missing")
endif()
math(EXPR nlcs_shim_begin "${nlcs_shim_begin} + 5")
string(SUBSTRING "${nlcs_dm_doc}" ${nlcs_shim_begin} -1 nlcs_shim)
string(FIND "${nlcs_shim}" "\n```" nlcs_shim_end)
string(SUBSTRING "${nlcs_shim}" 0 ${nlcs_shim_end} nlcs_shim)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/plugins/acme_shim.c CONTENT "${nlcs_shim}\n" @ONLY)
add_library(nlcs_test_dm_acme MODULE ${CMAKE_CURRENT_BINARY_DIR}/plugins/acme_shim.c)
target_include_directories(nlcs_test_dm_acme PRIVATE ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/plugins/acme)
target_link_libraries(nlcs_test_dm_acme PRIVATE m)
set_target_properties(nlcs_test_dm_acme PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/plugins")
set(nlcs_dm_plugin_paths
  NLCS_ACME_DM_PLUGIN="$<TARGET_FILE:nlcs_test_dm_acme>"
  NLCS_SIMULATED_DM_PLUGIN="$<TARGET_FILE:nlcs_hw_simulated_dm>"
  NLCS_TEST_DM_PLUGIN="$<TARGET_FILE:nlcs_test_dm>"
  NLCS_TEST_DM_MISSING="$<TARGET_FILE:nlcs_test_dm_missing>"
  NLCS_TEST_DM_VERSION="$<TARGET_FILE:nlcs_test_dm_version>"
  NLCS_TEST_DM_APPLY="$<TARGET_FILE:nlcs_test_dm_apply>")
nlcs_add_test(dm_plugin_unit_tests LABEL unit SOURCES unit/dm_plugin_test.cc LIBS nlcs::hw_simulated)
nlcs_add_test(dm_plugin_badinput_tests LABEL badinput SOURCES badinput/dm_plugin_input_test.cc LIBS nlcs::hw_simulated)
foreach(suite dm_plugin_unit_tests dm_plugin_badinput_tests)
  target_compile_definitions(${suite} PRIVATE ${nlcs_dm_plugin_paths})
  add_dependencies(${suite} nlcs_hw_simulated_dm nlcs_test_dm nlcs_test_dm_missing nlcs_test_dm_version
                   nlcs_test_dm_apply nlcs_test_dm_acme)
endforeach()
add_test(NAME cli:dm-plugin
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/dm_plugin.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-dm-plugin
                 $<TARGET_FILE:nlcs_hw_simulated_dm> $<TARGET_FILE_DIR:nlcs_test_dm>)
set_tests_properties(cli:dm-plugin PROPERTIES LABELS cli COST 10)

# nlcs as an installed package (issue 18, item 4): cmake --install into the
# test's folder, the outside project tests/package built with find_package and
# with pkg-config, run; the same compiler and sanitizer flags as this build.
set(nlcs_consumer_flags "")
if(NLCS_SANITIZE)
  set(nlcs_consumer_flags "-fsanitize=address,undefined")
endif()
add_test(NAME cli:package
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/package.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/cli-package ${CMAKE_COMMAND} "${CMAKE_GENERATOR}"
                 ${CMAKE_C_COMPILER} ${CMAKE_CXX_COMPILER} "${nlcs_consumer_flags}")
set_tests_properties(cli:package PROPERTIES LABELS cli COST 50)

# The CLI's FFT wisdom store (optics/fft.h) lives in the build tree, never in
# the user's ~/.cache (every add_test above; the doctest suites open none).
get_property(nlcs_command_tests DIRECTORY PROPERTY TESTS)
set_property(TEST ${nlcs_command_tests} APPEND PROPERTY ENVIRONMENT
             "NLCS_FFTW_WISDOM=${CMAKE_CURRENT_BINARY_DIR}/fftw-wisdom")


# Studies (issue 20): the study file and its points, bad studies with
# file:line:column; `nlcs sweep` in turn, with --jobs 2 and under mpirun -np 2
# giving the same rows, resumed after a killed worker (exit 77 skips the MPI
# part only when nlcs is built without MPI).
nlcs_add_test(sweep_unit_tests LABEL unit SOURCES unit/sweep_test.cc LIBS nlcs::sweep)
add_test(NAME cli:sweep
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/sweep.sh $<TARGET_FILE:nlcs>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-sweep)
set_tests_properties(cli:sweep PROPERTIES LABELS cli SKIP_RETURN_CODE 77 COST 30)
