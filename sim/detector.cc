#include "sim/detector.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace nlcs {

Detector::Detector(const DetectorConfig& config) : config_(config) {
  if (config.nx < 1 || config.ny < 1) {
    throw InvalidArgument(
        Concat("detector.size = [", config.nx, ", ", config.ny, "]: must be >= 1"));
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

template <typename Rng>
std::uint16_t Detector::ReadPixel(double signal, Rng& rng,
                                  std::normal_distribution<double>& read) const {
  const double mean = signal + DarkElectrons();
  double electrons = 0.0;
  if (mean > 0.0) {
    // std::poisson_distribution is exact; above 1e7 e- the Gaussian limit is indistinguishable.
    electrons = mean < 1e7 ? static_cast<double>(std::poisson_distribution<long long>(mean)(rng))
                           : mean + std::sqrt(mean) * std::normal_distribution<double>()(rng);
  }
  electrons = std::min(electrons, config_.full_well);
  if (config_.read_noise > 0.0) electrons += read(rng);
  const double adu = std::round(ElectronsToAdu(electrons, config_));
  return static_cast<std::uint16_t>(std::clamp(adu, 0.0, MaxAdu()));
}

std::vector<std::uint16_t> Detector::Expose(const RealArray<double>& signal,
                                            std::mt19937_64& rng) const {
  CheckShape(signal);
  std::normal_distribution<double> read(0.0, config_.read_noise);
  std::vector<std::uint16_t> frame(signal.size());
  for (Eigen::Index k = 0; k < signal.size(); ++k)
    frame[k] = ReadPixel(signal.data()[k], rng, read);
  return frame;
}

namespace {

// SplitMix64 (Steele, Lea, Flood 2014): a 64-bit generator whose state is
// one counter, so each pixel's stream costs one seed; its outputs pass
// BigCrush. Seeded by (key, pixel index) through the same mixing function.
class PixelStream {
 public:
  using result_type = std::uint64_t;
  PixelStream(std::uint64_t key, std::uint64_t pixel) : state_(Mix(key ^ Mix(pixel + kGamma))) {}
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return ~result_type{0}; }
  result_type operator()() { return Mix(state_ += kGamma); }

 private:
  static constexpr std::uint64_t kGamma = 0x9e3779b97f4a7c15ULL;
  static std::uint64_t Mix(std::uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  std::uint64_t state_;
};

}  // namespace

void Detector::CheckWindow(const RealArray<double>& signal, int x, int y) const {
  if (x < 0 || y < 0 || signal.cols() < 1 || signal.rows() < 1 || x + signal.cols() > config_.nx ||
      y + signal.rows() > config_.ny) {
    throw InvalidArgument(Concat("detector window ", signal.cols(), "x", signal.rows(), " at (", x,
                                 ", ", y, ") leaves the ", config_.nx, "x", config_.ny, " sensor"));
  }
  if (!signal.allFinite() || (signal < 0).any()) {
    throw InvalidArgument("detector signal has negative or non-finite electrons");
  }
}

std::vector<std::uint16_t> Detector::ExposeWindow(const RealArray<double>& signal, int x, int y,
                                                  std::uint64_t key) const {
  CheckWindow(signal, x, y);
  const int rows = static_cast<int>(signal.rows());
  const int cols = static_cast<int>(signal.cols());
  std::vector<std::uint16_t> frame(signal.size());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::uint64_t pixel = static_cast<std::uint64_t>(y + i) * config_.nx + (x + j);
      PixelStream rng(key, pixel);
      std::normal_distribution<double> read(0.0, config_.read_noise);
      frame[static_cast<size_t>(i) * cols + j] = ReadPixel(signal(i, j), rng, read);
    }
  }
  return frame;
}

std::vector<float> Detector::ExposeNoiselessWindow(const RealArray<double>& signal, int x,
                                                   int y) const {
  CheckWindow(signal, x, y);
  return Noiseless(signal);
}

std::vector<float> Detector::ExposeNoiseless(const RealArray<double>& signal) const {
  CheckShape(signal);
  return Noiseless(signal);
}

std::vector<float> Detector::Noiseless(const RealArray<double>& signal) const {
  const double dark = DarkElectrons();
  std::vector<float> frame(signal.size());
  for (Eigen::Index k = 0; k < signal.size(); ++k) {
    const double electrons = std::min(signal.data()[k] + dark, config_.full_well);
    frame[k] = static_cast<float>(std::min(ElectronsToAdu(electrons, config_), MaxAdu()));
  }
  return frame;
}

}  // namespace nlcs
