#include "sim/detector.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace nlcs {

Detector::Detector(const DetectorConfig& config) : config_(config) {
  if (config.nx < 1 || config.ny < 1) {
    throw InvalidArgument(Concat("detector.size = [", config.nx, ", ", config.ny, "]: must be >= 1"));
  }
  RequirePositive(config.pixel_pitch, "detector.pixel_pitch (m)");
  if (!(config.qe > 0.0 && config.qe <= 1.0)) {
    throw InvalidArgument(Concat("detector.qe = ", config.qe, ": must be in (0, 1]"));
  }
  RequirePositive(config.gain, "detector.gain (e-/ADU)");
  RequirePositive(config.full_well, "detector.full_well (e-)");
  if (config.bit_depth < 1 || config.bit_depth > 16) {
    throw InvalidArgument(Concat("detector.bit_depth = ", config.bit_depth,
                                 ": frames are stored as 16-bit, so 1..16"));
  }
}

void Detector::CheckShape(const RealArray<double>& signal) const {
  if (signal.rows() != config_.ny || signal.cols() != config_.nx) {
    throw InvalidArgument(Concat("detector signal is ", signal.cols(), "x", signal.rows(),
                                 ", the detector ", config_.nx, "x", config_.ny));
  }
  if (!signal.allFinite() || (signal < 0).any()) {
    throw InvalidArgument("detector signal has negative or non-finite electrons");
  }
}

std::vector<std::uint16_t> Detector::Expose(const RealArray<double>& signal,
                                            std::mt19937_64& rng) const {
  CheckShape(signal);
  const double dark = DarkElectrons();
  const double max_adu = MaxAdu();
  std::normal_distribution<double> read(0.0, config_.read_noise);
  std::vector<std::uint16_t> frame(signal.size());
  for (Eigen::Index k = 0; k < signal.size(); ++k) {
    const double mean = signal.data()[k] + dark;
    double electrons = 0.0;
    if (mean > 0.0) {
      // std::poisson_distribution is exact; above 1e7 e- the Gaussian limit is indistinguishable.
      electrons = mean < 1e7 ? static_cast<double>(std::poisson_distribution<long long>(mean)(rng))
                             : mean + std::sqrt(mean) * std::normal_distribution<double>()(rng);
    }
    electrons = std::min(electrons, config_.full_well);
    if (config_.read_noise > 0.0) electrons += read(rng);
    const double adu = std::round(ElectronsToAdu(electrons, config_));
    frame[k] = static_cast<std::uint16_t>(std::clamp(adu, 0.0, max_adu));
  }
  return frame;
}

std::vector<float> Detector::ExposeNoiseless(const RealArray<double>& signal) const {
  CheckShape(signal);
  const double dark = DarkElectrons();
  std::vector<float> frame(signal.size());
  for (Eigen::Index k = 0; k < signal.size(); ++k) {
    const double electrons = std::min(signal.data()[k] + dark, config_.full_well);
    frame[k] = static_cast<float>(std::min(ElectronsToAdu(electrons, config_), MaxAdu()));
  }
  return frame;
}

}  // namespace nlcs
