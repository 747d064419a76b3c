# sim: turbulence, pupil, DM, detector and the full-system run. Depends on scene, optics
# (never io: pipeline/ writes what the simulator makes).
add_library(nlcs_sim detector.cc dm.cc estimate.cc pupil.cc system.cc turbulence.cc)
add_library(nlcs::sim ALIAS nlcs_sim)
# OpenMP lets Eigen run the channel products on both cores.
find_package(OpenMP REQUIRED)
target_link_libraries(nlcs_sim PUBLIC nlcs::scene nlcs::optics PRIVATE OpenMP::OpenMP_CXX)
