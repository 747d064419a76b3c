# scene: scene files (TOML + units), their typed Scene, and the sensor layout
# derived from them. Depends on optics.
add_library(nlcs_scene detector.cc layout.cc parse.cc pupil.cc serialize.cc units.cc)
add_library(nlcs::scene ALIAS nlcs_scene)
target_link_libraries(nlcs_scene PUBLIC nlcs::optics PRIVATE tomlplusplus::tomlplusplus)
