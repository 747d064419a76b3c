# control: the closed AO loop (turbulence -> DM -> sensor -> warm-started
# retrieval -> control matrix -> integrator -> DM). Depends on calib, sensor,
# sim, retrieval, scene, optics.
add_library(nlcs_control loop.cc run.cc telemetry.cc)
add_library(nlcs::control ALIAS nlcs_control)
target_link_libraries(nlcs_control PUBLIC nlcs::calib nlcs::sensor nlcs::io nlcs::sim nlcs::retrieval nlcs::scene nlcs::optics)
