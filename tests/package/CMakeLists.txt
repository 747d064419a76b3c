# A project outside nlcs, built against an installed nlcs (tests/cli/package.sh):
#   cmake -S tests/package -B B -DCMAKE_PREFIX_PATH=PREFIX && cmake --build B
cmake_minimum_required(VERSION 3.25)
# C CXX (a C++ program; HDF5 is found through C), CXX (refused in one
# line), or C (a DM plugin, which needs only the ABI header).
set(NLCS_CONSUMER_LANGUAGES C CXX CACHE STRING "C CXX, CXX or C")
project(nlcs_consumer LANGUAGES ${NLCS_CONSUMER_LANGUAGES})

# NLCS_VERSION_WANTED: a version to ask for (the test asks for one that must be refused).
find_package(nlcs ${NLCS_VERSION_WANTED} CONFIG REQUIRED)
message(STATUS "nlcs ${nlcs_VERSION} from ${nlcs_DIR}")

if(NLCS_CONSUMER_LANGUAGES STREQUAL "C")
  file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/abi.c
       CONTENT "#include \"hw/dm_plugin_abi.h\"\nint nlcs_consumer_abi_version(void) { return NLCS_DM_ABI_VERSION; }\n")
  add_library(consumer_abi MODULE ${CMAKE_CURRENT_BINARY_DIR}/abi.c)
  target_link_libraries(consumer_abi PRIVATE nlcs::dm_plugin_abi)
  set_target_properties(consumer_abi PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  return()
endif()

# main.cc compiled once with one layer's usage requirements (nlcs::pipeline
# and what it links, transitively), then linked against that layer alone and
# against everything (nlcs::nlcs).
add_library(consumer_main OBJECT main.cc)
target_link_libraries(consumer_main PRIVATE nlcs::pipeline)
target_compile_definitions(consumer_main PRIVATE NLCS_SCENES_DIR="${nlcs_SCENES_DIR}"
                           NLCS_PACKAGE_VERSION="${nlcs_VERSION}")
add_executable(nlcs_consumer $<TARGET_OBJECTS:consumer_main>)
target_link_libraries(nlcs_consumer PRIVATE nlcs::nlcs)
add_executable(nlcs_consumer_pipeline $<TARGET_OBJECTS:consumer_main>)
target_link_libraries(nlcs_consumer_pipeline PRIVATE nlcs::pipeline)

# Every installed header, in one translation unit, with nlcs::nlcs's include
# folders: a public header that includes a file the package lacks fails here.
get_target_property(include_dir nlcs::core INTERFACE_INCLUDE_DIRECTORIES)
file(GLOB_RECURSE headers RELATIVE ${include_dir} ${include_dir}/*.h)
list(LENGTH headers num_headers)
if(num_headers LESS 20)
  message(FATAL_ERROR "only ${num_headers} headers under ${include_dir}, nlcs::core's include folder")
endif()
list(SORT headers)
list(TRANSFORM headers REPLACE "(.+)" "#include \"\\1\"")
list(JOIN headers "\n" headers)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/all_headers.cc CONTENT "${headers}\n")
add_library(consumer_headers OBJECT ${CMAKE_CURRENT_BINARY_DIR}/all_headers.cc)
target_link_libraries(consumer_headers PRIVATE nlcs::nlcs)
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/all_headers.cc PROPERTIES COMPILE_OPTIONS -O0)
