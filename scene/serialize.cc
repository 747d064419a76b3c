// SceneToToml: the fully resolved scene, row by row of the schema
// (scene/schema.cc), so that parsing it back gives the same Scene: every
// value in SI with its unit, in the shortest form that reads back exactly.
#include "scene/internal/reader.h"
#include "scene/parse.h"
#include "scene/schema.h"

namespace nlcs {

std::string SceneToToml(const Scene& scene) {
  scene_internal::TomlWriter writer;
  for (const KeySpec& spec : SceneSchema()) {
    if (spec.InArrayEntry()) continue;  // written by its array's writer
    if (spec.applies != nullptr && !spec.applies(scene)) continue;
    if (spec.write != nullptr) {
      spec.write(writer, spec, scene);
    } else {
      scene_internal::WriteField(writer, spec, scene);
    }
  }
  std::string source = scene.source_path;
  for (char& c : source) {
    if (static_cast<unsigned char>(c) < 0x20) c = ' ';  // the comment stays one line
  }
  return "# Fully resolved nlcs scene (SI units). Generated from " + source + "\n" + writer.Text();
}

}  // namespace nlcs
