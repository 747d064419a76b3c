# `cmake --install build --prefix P` and the package it leaves (docs/package.md):
#   P/lib/libnlcs_<layer>.a                 every library layer (static, as built)
#   P/include/nlcs/<layer>/*.h              their public headers (not internal/)
#   P/bin/nlcs                              the command line
#   P/lib/nlcs/plugins/libnlcs_simulated_dm.so   the simulated DM as a DM plugin
#   P/lib/cmake/nlcs/                       find_package(nlcs CONFIG): nlcs::nlcs, nlcs::<layer>
#   P/lib/pkgconfig/nlcs.pc                 pkg-config --cflags --libs nlcs
#   P/share/nlcs/scenes/                    the shipped scenes
#   P/share/doc/nlcs/                       README.md and docs/
# Included from the top-level CMakeLists.txt once every layer is defined.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The library layers, each above every layer it links: the order a static
# link line needs, and nlcs.pc's Libs. Checked below against the targets.
set(NLCS_LIBRARY_TARGETS
  nlcs_sweep nlcs_control nlcs_calib nlcs_pipeline nlcs_hw_aravis nlcs_hw_simulated nlcs_hw
  nlcs_sensor nlcs_retrieval nlcs_io nlcs_sim nlcs_design nlcs_scene nlcs_optics nlcs_core)

# Every library of a layer folder must be in the list (a new layer or back end
# is installed, or the configure says so), and below everything that links it.
get_property(nlcs_folders DIRECTORY ${PROJECT_SOURCE_DIR} PROPERTY SUBDIRECTORIES)
foreach(folder IN LISTS nlcs_folders)
  get_filename_component(name ${folder} NAME)
  if(name MATCHES "^(tools|tests|fuzz|bench|python)$")
    continue()
  endif()
  get_property(targets DIRECTORY ${folder} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(type ${target} TYPE)
    if(type MATCHES "^(STATIC|SHARED)_LIBRARY$" AND NOT target IN_LIST NLCS_LIBRARY_TARGETS)
      message(FATAL_ERROR "cmake/install.cmake: library ${target} (${name}/) is not in NLCS_LIBRARY_TARGETS; "
                          "add it there, above the layers it links")
    endif()
  endforeach()
endforeach()
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)
  list(FIND NLCS_LIBRARY_TARGETS ${target} position)
  get_target_property(links ${target} LINK_LIBRARIES)
  foreach(link IN LISTS links)
    if(link MATCHES "^nlcs::(.+)$")
      list(FIND NLCS_LIBRARY_TARGETS nlcs_${CMAKE_MATCH_1} linked)
      if(linked LESS_EQUAL position)
        message(FATAL_ERROR "cmake/install.cmake: ${target} links ${link}, which NLCS_LIBRARY_TARGETS lists "
                            "above it; move nlcs_${CMAKE_MATCH_1} below ${target}")
      endif()
    endif()
  endforeach()
endforeach()

# nlcs::<layer> for nlcs_<layer>; nlcs::nlcs is every layer.
add_library(nlcs_all INTERFACE)
add_library(nlcs::nlcs ALIAS nlcs_all)
target_link_libraries(nlcs_all INTERFACE ${NLCS_LIBRARY_TARGETS})
set_target_properties(nlcs_all PROPERTIES EXPORT_NAME nlcs)
# A DM plugin needs only the ABI header (C99, no library): nlcs::dm_plugin_abi.
add_library(nlcs_dm_plugin_abi INTERFACE)
add_library(nlcs::dm_plugin_abi ALIAS nlcs_dm_plugin_abi)
target_include_directories(nlcs_dm_plugin_abi INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
set_target_properties(nlcs_dm_plugin_abi PROPERTIES EXPORT_NAME dm_plugin_abi)
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)
  string(REGEX REPLACE "^nlcs_" "" layer ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${layer})
endforeach()
set_target_properties(nlcs PROPERTIES EXPORT_NAME cli)
set_target_properties(nlcs_hw_simulated_dm PROPERTIES EXPORT_NAME simulated_dm_plugin)

set(NLCS_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/nlcs)
set(NLCS_INSTALL_PLUGINDIR ${CMAKE_INSTALL_LIBDIR}/nlcs/plugins)
set(NLCS_INSTALL_SCENESDIR ${CMAKE_INSTALL_DATADIR}/nlcs/scenes)
# The sources include each other as "optics/grid.h": a consumer does the same
# with include/nlcs on its path.
install(TARGETS ${NLCS_LIBRARY_TARGETS} nlcs_all nlcs_dm_plugin_abi nlcs
  EXPORT nlcsTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/nlcs)
# The plugin is loaded at run time, never linked: its own folder.
install(TARGETS nlcs_hw_simulated_dm EXPORT nlcsTargets LIBRARY DESTINATION ${NLCS_INSTALL_PLUGINDIR})

# nlcs_install_rpath(<target> <destination>): the installed <target>, in
# <destination> under the prefix, finds the nlcs libraries of lib/ (shared
# ones, in a build with -DBUILD_SHARED_LIBS=ON) through a RUNPATH relative to
# itself ($ORIGIN/../lib for bin/), so that it runs without LD_LIBRARY_PATH
# wherever the prefix is moved; the build tree's RPATH is never installed.
# tests/cli/package.sh checks both.
function(nlcs_install_rpath target destination)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}" OR IS_ABSOLUTE "${destination}")
    set_target_properties(${target} PROPERTIES INSTALL_RPATH "${CMAKE_INSTALL_FULL_LIBDIR}")
    return()
  endif()
  file(RELATIVE_PATH to_lib "/${destination}" "/${CMAKE_INSTALL_LIBDIR}")
  string(REGEX REPLACE "/$" "" to_lib "${to_lib}")  # CMake gives "../../" upwards
  if(to_lib STREQUAL "")
    set_target_properties(${target} PROPERTIES INSTALL_RPATH "$ORIGIN")
  else()
    set_target_properties(${target} PROPERTIES INSTALL_RPATH "$ORIGIN/${to_lib}")
  endif()
endfunction()
nlcs_install_rpath(nlcs ${CMAKE_INSTALL_BINDIR})
nlcs_install_rpath(nlcs_hw_simulated_dm ${NLCS_INSTALL_PLUGINDIR})
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)
  nlcs_install_rpath(${target} ${CMAKE_INSTALL_LIBDIR})
endforeach()
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)
  string(REGEX REPLACE "^nlcs_([a-z]+).*" "\\1" folder ${target})
  list(APPEND nlcs_header_folders ${folder})
endforeach()
list(REMOVE_DUPLICATES nlcs_header_folders)
foreach(folder IN LISTS nlcs_header_folders)
  # internal/ is the layer's own (STYLE.md habit 1); plugins/ holds sources only.
  install(DIRECTORY ${folder}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/nlcs/${folder}
          FILES_MATCHING PATTERN "*.h" PATTERN "internal" EXCLUDE PATTERN "plugins" EXCLUDE)
endforeach()
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs DESTINATION ${CMAKE_INSTALL_DOCDIR})  # README's links stay valid
install(DIRECTORY scenes/ DESTINATION ${NLCS_INSTALL_SCENESDIR})

# The Python module (python/, NLCS_BUILD_PYTHON) installs its own files from
# python/CMakeLists.txt: the extension and its .pyi stubs in
# NLCS_INSTALL_PYTHONDIR (lib/python3/dist-packages); it is not a CMake target
# a consumer links, so it is not exported.

# find_package(nlcs CONFIG): the targets, the dependencies they need found
# again (cmake/nlcsConfig.cmake.in), a version file.
install(EXPORT nlcsTargets NAMESPACE nlcs:: DESTINATION ${NLCS_INSTALL_CMAKEDIR})
get_target_property(nlcs_aravis_links nlcs_hw_aravis LINK_LIBRARIES)
if("PkgConfig::ARAVIS" IN_LIST nlcs_aravis_links)  # hw/CMakeLists.txt found Aravis
  set(NLCS_WITH_ARAVIS ON)
else()
  set(NLCS_WITH_ARAVIS OFF)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/nlcsConfig.cmake.in
  ${PROJECT_BINARY_DIR}/package/nlcsConfig.cmake
  INSTALL_DESTINATION ${NLCS_INSTALL_CMAKEDIR}
  PATH_VARS NLCS_INSTALL_SCENESDIR NLCS_INSTALL_PLUGINDIR CMAKE_INSTALL_DOCDIR)
# 0.x: a minor version may break the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/nlcsConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/nlcsConfig.cmake ${PROJECT_BINARY_DIR}/package/nlcsConfigVersion.cmake
        DESTINATION ${NLCS_INSTALL_CMAKEDIR})

# nlcs.pc, relocatable (${pcfiledir}): the libraries are static, so what they
# link (the pkg-config modules and the plain libraries of the targets) is in
# Requires and Libs, where `pkg-config --libs nlcs` finds it.
set(NLCS_PC_REQUIRES "eigen3 >= 3.4, fftw3 >= 3.3, fftw3f >= 3.3, cfitsio >= 3.4, nlopt >= 2.7, tomlplusplus >= 3, nlohmann_json >= 3, hdf5, libpng, zlib")
if(NLCS_WITH_ARAVIS)
  string(APPEND NLCS_PC_REQUIRES ", aravis-0.8 >= 0.8")
endif()
if(NLCS_WITH_MPI)  # nlcs_sweep calls MPI
  string(APPEND NLCS_PC_REQUIRES ", mpi-cxx")
endif()
set(NLCS_PC_LIBS "-L\${libdir}")
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)
  string(APPEND NLCS_PC_LIBS " -l${target}")
endforeach()
# HDF5's high-level library (dimension scales) has no pkg-config module of its own.
get_filename_component(_nlcs_hdf5_hl "${HDF5_C_LIBRARY_hdf5_hl}" NAME_WE)
string(REGEX REPLACE "^lib" "" _nlcs_hdf5_hl "${_nlcs_hdf5_hl}")
string(APPEND NLCS_PC_LIBS " -l${_nlcs_hdf5_hl}")
string(APPEND NLCS_PC_LIBS " -lfftw3_threads -lfftw3f_threads -l${CMAKE_DL_LIBS} -fopenmp -pthread")
set(nlcs_definitions "")
foreach(target IN LISTS NLCS_LIBRARY_TARGETS)  # what the targets pass on (EIGEN_MAX_ALIGN_BYTES)
  get_target_property(definitions ${target} INTERFACE_COMPILE_DEFINITIONS)
  if(definitions)
    list(APPEND nlcs_definitions ${definitions})
  endif()
endforeach()
list(REMOVE_DUPLICATES nlcs_definitions)
list(TRANSFORM nlcs_definitions PREPEND "-D")
list(JOIN nlcs_definitions " " NLCS_PC_DEFINITIONS)
file(RELATIVE_PATH NLCS_PC_PREFIX /${CMAKE_INSTALL_LIBDIR}/pkgconfig /)
string(REGEX REPLACE "/$" "" NLCS_PC_PREFIX "${NLCS_PC_PREFIX}")
configure_file(${PROJECT_SOURCE_DIR}/cmake/nlcs.pc.in ${PROJECT_BINARY_DIR}/package/nlcs.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/package/nlcs.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
