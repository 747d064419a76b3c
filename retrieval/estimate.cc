#include "retrieval/estimate.h"

#include "core/format.h"

namespace nlcs {

ResourceEstimate EstimateRetrieval(int grid, int num_planes, std::string_view algorithm,
                                   std::string_view precision) {
  const double samples = static_cast<double>(grid) * grid;
  const double real = precision == "float" ? 4.0 : 8.0;
  const double planes = num_planes;
  // Per sample: the stretched planes (amplitude, weight and electrons,
  // double) and the solver's copies in `real` (amplitude and weight, and the
  // shifted counts for the likelihood misfit: the larger of the two kept);
  // five complex work fields; the FFT plans' buffers.
  double per_sample =
      planes * 3.0 * 8.0 + planes * 3.0 * real + 5.0 * 2.0 * real + 2.0 * 2.0 * real;
  // L-BFGS over the pupil phase: ten (s, y) pairs, x, gradient, in double.
  if (algorithm == "lbfgs") per_sample += (2.0 * 10.0 + 4.0) * 8.0;
  // The result: wrapped, unwrapped, amplitude, mask, truth and residual
  // (double), the unwrapper's edges and queue, one picture's RGB.
  per_sample += 6.0 * 8.0 + 40.0 + 3.0;
  constexpr double kProcess = 100e6;  // libraries, the input dataset, HDF5 buffers
  ResourceEstimate e;
  e.memory_bytes = kProcess + samples * per_sample;
  e.drivers = {Concat("retrieval.grid = ", grid), Concat(num_planes, " planes")};
  return e;
}

}  // namespace nlcs
