// From measured channel images to free-space planes on one common grid
// (Crepp et al., Phase Retrieval): each image is stretched by its S onto the
// retrieval grid, flux-conserving, so the reconstructor can treat it as free
// space over z_eff: I_fs(x') = I_det(x' / S) / S^2. S < 0 (beyond focus)
// inverts the image. A channel at focus (A = 0) is resampled onto the Fourier
// grid of pitch lambda |B| / (N dx) instead.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "optics/grid.h"

namespace nlcs {

// One channel as measured, with what the scene's ray matrix says about it.
struct MeasuredChannel {
  std::string name;
  RealArray<double> electrons;  // ROI image, dark/bias removed (e-), optical axis at (n/2, n/2)
  double pixel_pitch = 0.0;     // m
  std::optional<double> z_eff;  // m; none at focus
  std::optional<double> scale;  // S; none at focus
  double fraunhofer_distance = 0.0;  // B (m), used at focus
  double saturation = 0.0;      // e-; pixels at or above are unusable (0 = no limit)
  // The optical axis off the ROI's centre pixel (n/2, n/2), in pixels: the
  // calibrated [calibration] shift_x / shift_y.
  double axis_x = 0.0, axis_y = 0.0;
};

// A plane the reconstructor fits, on the common grid.
struct Plane {
  std::string name;
  bool focal = false;
  double z_eff = 0.0;            // m (free-space planes)
  double focal_distance = 0.0;   // m, B (focal planes)
  RealArray<double> amplitude;   // sqrt of intensity, normalised to unit power over the grid
  // The fraction of each cell that valid pixels cover: 1 = trusted, 0 = no
  // information (saturated, dead, off the ROI), between at the ROI's edge and
  // next to unusable pixels.
  RealArray<double> weight;
  int unusable_pixels = 0;       // saturated or non-finite pixels (zero weight), reported
  // Mean signal on the ROI's outer kEdgeRingPixels-wide ring over the ROI's
  // mean (usable pixels, dark removed): about 0 when the light stays inside
  // the ROI, so a large value means light leaves it (PlaneWarnings).
  double edge_light = 0.0;
};

inline constexpr int kEdgeRingPixels = 2;
// edge_light above this draws a warning: light the ROI loses is missing from
// the plane's normalisation and biases the whole retrieval, not only the edge.
inline constexpr double kEdgeLightWarning = 0.05;

// One line per plane with unusable pixels or with edge_light above
// kEdgeLightWarning, naming the channel and what to do.
std::vector<std::string> PlaneWarnings(const std::vector<Plane>& planes);

// Flux-conserving resampling: the output cell around x' collects the flux of
// the input pixels over [x' - d/2, x' + d/2] / scale (box overlap, separable),
// divided by the cell's area. A negative scale mirrors the image. The
// optical axis sits at input pixel (n/2 + axis_x, n/2 + axis_y).
RealArray<double> ResampleFlux(const RealArray<double>& image, double pixel_pitch,
                               const Grid& output, double scale, double axis_x = 0.0,
                               double axis_y = 0.0);

// The weights behind ResampleFlux along one axis: w(k, j) is the fraction of
// input pixel j (pitch pitch_in, the optical axis at pixel n_in/2 +
// axis_shift) that falls in output cell k, which covers
// [x_k - pitch_out/2, x_k + pitch_out/2] / scale, x_k = (k - n_out/2) pitch_out.
// Each cell overlaps a few neighbouring pixels only, so they are kept as one
// band per cell: w(k, first[k] + i) = weight[offset[k] + i], i < count[k]
// (count 0 for a cell off the image), zero elsewhere.
struct OverlapBands {
  int n_in = 0;
  std::vector<int> first, count, offset;
  std::vector<double> weight;
};
OverlapBands OverlapWeightBands(int n_out, double pitch_out, int n_in, double pitch_in, double scale,
                                double axis_shift);

// The fraction of each output cell that a rows x cols image of pitch
// pixel_pitch covers, stretched as ResampleFlux stretches it: what
// ResampleFlux of an image of ones gives times a pixel's area on the grid,
// (|scale| pixel_pitch)^2, but from the two axes' bands (it is separable).
RealArray<double> ImageCoverage(int rows, int cols, double pixel_pitch, const Grid& output,
                                double scale, double axis_x = 0.0, double axis_y = 0.0);

// 1 / coverage where it is > 0, else 0: turns a cell's flux into flux over the
// area its pixels cover (the unbiased estimate of the cell's mean where they
// cover only part of it), as both the retrieval and the real-time path do.
RealArray<double> CoveredAreaScale(const RealArray<double>& coverage);

// A plane's weight from a coverage: clamped to [0, 1] against round-off, and
// 1 from 0.999 up, so a cell the pixels fill counts as fully measured.
RealArray<double> WeightFromCoverage(RealArray<double> coverage);

// Each plane's weight is the fraction of each cell that valid pixels cover.
// Where they cover only part of a cell (at the ROI's edge, next to unusable
// pixels), the cell's flux is theirs over the area they cover, the unbiased
// estimate, not their flux spread over the whole cell. Throws InvalidArgument naming the channel for an
// empty, all-zero or non-finite image, a non-positive pitch, or an image whose
// light all falls off the grid once stretched.
std::vector<Plane> StretchToCommonGrid(const std::vector<MeasuredChannel>& channels,
                                       const Grid& grid, double wavelength);

}  // namespace nlcs
