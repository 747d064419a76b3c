// Poke sets made by the simulator instead of a camera: what the tests and
// benchmarks calibrate from when they need no acquisition journal (hw/ makes
// the same through the Camera and DeformableMirror interfaces).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "io/pokes.h"
#include "sim/system.h"

namespace nlcs {

// Push-pull patterns: row 0 the flat, then +1 and -1 of each actuator of
// `actuators` in turn (empty = all `num_actuators`).
Eigen::MatrixXd PushPullPatterns(int num_actuators, const std::vector<int>& actuators = {});

// Detector noise of simulated pokes: frames = 0 is noiseless (the channels'
// expected electrons); otherwise each poke is the mean of `frames` exposures
// (photon and read noise, ADC), converted back to electrons above bias.
struct PokeNoise {
  int frames = 0;
  std::uint64_t seed = 1;
};

// The images (electrons above bias, one per channel ROI, as LoadPokeSet gives
// them) of commands = amplitude x patterns about sim.BaseCommand(). Throws
// InvalidArgument for a simulator without a DM or patterns of another width.
PokeSet SimulatePokes(const SystemSimulator& sim, const Eigen::MatrixXd& patterns, double amplitude,
                      const std::string& pattern_name, const PokeNoise& noise = {});

}  // namespace nlcs
