cmake_minimum_required(VERSION 3.25)
project(nlcs VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the physics tests propagate 2048^2 fields.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(NLCS_BUILD_TESTS "Build the doctest suites" ON)
option(NLCS_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(NLCS_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(NLCS_FUZZ "Build the libFuzzer targets in fuzz/ (clang; its own build folder, see fuzz/run.sh)" OFF)
option(NLCS_BUILD_PYTHON "Build the Python module `import nlcs` (python/) when pybind11 is found" ON)
if(NLCS_BUILD_PYTHON)
  # The layers' static libraries are linked into the module, a shared object.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_compile_options(-Wall -Wextra -Wpedantic)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports std::string concatenation as overlapping memcpy (GCC bug 105329).
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wno-restrict>)
endif()
if(NLCS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(NLCS_SANITIZED)  # tests may trim repetitions, never checks
endif()
if(NLCS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "NLCS_FUZZ needs clang (libFuzzer): configure a build folder of its own with "
                        "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++, as fuzz/run.sh does")
  endif()
  # The library is instrumented for coverage and checked by ASan + UBSan;
  # only the fuzz targets link libFuzzer itself (fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(NLCS_SANITIZED)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3>=3.3 fftw3f>=3.3)
pkg_check_modules(CFITSIO REQUIRED IMPORTED_TARGET cfitsio>=3.4)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(tomlplusplus 3 REQUIRED)
find_package(NLopt 2.7 REQUIRED)
find_package(HDF5 1.10 REQUIRED COMPONENTS C HL)  # HL: dimension scales (H5DS, io/h5.cc)

add_subdirectory(core)
add_subdirectory(optics)
add_subdirectory(scene)
add_subdirectory(design)
add_subdirectory(sim)
add_subdirectory(io)
add_subdirectory(hw)
add_subdirectory(retrieval)
add_subdirectory(sensor)
add_subdirectory(pipeline)
add_subdirectory(calib)
add_subdirectory(control)
add_subdirectory(tools)
include(cmake/install.cmake)  # cmake --install, find_package(nlcs), nlcs.pc (docs/package.md)

if(NLCS_BUILD_TESTS)
  enable_testing()
  find_package(doctest 2.4 REQUIRED)
  add_subdirectory(tests)
endif()

# The Python module, for Debian's interpreter (/usr/bin/python3: numpy, h5py, pytest) unless
# -DPython_EXECUTABLE says otherwise.
if(NLCS_BUILD_PYTHON AND NOT NLCS_FUZZ)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python 3 COMPONENTS Interpreter Development.Module)
  if(Python_FOUND)
    find_package(pybind11 2.6 CONFIG)
  endif()
  if(Python_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "nlcs: the Python module is not built (needs pybind11-dev and python3-dev; tools/install-deps.sh)")
  endif()
endif()
if(NLCS_FUZZ OR NLCS_BUILD_TESTS)
  add_subdirectory(fuzz)  # libFuzzer targets, or their seed corpora replayed as tests
endif()
if(NLCS_BUILD_BENCH)
  find_package(benchmark 1.7 REQUIRED)
  add_subdirectory(bench)
endif()
