// Splitter optimiser: NLopt (COBYLA, derivative-free, with inequality
// constraints) searches a cascade's cube size, gaps and detector gap, for
// each glass in design.glass_choices, to minimise the splitter volume subject
// to: every channel's z_eff within design.target_tolerance of its target,
// ROIs on the chip without overlap, plane separation >= depth of focus,
// |S| <= design.max_scale, and the beam fitting through every cube.
#pragma once

#include <string>
#include <vector>

#include "scene/scene.h"

namespace nlcs {

// How far below zero a margin may be and still count as met: COBYLA's
// constraint tolerance reaches the boundary from either side by rounding.
inline constexpr double kMarginTolerance = 1e-6;

struct ConstraintMargin {
  std::string name;
  double margin = 0.0;  // > 0 satisfied by this much, < 0 violated
  std::string unit;
  // margin >= -kMarginTolerance: the optimiser's own test of "met".
  bool met() const { return margin >= -kMarginTolerance; }
};

struct OptimizeSummary {
  bool feasible = false;
  Scene scene;                  // the optimised scene (the input if infeasible)
  double volume_before = 0.0;   // m^3
  double volume_after = 0.0;    // m^3
  double glass_index = 0.0;
  std::vector<ConstraintMargin> margins;  // at the result
  int evaluations = 0;
  std::string termination;      // NLopt's reason, translated
  std::string message;          // one line: what was found, or why nothing is feasible
};

// Throws InvalidArgument unless the scene is a cascade of Fresnel channels
// without ROI overrides (the optimiser moves every ROI) and with
// design.target_z_eff holding one target per channel.
OptimizeSummary OptimizeSplitter(const Scene& scene);

// The optimised scene written as the user's own file: `original` (the text
// of the scene's top-level file, named `origin`) with each --set `overrides`
// ("table.key=value") and then the splitter keys the optimiser chose
// (glass_index, cube_size or cube_sizes, lens_to_first_cube, gaps,
// detector_gap) written where the file sets them, or added to its
// [splitter]; every other line, comment and include stays as written (a
// relative include rewritten to name the same file from `output_dir`). The
// text is parsed back (includes resolved from `output_dir`) and must give
// `optimised`'s splitter; SceneError if `original` does not parse, Error
// (a bug) if the text does not read back.
std::string OptimizedSceneText(const std::string& original, const std::string& origin,
                               const std::string& base_dir, const std::string& output_dir,
                               const std::vector<std::string>& overrides, const Scene& optimised);

}  // namespace nlcs
