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
