// Scene files: TOML (toml++) with units, includes and command-line overrides.
//
//   include = ["base.toml"]          # composed first; this file's keys win
//   [lens]
//   focal_length = "300 mm"          # or 0.3 (plain SI)
//
// LoadScene resolves includes (relative to the including file; each file
// composed once; regular files only; at most 256 files and 16 MiB
// in all), applies overrides ("section.key=value", a TOML value; last wins),
// checks every key against the schema (scene/schema.h: unknown, misspelt ->
// nearest known key; missing, wrong type, out of range), checks the rules
// that involve several keys (the ADC range, the retrieval grid, the
// turbulence sampling, ...), derives the sensor layout once to reject
// impossible geometry (and ROIs off the chip, see RoiRule), and returns a
// Scene in SI units. Every error is a SceneError, one line, whose message
// starts with file:line:column (or the --set argument, or the file alone
// when the file itself cannot be read).
#pragma once

#include <optional>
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

// Parses scene text held in memory; `origin` names it in messages. By
// default the text may not `include` anything (a scene stored in a dataset
// is self-contained, and must not read the files of whoever opens it);
// `include_dir` allows includes, resolved relative to it (a user's scene file
// being rewritten, for example).
Scene ParseSceneText(std::string_view text, const std::string& origin,
                     const std::vector<std::string>& overrides = {},
                     const std::optional<std::string>& include_dir = std::nullopt,
                     RoiRule rois = RoiRule::kMustFit);

// The fully resolved scene as TOML, every value in SI with its unit; parsing
// it back gives the same Scene.
std::string SceneToToml(const Scene& scene);

}  // namespace nlcs
