#include "sim/estimate.h"

#include <algorithm>

#include "core/format.h"

namespace nlcs {

ResourceEstimate EstimateSimulation(const Scene& scene, const SensorLayout& layout) {
  constexpr double kComplexFloat = 8.0, kDouble = 8.0;
  const double p = scene.simulation.pupil_samples;
  const double m = scene.simulation.pixel_oversample;
  const double pupil = p * p;
  double kernels = 0.0, fine = 0.0;
  int largest_roi = 0;
  for (const ChannelLayout& ch : layout.channels) {
    const double n_out = ch.roi.size * m;
    // ex, ey and the inverse system's pair, each n_out x p.
    kernels += 4.0 * n_out * p * kComplexFloat;
    // Forward: the n_out x p half product, the n_out^2 field, its |.|^2 in
    // float and the cast to double, for one channel at a time.
    fine =
        std::max(fine, n_out * p * kComplexFloat + n_out * n_out * (kComplexFloat + 4.0 + kDouble));
    largest_roi = std::max(largest_roi, ch.roi.size);
  }
  // Amplitude, DM phase, the frame's phase, rotated copies, the complex
  // float field, the DM surface: about eight pupil-sized doubles.
  double arrays = 8.0 * pupil * kDouble;
  if (scene.dm.enabled) {
    const double k = static_cast<double>(scene.dm.actuators_across) * scene.dm.actuators_across;
    arrays += 2.0 * k * p * kDouble + k * k * kDouble;  // per-actuator factors, normal matrix
  }
  double screen = 0.0;
  if (scene.turbulence.enabled) {
    // The screen is twice the window per side: its spectrum (complex), the
    // periodic part and the filter while it is drawn.
    const double side = 2.0 * p;
    screen = side * side * (16.0 + kDouble + kDouble);
  }
  const double pixels = static_cast<double>(scene.detector.nx) * scene.detector.ny;
  const double frame = pixels * (2.0 * kDouble + 4.0);
  constexpr double kProcess = 64e6;  // libraries, FFTW plans, HDF5 buffers
  ResourceEstimate e;
  e.memory_bytes = kProcess + kernels + fine + arrays + screen + frame;
  e.drivers = {Concat("simulation.pupil_samples = ", scene.simulation.pupil_samples),
               Concat("simulation.pixel_oversample = ", scene.simulation.pixel_oversample),
               Concat("ROIs of up to ", largest_roi, " pixels"),
               Concat("detector.size = [", scene.detector.nx, ", ", scene.detector.ny, "]")};
  return e;
}

}  // namespace nlcs
