// From measured channel images to free-space planes on one common grid
// (Crepp et al., Phase Retrieval): each image is stretched by its S onto the
// retrieval grid, flux-conserving, so the reconstructor can treat it as free
// space over z_eff: I_fs(x') = I_det(x' / S) / S^2. S < 0 (beyond focus)
// inverts the image. A calibrated channel is stretched about its calibrated
// axis, at its calibrated pixel scale, and turned back by its calibrated
// rotation. A channel at focus (A = 0) is resampled onto the Fourier grid of
// pitch lambda |B| / (N dx) instead.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "optics/grid.h"

namespace nlcs {

// One channel as measured, with what the scene's ray matrix and calibration
// say about it (sensor/sensor.h fills it from a scene).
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
  // rad, counter-clockwise: the calibrated [calibration] rotation of the
  // channel. Its detector image is the unrotated pattern turned by
  // -rotation about the axis (as the simulator makes it); the stretch turns
  // it back.
  double rotation = 0.0;
  // e-^2: the variance of one pixel's reading that is not the signal's own
  // shot noise (read noise, quantisation, the removed dark signal's shot
  // noise); the sensor sets it from the scene's detector. The likelihood
  // misfit (retrieval/solver.h) takes it; 0 = a noiseless detector.
  double pixel_variance = 0.0;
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
  // The measured electrons per cell, over the area valid pixels cover scaled
  // to the whole cell as `amplitude` is, but with the pixels' read noise of
  // either sign kept (unbiased, what a likelihood compares with the model);
  // `amplitude`^2 is the same with negative pixels taken as 0, normalised.
  RealArray<double> electrons;
  // e-^2: the non-signal variance of one whole cell's count, the channel's
  // pixel_variance times the detector pixels a cell spans
  // (cell area / (|S| pixel pitch)^2, the same share as its photo-electrons).
  double cell_variance = 0.0;
  int unusable_pixels = 0;       // saturated or non-finite pixels (zero weight), reported
  // Mean signal on the ROI's outer kEdgeRingPixels-wide ring over the ROI's
  // mean (usable pixels, dark removed): about 0 when the light stays inside
  // the ROI, so a large value means light leaves it (PlaneWarnings).
  double edge_light = 0.0;
  // The fraction of the image's signal (usable pixels, dark removed, read
  // noise of either sign kept) that falls off the retrieval grid once
  // stretched: lost to the retrieval, which normalises what is left.
  double off_grid = 0.0;
};

inline constexpr int kEdgeRingPixels = 2;
// edge_light above this draws a warning: light the ROI loses is missing from
// the plane's normalisation and biases the whole retrieval, not only the edge.
inline constexpr double kEdgeLightWarning = 0.05;

// off_grid above this draws a warning: the lost light is missing from the
// plane's normalisation as at an ROI edge (scenes/paper-sim-f300.toml,
// noiseless, loses 3.9 % of its far plane's light off its 4.1 mm grid:
// 0.0119 waves RMS, against 0.0080 on an 8.2 mm grid that holds it).
inline constexpr double kOffGridWarning = 0.01;

// One line per plane with unusable pixels, with edge_light above
// kEdgeLightWarning or with off_grid above kOffGridWarning, naming the
// channel and what to do.
std::vector<std::string> PlaneWarnings(const std::vector<Plane>& planes);

// Where a channel's pixels lie on a grid: the stretch by S about the
// optical axis (at input pixel (n/2 + axis_x, n/2 + axis_y), n/2 integer
// division), after turning the image back by `rotation`. A free-space
// position x' (m, on the grid) reads the detector at R(-rotation) x' / S
// from the axis. A negative scale mirrors the image.
struct StretchGeometry {
  double pixel_pitch = 0.0;  // m, > 0
  double scale = 1.0;        // S, finite and != 0
  double axis_x = 0.0, axis_y = 0.0;  // pixels
  double rotation = 0.0;     // rad
};

// The weights behind the stretch along one axis (rotation 0): w(k, j) is the
// fraction of input pixel j (pitch pitch_in, the optical axis at pixel n_in/2
// + axis_shift) that falls in output cell k, which covers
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

// The weights of a rotated stretch, which does not separate: w(k, p) is the
// area of input pixel p (row-major index) that output cell k (row-major)
// covers once mapped onto the detector (a turned square; polygon clipping,
// exact to round-off), as a fraction of the pixel. Cell k's entries are
// index[e], weight[e] for e in [start[k], start[k + 1]).
struct OverlapMatrix {
  int rows = 0, cols = 0;  // the input image
  std::vector<int> start, index;
  std::vector<double> weight;
};
OverlapMatrix RotatedOverlapWeights(int rows, int cols, const Grid& output, const StretchGeometry& geometry);

// The stretch of a rows x cols image with `geometry` onto `output`, prepared
// once (weights, coverage) and applied to any number of images: separable
// bands when rotation = 0, else one sparse row per cell. Both conserve flux:
// every input pixel's weights add up to the fraction of it on the grid.
// Throws InvalidArgument for a non-positive pitch, a zero or non-finite
// scale, a non-finite shift or rotation, or an empty image.
class StretchPlan {
 public:
  StretchPlan(int rows, int cols, const StretchGeometry& geometry, const Grid& output);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  const Grid& output() const { return output_; }
  const StretchGeometry& geometry() const { return geometry_; }
  bool separable() const { return geometry_.rotation == 0.0; }
  // Separable weights (separable() only): output columns from input
  // columns, output rows from input rows.
  const OverlapBands& bands_x() const { return bands_x_; }
  const OverlapBands& bands_y() const { return bands_y_; }
  // Rotated weights (!separable() only).
  const OverlapMatrix& matrix() const { return matrix_; }

  // Electrons per unit area (e- / m^2) on output(): each cell collects the
  // flux of the input over its footprint, divided by the cell's area.
  RealArray<double> Resample(const RealArray<double>& image) const;
  // The fraction of each output cell the image covers: Resample of an image
  // of ones times a pixel's area on the grid, (|S| pitch)^2.
  const RealArray<double>& coverage() const { return coverage_; }
  // The fraction of each input pixel that lands on the grid (1 inside it).
  const RealArray<double>& pixels_on_grid() const { return on_grid_; }

 private:
  int rows_ = 0, cols_ = 0;
  StretchGeometry geometry_;
  Grid output_;
  OverlapBands bands_x_, bands_y_;
  OverlapMatrix matrix_;
  RealArray<double> coverage_, on_grid_;
};

// Flux-conserving resampling: StretchPlan(image's shape, geometry, output).Resample(image).
RealArray<double> ResampleFlux(const RealArray<double>& image, double pixel_pitch,
                               const Grid& output, double scale, double axis_x = 0.0,
                               double axis_y = 0.0, double rotation = 0.0);

// The fraction of each output cell that a rows x cols image covers
// (StretchPlan::coverage).
RealArray<double> ImageCoverage(int rows, int cols, double pixel_pitch, const Grid& output,
                                double scale, double axis_x = 0.0, double axis_y = 0.0,
                                double rotation = 0.0);

// 1 / coverage where it is > 0, else 0: turns a cell's flux into flux over the
// area its pixels cover (the unbiased estimate of the cell's mean where they
// cover only part of it), as both the retrieval and the real-time path do.
RealArray<double> CoveredAreaScale(const RealArray<double>& coverage);

// A plane's weight from a coverage: clamped to [0, 1] against round-off, and
// 1 from 0.999 up, so a cell the pixels fill counts as fully measured.
RealArray<double> WeightFromCoverage(RealArray<double> coverage);

// The grid a channel's plane lives on: `grid` for a free-space plane; for a
// focal one (no z_eff) the Fourier grid of the same size at pitch
// lambda |B| / (N dx). Throws InvalidArgument for a focal channel with B = 0.
Grid PlaneGrid(const MeasuredChannel& channel, const Grid& grid, double wavelength);
// Its stretch geometry: the channel's pitch, S (1 at focus), axis and rotation.
StretchGeometry GeometryOf(const MeasuredChannel& channel);

// One channel's plane with a plan made for its image's shape, its
// GeometryOf and its PlaneGrid (the sensor makes each plan once). The weight
// is the fraction of each cell that valid pixels cover; where they cover
// only part of a cell (at the ROI's edge, next to unusable pixels), the
// cell's flux is theirs over the area they cover, the unbiased estimate, not
// their flux spread over the whole cell. Throws InvalidArgument naming the
// channel for an empty, all-zero or non-finite image, an image of another
// shape than the plan's, or an image whose light all falls off the grid.
Plane StretchChannel(const MeasuredChannel& channel, const StretchPlan& plan);

// Every channel's plane, each plan made on the fly (StretchChannel).
std::vector<Plane> StretchToCommonGrid(const std::vector<MeasuredChannel>& channels,
                                       const Grid& grid, double wavelength);

}  // namespace nlcs
