// Transmission masks sampled on a grid.
#pragma once

#include "optics/field.h"

namespace nlcs {

// Circular aperture of `radius` (m) centred at (cx, cy), as the fraction of
// each pixel's area inside the circle (anti-aliased edge: 16x16 sub-samples
// in pixels the edge crosses). Values in [0, 1].
RealArray<double> CircularAperture(const Grid& grid, double radius, double cx = 0.0,
                                   double cy = 0.0);

// A pupil sample whose open fraction exceeds this counts as inside the pupil:
// fully open but for round-off, so the soft (anti-aliased) edge is left out.
inline constexpr double kPupilMaskThreshold = 0.999;

// Whether a sample of pupil amplitude `amplitude` (open fraction, [0, 1]) is
// inside the pupil: amplitude > kPupilMaskThreshold.
inline bool InsidePupil(double amplitude) { return amplitude > kPupilMaskThreshold; }

// The pupil mask of a pupil amplitude (TelescopePupil, scene/pupil.h): 1 where
// InsidePupil, 0 elsewhere. Every statistic "inside the pupil" (residuals,
// interaction-matrix samples, the real-time path's phase samples, piston)
// is taken over these samples.
RealArray<double> PupilMask(const RealArray<double>& amplitude);

}  // namespace nlcs
