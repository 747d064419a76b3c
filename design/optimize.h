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

struct ConstraintMargin {
  std::string name;
  double margin = 0.0;  // > 0 satisfied by this much, < 0 violated
  std::string unit;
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

}  // namespace nlcs
