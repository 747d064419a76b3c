#include "calib/simulated_pokes.h"

#include <random>

#include "core/error.h"
#include "scene/detector.h"

namespace nlcs {

Eigen::MatrixXd PushPullPatterns(int num_actuators, const std::vector<int>& actuators) {
  std::vector<int> which = actuators;
  if (which.empty()) {
    for (int a = 0; a < num_actuators; ++a) which.push_back(a);
  }
  Eigen::MatrixXd patterns = Eigen::MatrixXd::Zero(1 + 2 * static_cast<Eigen::Index>(which.size()), num_actuators);
  for (size_t i = 0; i < which.size(); ++i) {
    if (which[i] < 0 || which[i] >= num_actuators) {
      throw InvalidArgument(Concat("push-pull patterns: actuator ", which[i], " is not in [0, ", num_actuators, ")"));
    }
    patterns(1 + 2 * static_cast<Eigen::Index>(i), which[i]) = 1.0;
    patterns(2 + 2 * static_cast<Eigen::Index>(i), which[i]) = -1.0;
  }
  return patterns;
}

PokeSet SimulatePokes(const SystemSimulator& sim, const Eigen::MatrixXd& patterns, double amplitude,
                      const std::string& pattern_name, const PokeNoise& noise) {
  if (!sim.dm()) throw InvalidArgument("simulated pokes: the scene has no [dm]");
  if (patterns.cols() != sim.dm()->num_actuators()) {
    throw InvalidArgument(Concat("simulated pokes: patterns for ", patterns.cols(), " actuators, the DM has ",
                                 sim.dm()->num_actuators()));
  }
  PokeSet set;
  set.pattern = pattern_name;
  set.amplitude = amplitude;
  set.patterns = patterns;
  set.commands = (amplitude * patterns).rowwise() + sim.BaseCommand().transpose();
  std::mt19937_64 rng(noise.seed);
  const DetectorConfig& dc = sim.scene().detector;  // the bias and gain the poke files record
  for (Eigen::Index p = 0; p < patterns.rows(); ++p) {
    std::vector<RealArray<double>> channels = sim.ChannelElectrons(sim.DmPhaseOf(set.commands.row(p).transpose()));
    if (noise.frames > 0) {
      const RealArray<double> electrons = sim.DetectorElectrons(channels);
      RealArray<double> mean = RealArray<double>::Zero(dc.ny, dc.nx);
      for (int f = 0; f < noise.frames; ++f) {
        const std::vector<std::uint16_t> adu = sim.detector().Expose(electrons, rng);
        for (Eigen::Index i = 0; i < mean.size(); ++i) mean.data()[i] += adu[i];
      }
      mean /= noise.frames;
      const RealArray<double> electrons_above_bias = AduToElectrons(mean, dc.bias, dc.gain);
      channels.clear();
      for (const ChannelLayout& ch : sim.layout().channels) channels.push_back(CutRoi(electrons_above_bias, ch.roi));
    }
    set.images.push_back(std::move(channels));
  }
  return set;
}

}  // namespace nlcs
