# hw: Camera / DM interfaces, the acquisition (plan, sequencer, journal) and
# the replay back ends. Depends on io, scene, optics, never on sim: the
# simulated back end is its own target, the one part of hw that drives the
# simulator.
add_library(nlcs_hw acquire.cc device.cc fits_replay.cc replay.cc sequencer.cc)
add_library(nlcs::hw ALIAS nlcs_hw)
target_link_libraries(nlcs_hw PUBLIC nlcs::io nlcs::scene nlcs::optics)

add_library(nlcs_hw_simulated simulated.cc)
add_library(nlcs::hw_simulated ALIAS nlcs_hw_simulated)
target_link_libraries(nlcs_hw_simulated PUBLIC nlcs::hw nlcs::sim)

# The Aravis camera (GenICam / GigE Vision), built with Aravis when
# pkg-config finds it (and NLCS_ARAVIS is on); without, it refuses in one
# line (hw/aravis_camera.h).
option(NLCS_ARAVIS "Build the Aravis camera back end when Aravis is found" ON)
if(NLCS_ARAVIS)
  pkg_check_modules(ARAVIS IMPORTED_TARGET aravis-0.8>=0.8)
endif()
add_library(nlcs_hw_aravis aravis_camera.cc)
add_library(nlcs::hw_aravis ALIAS nlcs_hw_aravis)
target_link_libraries(nlcs_hw_aravis PUBLIC nlcs::hw)
if(ARAVIS_FOUND)
  target_link_libraries(nlcs_hw_aravis PRIVATE PkgConfig::ARAVIS)
  target_compile_definitions(nlcs_hw_aravis PRIVATE NLCS_HAVE_ARAVIS=1)
else()
  message(STATUS "Aravis (aravis-0.8) not found: camera.driver = \"aravis\" will be refused; "
                 "install libaravis-dev (tools/install-deps.sh) for it")
endif()
target_sources(nlcs_hw PRIVATE dm_plugin.cc)
target_link_libraries(nlcs_hw PRIVATE ${CMAKE_DL_LIBS})

# The simulated DM as a DM plugin (hw/dm_plugin_abi.h), loaded at run time
# like a lab's shim: the ABI's reference implementation. It carries its own
# copy of the layers it uses, so those are built position-independent; only
# the ABI's functions are exported.
set_target_properties(nlcs_core nlcs_optics nlcs_scene nlcs_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(nlcs_hw_simulated_dm MODULE plugins/simulated_dm.cc)
target_link_libraries(nlcs_hw_simulated_dm PRIVATE nlcs::sim nlcs::scene)
set_target_properties(nlcs_hw_simulated_dm PROPERTIES
  PREFIX "lib" OUTPUT_NAME "nlcs_simulated_dm" CXX_VISIBILITY_PRESET hidden
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/plugins")
target_link_options(nlcs_hw_simulated_dm PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)
