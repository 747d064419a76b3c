#include "calib/estimate.h"

#include <algorithm>

#include "core/format.h"
#include "retrieval/estimate.h"
#include "scene/layout.h"
#include "sim/estimate.h"

namespace nlcs {

ResourceEstimate EstimateInteractionMatrices(const Scene& scene, int num_pokes, int num_actuators,
                                             const ImatOptions& options) {
  const SensorLayout layout = DeriveLayout(scene);
  const int num_planes = static_cast<int>(layout.channels.size());
  double image_pixels = 0.0;
  for (const ChannelLayout& ch : layout.channels)
    image_pixels += static_cast<double>(ch.roi.size) * ch.roi.size;
  const std::string algorithm =
      options.poke_algorithm.empty() ? scene.retrieval.algorithm : options.poke_algorithm;
  ResourceEstimate e = EstimateRetrieval(scene.retrieval.grid, num_planes, algorithm, "double");
  const double samples = static_cast<double>(scene.retrieval.grid) * scene.retrieval.grid;
  // One poke's images at a time (the poke file's samples, their ADU and
  // electrons in double, as PokeReader reads them), the flat's solution.
  e.memory_bytes += 3.0 * image_pixels * 8.0 + 2.0 * samples * 8.0;
  const auto space = [&](double measurements) {
    // Rows of every poke, the decoded matrix, thin U (and the SVD's copy), the control matrix.
    return 8.0 * measurements * (num_pokes + 4.0 * num_actuators);
  };
  if (options.phase) e.memory_bytes += space(samples);
  if (options.intensity) e.memory_bytes += space(num_planes * samples);
  e.drivers.push_back(Concat(num_pokes, " pokes of ", num_actuators, " actuators"));
  return e;
}

ResourceEstimate EstimateCalibrationFit(const Scene& scene, const CalibrationFitOptions& options) {
  std::vector<Roi> rois;
  for (const ChannelLayout& ch : DeriveLayout(scene).channels) rois.push_back(ch.roi);
  const Scene model = CalibrationModelScene(scene, rois, options);
  const SensorLayout layout = DeriveLayout(model);
  const int b = options.model_binning > 0 ? options.model_binning : CalibrationBinning(scene, rois, options);
  const Scene binned = CalibrationBinnedScene(model, b);  // the model runs on b x b binned ROIs
  const SensorLayout binned_layout = DeriveLayout(binned);
  ResourceEstimate e = EstimateSimulation(binned, binned_layout);
  e.memory_bytes *= std::max(1, options.threads);  // a simulator per thread at the Jacobian
  double image_pixels = 0.0;
  for (const ChannelLayout& ch : layout.channels)
    image_pixels += static_cast<double>(ch.roi.size) * ch.roi.size;
  const double images = (options.max_pokes + 1.0) * image_pixels;
  const double model_images = images / (b * b);
  // The loaded camera images; in model pixels the data, weights, models of
  // the parameter sets in flight and the residuals; a Jacobian of at most
  // ~100 parameters (4 per channel, registration, f).
  const double parameters = std::min(100.0, 4.0 * layout.channels.size() + 8.0);
  e.memory_bytes += images * 8.0 + model_images * 8.0 * (4.0 + 2.0 * options.threads) +
                    model_images * 8.0 * parameters;
  return e;
}

}  // namespace nlcs
