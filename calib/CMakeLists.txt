# calib: calibration of a built sensor (NLopt fit of planes, focal length,
# nuisances, DM registration) and interaction matrices. Depends on sensor,
# retrieval, sim, io, scene, optics.
add_library(nlcs_calib calibrate.cc estimate.cc fit.cc imat.cc scene_update.cc simulated_pokes.cc)
add_library(nlcs::calib ALIAS nlcs_calib)
target_link_libraries(nlcs_calib PUBLIC nlcs::sensor nlcs::retrieval nlcs::sim nlcs::io nlcs::scene nlcs::optics
                      PRIVATE NLopt::nlopt tomlplusplus::tomlplusplus)
