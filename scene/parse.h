// Scene files: TOML (toml++) with units, includes and command-line overrides.
//
//   include = ["base.toml"]          # composed first; this file's keys win
//   [lens]
//   focal_length = "300 mm"          # or 0.3 (plain SI)
//
// LoadScene resolves includes (relative to the including file), applies
// overrides ("section.key=value", a TOML value; last wins), checks every key
// against the schema (unknown, misspelt -> nearest known key; missing,
// wrong type, out of range), derives the sensor layout once to reject
// impossible geometry (and ROIs off the chip, see RoiRule), and returns a
// Scene in SI units. Every error is a SceneError whose message starts with
// file:line:column.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "scene/scene.h"

namespace nlcs {

// What loading demands of the detector ROIs the layout derives. A command
// that images onto the chip needs each channel's ROI on it and clear of the
// others (else pixels are lost or shared between channels): kMustFit, a
// SceneError at detector.size. `nlcs design` only reports them
// (SensorLayout::roi_problems), so that the layout can be seen and fixed.
// ROIs placed by detector.roi must fit either way.
enum class RoiRule { kMustFit, kReport };

Scene LoadScene(const std::string& path, const std::vector<std::string>& overrides = {},
                RoiRule rois = RoiRule::kMustFit);

// Parses scene text held in memory (e.g. read back from a dataset); `origin`
// names it in messages. Includes are resolved relative to `base_dir`.
Scene ParseSceneText(std::string_view text, const std::string& origin,
                     const std::vector<std::string>& overrides = {},
                     const std::string& base_dir = ".", RoiRule rois = RoiRule::kMustFit);

// The fully resolved scene as TOML, every value in SI with its unit; parsing
// it back gives the same Scene.
std::string SceneToToml(const Scene& scene);

}  // namespace nlcs
