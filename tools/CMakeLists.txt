# tools: the `nlcs` command line; only main() and argument handling live here.
# Version and git commit, baked into every output's provenance, looked up at
# every build (cmake/version.cmake says why).
set(NLCS_VERSION_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/tools/version.h)
add_custom_target(nlcs_version_header
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DPROJECT_VERSION=${PROJECT_VERSION}
          -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/version.h.in -DOUTPUT=${NLCS_VERSION_HEADER}
          -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${NLCS_VERSION_HEADER}
  COMMENT "Looking up the git commit for tools/version.h"
  VERBATIM)
add_executable(nlcs nlcs_main.cc acquire_command.cc arguments.cc bound_command.cc channels_command.cc design_command.cc imat_command.cc info_command.cc
  report_command.cc retrieve_command.cc simulate_command.cc calibrate_command.cc loop_command.cc sweep_command.cc)
target_include_directories(nlcs PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_dependencies(nlcs nlcs_version_header)
target_link_libraries(nlcs PRIVATE nlcs::sweep nlcs::control nlcs::hw_simulated nlcs::hw_aravis nlcs::hw nlcs::calib nlcs::pipeline nlcs::sim nlcs::io nlcs::design nlcs::scene nlcs::optics
                                   Boost::program_options)
