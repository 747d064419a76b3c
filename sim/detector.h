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

  // A camera's readout window: the pixels of rows y .. y + signal.rows() - 1,
  // columns x .. x + signal.cols() - 1 (on the sensor), `signal` their
  // photo-electrons. Each pixel's noise comes from its own generator, seeded
  // by `key` and the pixel's index on the sensor alone, so a window holds
  // exactly the pixels of the whole frame read with the same key, and the
  // rows are read in parallel (OpenMP) with the same result on any number of
  // threads. The same noise model as Expose (ReadPixel); another stream.
  std::vector<std::uint16_t> ExposeWindow(const RealArray<double>& signal, int x, int y,
                                          std::uint64_t key) const;
  // Noiseless: ExposeNoiseless for a window (no position dependence).
  std::vector<float> ExposeNoiselessWindow(const RealArray<double>& signal, int x, int y) const;

  const DetectorConfig& config() const { return config_; }

 private:
  void CheckShape(const RealArray<double>& signal) const;
  void CheckWindow(const RealArray<double>& signal, int x, int y) const;
  std::vector<float> Noiseless(const RealArray<double>& signal) const;  // no checks
  // One pixel's reading (ADU) for `signal` photo-electrons, noise from `rng`
  // (`read`: the read noise's distribution, N(0, read_noise)).
  template <typename Rng>
  std::uint16_t ReadPixel(double signal, Rng& rng, std::normal_distribution<double>& read) const;
  DetectorConfig config_;
};

}  // namespace nlcs
