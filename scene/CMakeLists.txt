# scene: scene files (TOML + units), their typed Scene, the schema table that
# drives parsing, writing and docs/scene-format.md, and the sensor layout
# derived from them. Depends on optics.
add_library(nlcs_scene detector.cc layout.cc parse.cc pupil.cc schema.cc serialize.cc sources.cc text_edit.cc units.cc
            internal/document.cc internal/reader.cc internal/values.cc)
add_library(nlcs::scene ALIAS nlcs_scene)
target_link_libraries(nlcs_scene PUBLIC nlcs::optics PRIVATE tomlplusplus::tomlplusplus)
