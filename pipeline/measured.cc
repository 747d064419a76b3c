#include "pipeline/measured.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace nlcs {

double SaturationElectrons(const DetectorConfig& det) {
  return std::min(det.full_well, (det.MaxAdu() - det.bias) * det.gain) - det.DarkElectrons() -
         0.5 * det.gain;
}

Grid RetrievalGrid(const Scene& scene) {
  return Grid::Square(scene.retrieval.grid,
                      scene.retrieval.pitch.value_or(scene.detector.pixel_pitch));
}

std::vector<MeasuredChannel> MeasuredChannels(const Scene& scene, const SensorLayout& layout,
                                              const std::vector<RealArray<double>>& electrons) {
  if (electrons.size() != layout.channels.size()) {
    throw InvalidArgument(Concat("channel images: ", electrons.size(), " given, the scene has ",
                                 layout.channels.size(), " channels"));
  }
  const DetectorConfig& det = scene.detector;
  const double dark = det.DarkElectrons();
  const double saturation = SaturationElectrons(det);
  std::vector<MeasuredChannel> channels;
  channels.reserve(electrons.size());
  for (size_t c = 0; c < electrons.size(); ++c) {
    const ChannelLayout& ch = layout.channels[c];
    const RealArray<double>& image = electrons[c];
    if (image.rows() != ch.roi.size || image.cols() != ch.roi.size) {
      throw InvalidArgument(Concat("channel ", ch.name, ": image is ", image.cols(), "x",
                                   image.rows(), " pixels, its ROI ", ch.roi.size, "x",
                                   ch.roi.size));
    }
    if (!image.allFinite()) {
      throw InvalidArgument(Concat("channel ", ch.name, ": image holds NaN or infinite pixels"));
    }
    channels.push_back({ch.name, image - dark, det.pixel_pitch, ch.optics.z_eff, ch.optics.scale,
                        ch.optics.fraunhofer_distance, saturation});
    ApplyCalibration(scene.calibration, c, &channels.back());
  }
  return channels;
}

std::vector<RealtimeChannel> RealtimeChannels(const Scene& scene, const SensorLayout& layout) {
  std::vector<RealtimeChannel> out;
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    const ChannelLayout& ch = layout.channels[c];
    if (!ch.optics.z_eff || !ch.optics.scale) {
      throw InvalidArgument(Concat("channel ", ch.name, ": at focus; the real-time path takes Fresnel planes only"));
    }
    MeasuredChannel m;
    m.pixel_pitch = scene.detector.pixel_pitch;
    ApplyCalibration(scene.calibration, c, &m);
    out.push_back({ch.name, ch.roi.size, m.pixel_pitch, *ch.optics.z_eff, *ch.optics.scale, m.axis_x, m.axis_y});
  }
  return out;
}

void ApplyCalibration(const CalibrationConfig& calibration, size_t c, MeasuredChannel* channel) {
  channel->pixel_pitch /= CalibrationConfig::At(calibration.pixel_scale, c, 1.0);
  channel->axis_x = CalibrationConfig::At(calibration.shift_x, c, 0.0);
  channel->axis_y = CalibrationConfig::At(calibration.shift_y, c, 0.0);
}

}  // namespace nlcs
