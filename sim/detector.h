// The camera: expected electrons per pixel -> one frame in ADU.
//
// Per pixel: electrons e ~ Poisson(signal + dark current x exposure), clipped
// at the full well, plus Gaussian read noise; ADU = round(e / gain + bias),
// clipped to [0, 2^bit_depth - 1] (ElectronsToAdu, scene/detector.h, which
// also holds the way back). Noiseless mode returns the expectation
// (saturation kept, no noise, no rounding) for validation.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "optics/grid.h"
#include "scene/detector.h"
#include "scene/scene.h"

namespace nlcs {

class Detector {
 public:
  explicit Detector(const DetectorConfig& config);  // throws InvalidArgument on bad values

  int nx() const { return config_.nx; }
  int ny() const { return config_.ny; }
  double MaxAdu() const { return config_.MaxAdu(); }
  double DarkElectrons() const { return config_.DarkElectrons(); }

  // `signal` holds photo-electrons per pixel (ny x nx, without dark current).
  std::vector<std::uint16_t> Expose(const RealArray<double>& signal, std::mt19937_64& rng) const;
  std::vector<float> ExposeNoiseless(const RealArray<double>& signal) const;

  const DetectorConfig& config() const { return config_; }

 private:
  void CheckShape(const RealArray<double>& signal) const;
  DetectorConfig config_;
};

}  // namespace nlcs
