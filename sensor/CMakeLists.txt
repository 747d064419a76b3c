# sensor: the measurement model built once from a scene (counts -> calibrated
# channel geometry -> stretch by S -> retrieval -> unwrap -> piston), used by
# pipeline, calib and control. Depends on retrieval, scene, optics, core only.
add_library(nlcs_sensor sensor.cc)
add_library(nlcs::sensor ALIAS nlcs_sensor)
target_link_libraries(nlcs_sensor PUBLIC nlcs::retrieval nlcs::scene nlcs::optics nlcs::core)
