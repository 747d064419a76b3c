#include "retrieval/stretch.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "core/error.h"

namespace nlcs {

OverlapBands OverlapWeightBands(int n_out, double pitch_out, int n_in, double pitch_in, double scale,
                                double axis_shift) {
  OverlapBands bands;
  bands.n_in = n_in;
  const double centre = n_in / 2 + axis_shift;
  for (int k = 0; k < n_out; ++k) {
    const double x = (k - n_out / 2) * pitch_out;
    double lo = (x - 0.5 * pitch_out) / scale, hi = (x + 0.5 * pitch_out) / scale;
    if (lo > hi) std::swap(lo, hi);
    // Input pixel j covers [(j - centre - 1/2) p, (j - centre + 1/2) p].
    const int j0 = std::max(0, static_cast<int>(std::floor(lo / pitch_in + centre + 0.5)));
    const int j1 = std::min(n_in - 1, static_cast<int>(std::floor(hi / pitch_in + centre + 0.5)));
    bands.first.push_back(0);
    bands.count.push_back(0);
    bands.offset.push_back(static_cast<int>(bands.weight.size()));
    for (int j = j0; j <= j1; ++j) {
      const double a = (j - centre - 0.5) * pitch_in, b = a + pitch_in;
      const double overlap = std::min(hi, b) - std::max(lo, a);
      if (!(overlap > 0)) {
        if (bands.count.back() == 0) continue;  // not yet in the band
        break;                                  // past it
      }
      if (bands.count.back() == 0) bands.first.back() = j;
      bands.weight.push_back(overlap / pitch_in);
      ++bands.count.back();
    }
  }
  return bands;
}

RealArray<double> ResampleFlux(const RealArray<double>& image, double pixel_pitch,
                               const Grid& output, double scale, double axis_x, double axis_y) {
  RequirePositive(pixel_pitch, "resample input pitch (m)");
  RequireFinite(scale, "resample scale S");
  RequireFinite(axis_x, "resample axis shift x (pixels)");
  RequireFinite(axis_y, "resample axis shift y (pixels)");
  if (scale == 0.0) throw InvalidArgument("resample scale S = 0: must be non-zero");
  const int rows = static_cast<int>(image.rows()), cols = static_cast<int>(image.cols());
  const OverlapBands wx = OverlapWeightBands(output.nx, output.dx, cols, pixel_pitch, scale, axis_x);
  const OverlapBands wy = OverlapWeightBands(output.ny, output.dy, rows, pixel_pitch, scale, axis_y);
  // Electrons per output cell, wy image wx^T, as two banded passes (a few
  // input pixels per cell, against every pixel in a dense product): each
  // input row onto the output columns, then those rows onto the output rows.
  RealArray<double> pass(rows, output.nx);
  for (int i = 0; i < rows; ++i) {
    const double* in = image.data() + std::ptrdiff_t(i) * cols;
    double* out = pass.data() + std::ptrdiff_t(i) * output.nx;
    for (int k = 0; k < output.nx; ++k) {
      const double* w = wx.weight.data() + wx.offset[k];
      const double* x = in + wx.first[k];
      double sum = 0.0;
      for (int j = 0; j < wx.count[k]; ++j) sum += w[j] * x[j];
      out[k] = sum;
    }
  }
  RealArray<double> cells = RealArray<double>::Zero(output.ny, output.nx);
  for (int k = 0; k < output.ny; ++k) {
    double* out = cells.data() + std::ptrdiff_t(k) * output.nx;
    for (int j = 0; j < wy.count[k]; ++j) {
      const double w = wy.weight[wy.offset[k] + j];
      const double* in = pass.data() + std::ptrdiff_t(wy.first[k] + j) * output.nx;
      for (int x = 0; x < output.nx; ++x) out[x] += w * in[x];
    }
  }
  // Per unit area.
  return cells / output.CellArea();
}

RealArray<double> ImageCoverage(int rows, int cols, double pixel_pitch, const Grid& output,
                                double scale, double axis_x, double axis_y) {
  RequirePositive(pixel_pitch, "coverage input pitch (m)");
  RequireFinite(scale, "coverage scale S");
  if (scale == 0.0) throw InvalidArgument("coverage scale S = 0: must be non-zero");
  // Along each axis, the fraction of a cell's width the pixels cover: the
  // band's pixel fractions times a pixel's width on the grid.
  auto axis = [&](int n_out, double pitch_out, int n_in, double shift) {
    const OverlapBands bands = OverlapWeightBands(n_out, pitch_out, n_in, pixel_pitch, scale, shift);
    Eigen::VectorXd c = Eigen::VectorXd::Zero(n_out);
    for (int k = 0; k < n_out; ++k) {
      for (int i = 0; i < bands.count[k]; ++i) c(k) += bands.weight[bands.offset[k] + i];
    }
    return Eigen::VectorXd(c * (std::abs(scale) * pixel_pitch / pitch_out));
  };
  const Eigen::VectorXd cx = axis(output.nx, output.dx, cols, axis_x);
  const Eigen::VectorXd cy = axis(output.ny, output.dy, rows, axis_y);
  return (cy * cx.transpose()).array();
}

RealArray<double> CoveredAreaScale(const RealArray<double>& coverage) {
  return (coverage > 0.0).select(1.0 / coverage.max(std::numeric_limits<double>::min()), 0.0);
}

RealArray<double> WeightFromCoverage(RealArray<double> coverage) {
  coverage = coverage.min(1.0).max(0.0);
  return (coverage > 0.999).select(RealArray<double>::Ones(coverage.rows(), coverage.cols()), coverage);
}

std::vector<Plane> StretchToCommonGrid(const std::vector<MeasuredChannel>& channels,
                                       const Grid& grid, double wavelength) {
  grid.Validate("retrieval grid");
  RequirePositive(wavelength, "wavelength (m)");
  if (channels.empty()) throw InvalidArgument("retrieval needs at least one channel image");
  std::vector<Plane> planes;
  for (const MeasuredChannel& ch : channels) {
    const std::string who = "channel " + ch.name;
    if (ch.electrons.size() == 0) throw InvalidArgument(who + ": empty image");
    RequirePositive(ch.pixel_pitch, who + " pixel pitch (m)");
    Plane plane;
    plane.name = ch.name;
    // Unusable pixels carry no information: zero weight, and their cells'
    // flux comes from the cells' valid parts (below).
    RealArray<double> image = ch.electrons;
    std::vector<Eigen::Index> unusable;  // their indices; the valid-pixel map is made only if any
    double ring_sum = 0.0, all_sum = 0.0;
    long long ring_count = 0, all_count = 0;
    for (Eigen::Index r = 0; r < image.rows(); ++r) {  // row-major: rows outer
      for (Eigen::Index c = 0; c < image.cols(); ++c) {
        const double v = image(r, c);
        const bool saturated = ch.saturation > 0 && v >= ch.saturation;
        if (!std::isfinite(v) || saturated) {
          image(r, c) = 0.0;
          unusable.push_back(r * image.cols() + c);
          continue;
        }
        // Raw values (negative read noise included) keep the ring's noise mean at 0.
        const bool ring = std::min({r, c, image.rows() - 1 - r, image.cols() - 1 - c}) < kEdgeRingPixels;
        if (ring) ring_sum += v, ++ring_count;
        all_sum += v, ++all_count;
        if (v < 0) image(r, c) = 0.0;  // read noise below the bias: no flux, still a measurement
      }
    }
    if (ring_count > 0 && all_sum > 0.0) {
      plane.edge_light = (ring_sum / ring_count) / (all_sum / all_count);
    }
    if (!(image.sum() > 0.0)) {
      throw InvalidArgument(Concat(who, ": the image holds no light (all zero, NaN or saturated); "
                                        "check the ROI and the exposure"));
    }
    // Free-space planes stretch by S onto the grid; a focal plane (A = 0)
    // samples the Fourier relation's grid at its own pitch.
    Grid target = grid;
    double scale = 1.0;
    if (ch.z_eff && ch.scale) {
      plane.z_eff = *ch.z_eff;
      scale = *ch.scale;
    } else {
      plane.focal = true;
      plane.focal_distance = ch.fraunhofer_distance;
      RequirePositive(std::abs(ch.fraunhofer_distance), who + " focal distance B (m)");
      const double lb = wavelength * std::abs(ch.fraunhofer_distance);
      target = Grid::Make(grid.nx, grid.ny, lb / (grid.nx * grid.dx), lb / (grid.ny * grid.dy),
                          who + " Fourier grid");
    }
    plane.amplitude = ResampleFlux(image, ch.pixel_pitch, target, scale, ch.axis_x, ch.axis_y);
    // Coverage: the fraction of each cell that valid pixels cover (separable
    // when every pixel is valid).
    plane.unusable_pixels = static_cast<int>(unusable.size());
    if (unusable.empty()) {
      plane.weight = ImageCoverage(static_cast<int>(image.rows()), static_cast<int>(image.cols()),
                                   ch.pixel_pitch, target, scale, ch.axis_x, ch.axis_y);
    } else {
      RealArray<double> valid = RealArray<double>::Ones(image.rows(), image.cols());
      for (const Eigen::Index k : unusable) valid.data()[k] = 0.0;
      plane.weight = ResampleFlux(valid, ch.pixel_pitch, target, scale, ch.axis_x, ch.axis_y) *
                     std::pow(std::abs(scale) * ch.pixel_pitch, 2);
    }
    // Flux over the area the valid pixels cover (at the ROI's edge and next to
    // unusable pixels only part of the cell), not spread over the whole cell.
    plane.amplitude *= CoveredAreaScale(plane.weight);
    // Cells outside the ROI hold no measurement; cells fully inside weigh 1.
    plane.weight = WeightFromCoverage(std::move(plane.weight));
    const double total = plane.amplitude.sum();
    if (!(total > 0.0)) {
      throw InvalidArgument(Concat(who, ": none of its light falls on the retrieval grid (", grid.nx, " samples of ",
                                   grid.dx * 1e6, " um in the free-space frame); check the ROI, or widen "
                                   "retrieval.grid or retrieval.pitch"));
    }
    plane.amplitude = (plane.amplitude / total).max(0.0).sqrt();
    planes.push_back(std::move(plane));
  }
  return planes;
}

std::vector<std::string> PlaneWarnings(const std::vector<Plane>& planes) {
  std::vector<std::string> warnings;
  auto percent = [](double fraction) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f", 100.0 * fraction);
    return std::string(text);
  };
  for (const Plane& p : planes) {
    if (p.unusable_pixels > 0) {
      warnings.push_back(Concat("channel ", p.name, ": ", p.unusable_pixels,
                                " saturated or non-finite pixel(s) given zero weight; shorten the "
                                "exposure if they are saturated"));
    }
    if (p.edge_light > kEdgeLightWarning) {
      warnings.push_back(Concat("channel ", p.name, ": the ROI's ", kEdgeRingPixels,
                                "-pixel border averages ", percent(p.edge_light),
                                " % of the ROI's mean signal: light leaves the ROI and biases the "
                                "retrieval; widen detector.roi_margin or the ROI"));
    }
  }
  return warnings;
}

}  // namespace nlcs
