// Channel images (electrons above bias, one ROI per channel) -> what the
// retrieval takes: the dark signal removed, the detector's saturation level,
// each channel's z_eff and S from the scene's layout, and the common grid.
// The pieces `nlcs retrieve` applies to a dataset frame, public so that
// calibration (interaction matrices) treats poke images the same way.
#pragma once

#include <vector>

#include "optics/grid.h"
#include "retrieval/realtime.h"
#include "retrieval/stretch.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

// Electrons above dark at which a pixel carries no shape information: the
// full well, or the top ADU code, whichever comes first, less the dark signal
// and half an ADU (noiseless frames are clipped there too).
double SaturationElectrons(const DetectorConfig& detector);

// Channel c as the calibration measured it: the optical axis off the ROI
// centre by [calibration] shift_x / shift_y, the image magnified by
// pixel_scale (the optics sees pixels of pitch / scale). Rotation is not
// undone (README, Known limits).
void ApplyCalibration(const CalibrationConfig& calibration, size_t c, MeasuredChannel* channel);

// The retrieval's common grid: retrieval.grid samples at retrieval.pitch (or
// the detector pixel pitch), free-space frame = relay pupil.
Grid RetrievalGrid(const Scene& scene);

// One MeasuredChannel per layout channel from its ROI image (electrons above
// bias, size x size, optical axis at (size/2, size/2)), dark signal
// (dark_current x exposure) removed. Throws InvalidArgument naming the
// channel for a wrong count, a wrong size or a non-finite pixel.
std::vector<MeasuredChannel> MeasuredChannels(const Scene& scene, const SensorLayout& layout,
                                              const std::vector<RealArray<double>>& electrons);

// The same channels as the real-time path reads them (retrieval/realtime.h):
// ROI size, pixel pitch and optical axis as ApplyCalibration gives them, z_eff
// and S. Throws InvalidArgument naming a channel at focus.
std::vector<RealtimeChannel> RealtimeChannels(const Scene& scene, const SensorLayout& layout);

}  // namespace nlcs
