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

namespace {

// A point in detector pixel coordinates: u along columns, v along rows;
// pixel (r, c) covers [c - 1/2, c + 1/2] x [r - 1/2, r + 1/2].
struct Point {
  double u, v;
};

// Sutherland-Hodgman against one half-plane of a convex polygon: keeps the
// part where sign (coordinate - limit) <= 0 (coordinate u or v). At most
// n + 1 vertices out.
int ClipHalfPlane(const Point* in, int n, bool along_u, double limit, double sign, Point* out) {
  int m = 0;
  for (int a = 0; a < n; ++a) {
    const Point& p = in[a];
    const Point& q = in[(a + 1) % n];
    const double dp = sign * ((along_u ? p.u : p.v) - limit);
    const double dq = sign * ((along_u ? q.u : q.v) - limit);
    if (dp <= 0.0) out[m++] = p;
    if ((dp <= 0.0) != (dq <= 0.0)) {
      const double t = dp / (dp - dq);
      out[m++] = {p.u + t * (q.u - p.u), p.v + t * (q.v - p.v)};
    }
  }
  return m;
}

// The part of a convex polygon inside lo <= coordinate <= hi.
int ClipStrip(const Point* in, int n, bool along_u, double lo, double hi, Point* out) {
  Point middle[12];
  const int m = ClipHalfPlane(in, n, along_u, hi, 1.0, middle);
  return m < 3 ? 0 : ClipHalfPlane(middle, m, along_u, lo, -1.0, out);
}

// Shoelace formula about the first vertex: coordinates of ~1e3 pixels would
// otherwise cancel to ~1e-10 of a pixel's area.
double PolygonArea(const Point* p, int n) {
  double twice = 0.0;
  for (int a = 1; a + 1 < n; ++a) {
    const double u1 = p[a].u - p[0].u, v1 = p[a].v - p[0].v;
    const double u2 = p[a + 1].u - p[0].u, v2 = p[a + 1].v - p[0].v;
    twice += u1 * v2 - u2 * v1;
  }
  return 0.5 * std::abs(twice);
}

void CheckGeometry(int rows, int cols, const StretchGeometry& g, const Grid& output) {
  output.Validate("stretch output grid");
  if (rows < 1 || cols < 1) throw InvalidArgument(Concat("stretch: image ", cols, "x", rows, ": empty"));
  RequirePositive(g.pixel_pitch, "resample input pitch (m)");
  RequireFinite(g.scale, "resample scale S");
  RequireFinite(g.axis_x, "resample axis shift x (pixels)");
  RequireFinite(g.axis_y, "resample axis shift y (pixels)");
  RequireFinite(g.rotation, "resample rotation (rad)");
  if (g.scale == 0.0) throw InvalidArgument("resample scale S = 0: must be non-zero");
}

// Sum over a band's entries that read input sample j, for every j: the
// fraction of each input pixel (along one axis) that lands on the grid.
Eigen::VectorXd ColumnSums(const OverlapBands& bands) {
  Eigen::VectorXd sums = Eigen::VectorXd::Zero(bands.n_in);
  for (size_t k = 0; k < bands.count.size(); ++k) {
    for (int i = 0; i < bands.count[k]; ++i) sums(bands.first[k] + i) += bands.weight[bands.offset[k] + i];
  }
  return sums;
}

}  // namespace

OverlapMatrix RotatedOverlapWeights(int rows, int cols, const Grid& output, const StretchGeometry& g) {
  CheckGeometry(rows, cols, g, output);
  OverlapMatrix m;
  m.rows = rows;
  m.cols = cols;
  // x' (m, on the grid) -> pixel coordinates: R(-rotation) x' / (S pitch) from the axis.
  const double cu = cols / 2 + g.axis_x, cv = rows / 2 + g.axis_y;
  const double k = 1.0 / (g.scale * g.pixel_pitch);
  const double c = std::cos(g.rotation) * k, s = std::sin(g.rotation) * k;
  auto map = [&](double x, double y) { return Point{cu + c * x + s * y, cv - s * x + c * y}; };
  m.start.reserve(static_cast<size_t>(output.NumSamples()) + 1);
  m.start.push_back(0);
  for (int i = 0; i < output.ny; ++i) {
    const double y0 = output.Y(i) - 0.5 * output.dy, y1 = y0 + output.dy;
    for (int j = 0; j < output.nx; ++j) {
      const double x0 = output.X(j) - 0.5 * output.dx, x1 = x0 + output.dx;
      const Point cell[4] = {map(x0, y0), map(x1, y0), map(x1, y1), map(x0, y1)};
      double u_lo = cell[0].u, u_hi = u_lo;
      for (const Point& p : cell) u_lo = std::min(u_lo, p.u), u_hi = std::max(u_hi, p.u);
      const int c0 = std::max(0, static_cast<int>(std::floor(u_lo + 0.5)));
      const int c1 = std::min(cols - 1, static_cast<int>(std::floor(u_hi + 0.5)));
      for (int col = c0; col <= c1; ++col) {
        Point strip[12];
        const int n = ClipStrip(cell, 4, true, col - 0.5, col + 0.5, strip);
        if (n < 3) continue;
        double v_lo = strip[0].v, v_hi = v_lo;
        for (int a = 1; a < n; ++a) v_lo = std::min(v_lo, strip[a].v), v_hi = std::max(v_hi, strip[a].v);
        const int r0 = std::max(0, static_cast<int>(std::floor(v_lo + 0.5)));
        const int r1 = std::min(rows - 1, static_cast<int>(std::floor(v_hi + 0.5)));
        for (int row = r0; row <= r1; ++row) {
          Point piece[12];
          const int q = ClipStrip(strip, n, false, row - 0.5, row + 0.5, piece);
          const double area = q < 3 ? 0.0 : PolygonArea(piece, q);
          if (!(area > 0.0)) continue;
          m.index.push_back(row * cols + col);
          m.weight.push_back(area);  // a pixel's area is 1 in these units
        }
      }
      m.start.push_back(static_cast<int>(m.index.size()));
    }
  }
  return m;
}

StretchPlan::StretchPlan(int rows, int cols, const StretchGeometry& geometry, const Grid& output)
    : rows_(rows), cols_(cols), geometry_(geometry), output_(output) {
  CheckGeometry(rows, cols, geometry, output);
  const StretchGeometry& g = geometry_;
  // A pixel's area on the grid over a cell's: the coverage per unit weight.
  const double pixel_cells = std::pow(std::abs(g.scale) * g.pixel_pitch, 2) / output.CellArea();
  if (separable()) {
    bands_x_ = OverlapWeightBands(output.nx, output.dx, cols, g.pixel_pitch, g.scale, g.axis_x);
    bands_y_ = OverlapWeightBands(output.ny, output.dy, rows, g.pixel_pitch, g.scale, g.axis_y);
    // Along each axis, the fraction of a cell's width the pixels cover: the
    // band's pixel fractions times a pixel's width on the grid.
    auto cover = [&](const OverlapBands& bands, double pitch_out) {
      Eigen::VectorXd v = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(bands.count.size()));
      for (size_t k = 0; k < bands.count.size(); ++k) {
        for (int i = 0; i < bands.count[k]; ++i) v(k) += bands.weight[bands.offset[k] + i];
      }
      return Eigen::VectorXd(v * (std::abs(g.scale) * g.pixel_pitch / pitch_out));
    };
    coverage_ = (cover(bands_y_, output.dy) * cover(bands_x_, output.dx).transpose()).array();
    on_grid_ = (ColumnSums(bands_y_) * ColumnSums(bands_x_).transpose()).array();
  } else {
    matrix_ = RotatedOverlapWeights(rows, cols, output, g);
    coverage_ = RealArray<double>::Zero(output.ny, output.nx);
    on_grid_ = RealArray<double>::Zero(rows, cols);
    for (Eigen::Index k = 0; k < coverage_.size(); ++k) {
      double sum = 0.0;
      for (int e = matrix_.start[k]; e < matrix_.start[k + 1]; ++e) {
        sum += matrix_.weight[e];
        on_grid_.data()[matrix_.index[e]] += matrix_.weight[e];
      }
      coverage_.data()[k] = sum * pixel_cells;
    }
  }
}

RealArray<double> StretchPlan::Resample(const RealArray<double>& image) const {
  NLCS_CHECK(image.rows() == rows_ && image.cols() == cols_, "stretch plan made for ", cols_, "x", rows_,
             " images, given ", image.cols(), "x", image.rows());
  const int rows = rows_, cols = cols_;
  const Grid& output = output_;
  if (!separable()) {
    RealArray<double> cells(output.ny, output.nx);
    for (Eigen::Index k = 0; k < cells.size(); ++k) {
      double sum = 0.0;
      for (int e = matrix_.start[k]; e < matrix_.start[k + 1]; ++e) sum += matrix_.weight[e] * image.data()[matrix_.index[e]];
      cells.data()[k] = sum;
    }
    return cells / output.CellArea();
  }
  const OverlapBands& wx = bands_x_;
  const OverlapBands& wy = bands_y_;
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

RealArray<double> ResampleFlux(const RealArray<double>& image, double pixel_pitch,
                               const Grid& output, double scale, double axis_x, double axis_y,
                               double rotation) {
  const StretchPlan plan(static_cast<int>(image.rows()), static_cast<int>(image.cols()),
                         {pixel_pitch, scale, axis_x, axis_y, rotation}, output);
  return plan.Resample(image);
}

RealArray<double> ImageCoverage(int rows, int cols, double pixel_pitch, const Grid& output,
                                double scale, double axis_x, double axis_y, double rotation) {
  return StretchPlan(rows, cols, {pixel_pitch, scale, axis_x, axis_y, rotation}, output).coverage();
}

RealArray<double> CoveredAreaScale(const RealArray<double>& coverage) {
  return (coverage > 0.0).select(1.0 / coverage.max(std::numeric_limits<double>::min()), 0.0);
}

RealArray<double> WeightFromCoverage(RealArray<double> coverage) {
  coverage = coverage.min(1.0).max(0.0);
  return (coverage > 0.999).select(RealArray<double>::Ones(coverage.rows(), coverage.cols()), coverage);
}

Grid PlaneGrid(const MeasuredChannel& ch, const Grid& grid, double wavelength) {
  if (ch.z_eff && ch.scale) return grid;
  // A focal plane (A = 0) samples the Fourier relation's grid at its own pitch.
  const std::string who = "channel " + ch.name;
  RequirePositive(std::abs(ch.fraunhofer_distance), who + " focal distance B (m)");
  const double lb = wavelength * std::abs(ch.fraunhofer_distance);
  return Grid::Make(grid.nx, grid.ny, lb / (grid.nx * grid.dx), lb / (grid.ny * grid.dy), who + " Fourier grid");
}

StretchGeometry GeometryOf(const MeasuredChannel& ch) {
  return {ch.pixel_pitch, ch.z_eff && ch.scale ? *ch.scale : 1.0, ch.axis_x, ch.axis_y, ch.rotation};
}

Plane StretchChannel(const MeasuredChannel& ch, const StretchPlan& plan) {
  const std::string who = "channel " + ch.name;
  if (ch.electrons.size() == 0) throw InvalidArgument(who + ": empty image");
  RequirePositive(ch.pixel_pitch, who + " pixel pitch (m)");
  if (ch.electrons.rows() != plan.rows() || ch.electrons.cols() != plan.cols()) {
    throw InvalidArgument(Concat(who, ": image is ", ch.electrons.cols(), "x", ch.electrons.rows(),
                                 " pixels, its stretch was prepared for ", plan.cols(), "x", plan.rows()));
  }
  Plane plane;
  plane.name = ch.name;
  if (ch.z_eff && ch.scale) {
    plane.z_eff = *ch.z_eff;
  } else {
    plane.focal = true;
    plane.focal_distance = ch.fraunhofer_distance;
  }
  // Unusable pixels carry no information: zero weight, and their cells'
  // flux comes from the cells' valid parts (below).
  RealArray<double> image = ch.electrons;
  RealArray<double> signed_image;  // unusable pixels 0, negative ones kept; made only if any is negative
  std::vector<Eigen::Index> unusable;  // their indices; the valid-pixel map is made only if any
  double ring_sum = 0.0, all_sum = 0.0, on_grid_sum = 0.0;
  long long ring_count = 0, all_count = 0;
  const RealArray<double>& on_grid = plan.pixels_on_grid();
  for (Eigen::Index r = 0; r < image.rows(); ++r) {  // row-major: rows outer
    for (Eigen::Index c = 0; c < image.cols(); ++c) {
      const double v = image(r, c);
      const bool saturated = ch.saturation > 0 && v >= ch.saturation;
      if (!std::isfinite(v) || saturated) {
        image(r, c) = 0.0;
        if (signed_image.size() > 0) signed_image(r, c) = 0.0;
        unusable.push_back(r * image.cols() + c);
        continue;
      }
      // Raw values (negative read noise included) keep the ring's noise mean
      // at 0, and the noise off the grid from counting as lost light.
      const bool ring = std::min({r, c, image.rows() - 1 - r, image.cols() - 1 - c}) < kEdgeRingPixels;
      if (ring) ring_sum += v, ++ring_count;
      all_sum += v, ++all_count;
      on_grid_sum += v * on_grid(r, c);
      if (v < 0) {
        if (signed_image.size() == 0) signed_image = image;  // pixels before (r, c) are final already
        image(r, c) = 0.0;  // read noise below the bias: no flux, still a measurement
      }
    }
  }
  if (ring_count > 0 && all_sum > 0.0) {
    plane.edge_light = (ring_sum / ring_count) / (all_sum / all_count);
    plane.off_grid = std::clamp(1.0 - on_grid_sum / all_sum, 0.0, 1.0);
  }
  if (!(image.sum() > 0.0)) {
    throw InvalidArgument(Concat(who, ": the image holds no light (all zero, NaN or saturated); "
                                      "check the ROI and the exposure"));
  }
  const Grid& target = plan.output();
  plane.amplitude = plan.Resample(image);
  // Coverage: the fraction of each cell that valid pixels cover (the plan's
  // when every pixel is valid).
  plane.unusable_pixels = static_cast<int>(unusable.size());
  if (unusable.empty()) {
    plane.weight = plan.coverage();
  } else {
    RealArray<double> valid = RealArray<double>::Ones(image.rows(), image.cols());
    for (const Eigen::Index k : unusable) valid.data()[k] = 0.0;
    plane.weight = plan.Resample(valid) * std::pow(std::abs(plan.geometry().scale) * ch.pixel_pitch, 2);
  }
  // Flux over the area the valid pixels cover (at the ROI's edge and next to
  // unusable pixels only part of the cell), not spread over the whole cell.
  plane.amplitude *= CoveredAreaScale(plane.weight);
  // Electrons per cell: e- / m^2 times the cell's area; with negative
  // pixels kept (one more stretch) where there are any.
  const double cell_area = target.dx * target.dy;
  plane.electrons = signed_image.size() == 0
                        ? RealArray<double>(plane.amplitude * cell_area)
                        : RealArray<double>(plan.Resample(signed_image) * CoveredAreaScale(plane.weight) * cell_area);
  plane.cell_variance =
      ch.pixel_variance * cell_area / std::pow(std::abs(plan.geometry().scale) * plan.geometry().pixel_pitch, 2);
  // Cells outside the ROI hold no measurement; cells fully inside weigh 1.
  plane.weight = WeightFromCoverage(std::move(plane.weight));
  const double total = plane.amplitude.sum();
  if (!(total > 0.0)) {
    throw InvalidArgument(Concat(who, ": none of its light falls on the retrieval grid (", target.nx,
                                 " samples of ", target.dx * 1e6, " um in the free-space frame); check the "
                                 "ROI, or widen retrieval.grid or retrieval.pitch"));
  }
  plane.amplitude = (plane.amplitude / total).max(0.0).sqrt();
  return plane;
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
    const StretchPlan plan(static_cast<int>(ch.electrons.rows()), static_cast<int>(ch.electrons.cols()),
                           GeometryOf(ch), PlaneGrid(ch, grid, wavelength));
    planes.push_back(StretchChannel(ch, plan));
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
    if (p.off_grid > kOffGridWarning) {
      warnings.push_back(Concat("channel ", p.name, ": ", percent(p.off_grid),
                                " % of its light falls off the retrieval grid once stretched by S and "
                                "is lost to the retrieval; widen retrieval.grid or retrieval.pitch"));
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
