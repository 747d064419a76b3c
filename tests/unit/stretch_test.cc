// Stretch onto the common grid: unusable pixels and the ROI-border signal
// (light leaving the ROI) are measured and reported per plane.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "retrieval/stretch.h"
#include "test_util.h"

using namespace nlcs;

namespace {

// A 64-pixel ROI of 10 um pixels holding a Gaussian spot (sigma 5 pixels) at its centre.
MeasuredChannel Spot(const std::string& name) {
  MeasuredChannel ch;
  ch.name = name;
  ch.pixel_pitch = 10e-6;
  ch.z_eff = 0.2;
  ch.scale = 1.5;
  ch.electrons.resize(64, 64);
  for (int r = 0; r < 64; ++r)
    for (int c = 0; c < 64; ++c) ch.electrons(r, c) = 1e4 * std::exp(-(std::pow(r - 32, 2) + std::pow(c - 32, 2)) / 50.0);
  return ch;
}

const Grid kGrid = Grid::Square(64, 20e-6);

// OverlapWeightBands as a dense n_out x n_in matrix.
Eigen::MatrixXd Dense(const OverlapBands& bands) {
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(bands.first.size()), bands.n_in);
  for (Eigen::Index k = 0; k < w.rows(); ++k) {
    for (int i = 0; i < bands.count[k]; ++i) w(k, bands.first[k] + i) = bands.weight[bands.offset[k] + i];
  }
  return w;
}

}  // namespace

TEST_CASE("a spot well inside its ROI has no border signal and draws no warning") {
  const std::vector<Plane> planes = StretchToCommonGrid({Spot("a")}, kGrid, 633e-9);
  // The ring is >= 30 pixels (6 sigma) from the centre: exp(-18) ~ 1.5e-8 of the peak.
  CHECK(planes[0].edge_light < 1e-6);
  CHECK(planes[0].unusable_pixels == 0);
  CHECK(PlaneWarnings(planes).empty());
}

TEST_CASE("zero-mean read noise does not fake a border signal") {
  MeasuredChannel ch = Spot("noisy");
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 10.0);  // 1e-3 of the peak, negative values kept
  for (Eigen::Index k = 0; k < ch.electrons.size(); ++k) ch.electrons.data()[k] += noise(rng);
  const std::vector<Plane> planes = StretchToCommonGrid({ch}, kGrid, 633e-9);
  // Ring mean: 0 +- 10 / sqrt(496) e; ROI mean ~ 1e4 * 2 pi 25 / 4096 = 38 e, so |edge_light| ~ 0.01 at most.
  CHECK(std::abs(planes[0].edge_light) < 0.2 * kEdgeLightWarning);
  CHECK(PlaneWarnings(planes).empty());
}

TEST_CASE("light filling the ROI to its border is reported with the channel and what to do") {
  MeasuredChannel ch = Spot("z350");
  ch.electrons.setConstant(500.0);  // uniform: the border is as bright as the mean
  const std::vector<Plane> planes = StretchToCommonGrid({Spot("z200"), ch}, kGrid, 633e-9);
  CHECK(planes[1].edge_light == doctest::Approx(1.0).epsilon(1e-12));
  const std::vector<std::string> w = PlaneWarnings(planes);
  REQUIRE(w.size() == 1);
  CHECK(w[0] == "channel z350: the ROI's 2-pixel border averages 100.0 % of the ROI's mean signal: "
                "light leaves the ROI and biases the retrieval; widen detector.roi_margin or the ROI");
}

TEST_CASE("saturated and non-finite pixels get zero weight and are counted") {
  MeasuredChannel ch = Spot("sat");
  ch.saturation = 9000.0;  // the spot's core (peak 1e4) is saturated
  ch.electrons(0, 0) = std::numeric_limits<double>::quiet_NaN();
  int expected = 1;
  for (Eigen::Index k = 0; k < ch.electrons.size(); ++k) expected += ch.electrons.data()[k] >= 9000.0;
  REQUIRE(expected > 1);
  const std::vector<Plane> planes = StretchToCommonGrid({ch}, kGrid, 633e-9);
  CHECK(planes[0].unusable_pixels == expected);
  CHECK(planes[0].amplitude.allFinite());
  // The saturated core maps onto the grid's centre (the optical axis): no information there.
  CHECK(planes[0].weight(32, 32) < 0.5);
  CHECK(planes[0].weight(32, 12) == 1.0);  // 0.4 mm off axis: inside the ROI (0.48 mm half-width on the grid)
  CHECK(planes[0].weight(32, 2) == 0.0);   // 0.6 mm: outside it, no measurement
  const std::vector<std::string> w = PlaneWarnings(planes);
  REQUIRE(w.size() == 1);
  CHECK(w[0].find("channel sat: ") == 0);
  CHECK(w[0].find(" saturated or non-finite pixel(s) given zero weight") != std::string::npos);
}

// The weight is the fraction of each grid cell that valid pixels cover (box
// overlaps, so the fractions are exact): here 10 um pixels stretched by S =
// 1.5 are 15 um squares on a grid of 20 um cells. A NaN pixel inside one cell
// takes (15/20)^2 of it; the ROI's edge at -487.5 um covers 17.5 of cell 8's
// 20 um; and the weights add up to the valid pixels' area in cells.
TEST_CASE("a plane's weight is the fraction of each grid cell that valid pixels cover") {
  MeasuredChannel ch = Spot("cover");
  ch.electrons.setConstant(100.0);
  ch.electrons(20, 20) = std::numeric_limits<double>::quiet_NaN();  // -180 um on the grid: inside cell 23
  const std::vector<Plane> planes = StretchToCommonGrid({ch}, kGrid, 633e-9);
  const RealArray<double>& w = planes[0].weight;
  CHECK(w(23, 23) == doctest::Approx(1.0 - 0.5625).epsilon(1e-12));
  CHECK(w(32, 8) == doctest::Approx(0.875).epsilon(1e-12));
  CHECK(w(32, 32) == 1.0);
  CHECK(w(32, 7) == 0.0);
  CHECK(w.minCoeff() >= 0.0);
  CHECK(w.maxCoeff() <= 1.0);
  // (64 x 15 um / 20 um)^2 cells, less the NaN pixel's 0.5625 (1e-9: rounding over 4096 cells).
  CHECK(w.sum() == doctest::Approx(48.0 * 48.0 - 0.5625).epsilon(1e-9));
  // The NaN pixel's cell and the ROI's edge cell get their valid part's
  // flux density, the uniform level's, not 0.4375 or 0.875 of it (1e-12:
  // round-off of the box overlaps).
  const RealArray<double>& a = planes[0].amplitude;
  CHECK(a(23, 23) == doctest::Approx(a(32, 32)).epsilon(1e-12));
  CHECK(a(23, 24) == doctest::Approx(a(32, 32)).epsilon(1e-12));
  CHECK(a(32, 8) == doctest::Approx(a(32, 32)).epsilon(1e-12));
  CHECK(a(32, 7) == 0.0);
}

// The ROI's coverage from the two axes' bands is what resampling an image of
// ones gives, times a pixel's area on the grid, for stretches and mirrors
// with the axis off the ROI's centre (1e-12: round-off of the sums).
TEST_CASE("ImageCoverage is the resampled image of ones, separably") {
  for (const double scale : {1.5, -2.25, 0.8}) {
    for (const double shift : {0.0, 0.37}) {
      const RealArray<double> ones = RealArray<double>::Ones(40, 52);
      const RealArray<double> direct =
          ResampleFlux(ones, 10e-6, kGrid, scale, shift, -shift) * std::pow(std::abs(scale) * 10e-6, 2);
      const RealArray<double> separable = ImageCoverage(40, 52, 10e-6, kGrid, scale, shift, -shift);
      CHECK((separable - direct).abs().maxCoeff() < 1e-12);
      CHECK(separable.maxCoeff() == doctest::Approx(1.0).epsilon(1e-12));
      CHECK(separable.minCoeff() == 0.0);
    }
  }
  CHECK_THROWS_AS(ImageCoverage(4, 4, 10e-6, kGrid, 0.0), InvalidArgument);
}

TEST_CASE("an image whose light all lands off the grid is refused, not turned into NaN") {
  MeasuredChannel ch = Spot("z380");
  ch.electrons.setZero();
  ch.electrons(0, 0) = 1e4;  // light only in a corner pixel
  ch.scale = 3.75;           // 31 pixels x 10 um x 3.75 = 1.2 mm off axis: beyond the 0.64 mm half-grid
  CHECK_THROWS_WITH_AS(StretchToCommonGrid({ch}, kGrid, 633e-9),
                       "channel z380: none of its light falls on the retrieval grid (64 samples of 20 um in the "
                       "free-space frame); check the ROI, or widen retrieval.grid or retrieval.pitch",
                       InvalidArgument);
}


TEST_CASE("the banded flux-conserving stretch equals the dense product, conserves flux and mirrors for S < 0") {
  // A 37 x 41 image (odd, non-square) of 10 um pixels onto a 64^2 grid of
  // 24 um cells at S = 1.7, the axis off the centre pixel by a fraction.
  const RealArray<double> image = test::RandomReal(37, 41, 5).abs();
  const Grid grid = Grid::Square(64, 24e-6);
  const double pitch = 10e-6, scale = 1.7, ax = 0.3, ay = -1.25;
  const RealArray<double> banded = ResampleFlux(image, pitch, grid, scale, ax, ay);
  // The dense route: wy image wx^T / cell area.
  const Eigen::MatrixXd wx = Dense(OverlapWeightBands(grid.nx, grid.dx, 41, pitch, scale, ax));
  const Eigen::MatrixXd wy = Dense(OverlapWeightBands(grid.ny, grid.dy, 37, pitch, scale, ay));
  const Eigen::MatrixXd dense = wy * image.matrix() * wx.transpose() / grid.CellArea();
  // Sums of a few O(1) products in another order: round-off.
  CHECK((banded.matrix() - dense).cwiseAbs().maxCoeff() <= 1e-12 * dense.cwiseAbs().maxCoeff());
  // The stretched image (41 x 10 um x 1.7 = 0.70 mm) lies inside the grid
  // (1.5 mm): every electron lands in some cell.
  CHECK(banded.sum() * grid.CellArea() == doctest::Approx(image.sum()).epsilon(1e-12));
  // Each cell of the band has the fraction of the pixel it covers: they add
  // up to the pixel's share over the cells, 1 for every pixel.
  const Eigen::VectorXd per_pixel = wx.colwise().sum();
  CHECK((per_pixel.array() - 1.0).abs().maxCoeff() <= 1e-12);
  // S < 0 mirrors about the axis: with the axis on the centre pixel of an odd
  // image, the same as the flipped image at |S|.
  const RealArray<double> square = test::RandomReal(37, 37, 6).abs();
  const RealArray<double> flipped = square.colwise().reverse().rowwise().reverse();
  const RealArray<double> mirrored = ResampleFlux(square, pitch, grid, -scale);
  const RealArray<double> direct = ResampleFlux(flipped, pitch, grid, scale);
  CHECK((mirrored - direct).abs().maxCoeff() <= 1e-12 * direct.abs().maxCoeff());
}

// The rotated stretch's weights (polygon overlaps) at rotation 0 are the
// separable box overlaps: the same image gives the same cells.
TEST_CASE("the rotated stretch at rotation 0 is the separable one") {
  const RealArray<double> image = test::RandomReal(37, 41, 7).abs();
  const Grid grid = Grid::Square(64, 24e-6);
  const StretchGeometry g{10e-6, -1.7, 0.3, -1.25, 0.0};
  const OverlapMatrix m = RotatedOverlapWeights(37, 41, grid, g);
  RealArray<double> cells(grid.ny, grid.nx);
  for (Eigen::Index k = 0; k < cells.size(); ++k) {
    double sum = 0.0;
    for (int e = m.start[k]; e < m.start[k + 1]; ++e) sum += m.weight[e] * image.data()[m.index[e]];
    cells.data()[k] = sum / grid.CellArea();
  }
  const RealArray<double> separable = ResampleFlux(image, g.pixel_pitch, grid, g.scale, g.axis_x, g.axis_y);
  // Clipped areas against products of overlaps: round-off of O(1) sums.
  CHECK((cells - separable).abs().maxCoeff() <= 1e-12 * separable.abs().maxCoeff());
}

// A pattern turned by -theta on the detector (as the simulator makes a
// channel rotated by theta) is turned back by the stretch: an elongated
// Gaussian's covariance comes out diagonal, S^2 diag(sa^2, sb^2), and a
// stretch that ignores the rotation leaves the closed-form cross term
// -S^2 (sa^2 - sb^2) sin(2 theta) / 2. Flux is conserved to round-off.
TEST_CASE("the stretch undoes a calibrated rotation, flux-conserving (rotated Gaussian)") {
  const int n = 101;  // +-5.6 sigma along the long axis: the truncation is ~1e-7 of the moments
  const double pitch = 10e-6, scale = 1.6, theta = 0.35;  // 20 degrees
  const double sa = 9.0 * pitch, sb = 4.0 * pitch;        // m, on the detector
  RealArray<double> image(n, n);
  const double c = std::cos(theta), s = std::sin(theta);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double ux = (j - n / 2) * pitch, uy = (i - n / 2) * pitch;
      // I(u) = I0(R(theta) u): the unrotated pattern I0 turned by -theta.
      const double x = c * ux - s * uy, y = s * ux + c * uy;
      image(i, j) = std::exp(-0.5 * (x * x / (sa * sa) + y * y / (sb * sb)));
    }
  }
  // 2.3 mm holds the stretched image (1.6 mm square, 2.1 mm across once turned by 20 degrees).
  const Grid grid = Grid::Square(192, 12e-6);
  auto moments = [&](const RealArray<double>& out) {
    double sum = 0, xx = 0, yy = 0, xy = 0;
    for (int i = 0; i < grid.ny; ++i) {
      for (int j = 0; j < grid.nx; ++j) {
        sum += out(i, j);
        xx += out(i, j) * grid.X(j) * grid.X(j);
        yy += out(i, j) * grid.Y(i) * grid.Y(i);
        xy += out(i, j) * grid.X(j) * grid.Y(i);
      }
    }
    return std::array<double, 4>{sum, xx / sum, yy / sum, xy / sum};
  };
  const std::array<double, 4> back = moments(ResampleFlux(image, pitch, grid, scale, 0.0, 0.0, theta));
  const std::array<double, 4> ignored = moments(ResampleFlux(image, pitch, grid, scale));
  const double split = scale * scale * (sa * sa - sb * sb);  // xx - yy of the unrotated pattern
  // Every input pixel lands inside the grid: the flux is the image's (round-off).
  CHECK(back[0] * grid.CellArea() == doctest::Approx(image.sum()).epsilon(1e-12));
  // Pixel and cell boxes add isotropic variance (p^2/12, d^2/12), which
  // cancels in xx - yy and never enters xy; what is left is the Gaussian's
  // sampling at 4-9 pixels per sigma: 1e-3 of the split.
  CHECK(std::abs(back[3]) < 1e-3 * split);
  CHECK(back[1] - back[2] == doctest::Approx(split).epsilon(1e-3));
  // Ignored, the cross term is the closed form's (a sign error would double it).
  CHECK(ignored[3] == doctest::Approx(-0.5 * split * std::sin(2 * theta)).epsilon(1e-3));
  // The prepared plan's coverage and on-grid fractions agree with the weights.
  const StretchPlan plan(n, n, {pitch, scale, 0.0, 0.0, theta}, grid);
  CHECK(!plan.separable());
  CHECK((plan.pixels_on_grid() - 1.0).abs().maxCoeff() < 1e-12);
  const double covered = plan.coverage().sum() * grid.CellArea();
  CHECK(covered == doctest::Approx(n * n * std::pow(scale * pitch, 2)).epsilon(1e-12));
}

TEST_CASE("light the stretch puts off the retrieval grid is measured and warned about") {
  MeasuredChannel ch = Spot("z220");
  ch.electrons.setConstant(100.0);  // uniform over 64 x 10 um = 0.64 mm on the detector
  ch.scale = 2.4;                   // 1.54 mm on a 1.28 mm grid: 1 - (1.28/1.536)^2 = 30.6 % off
  const std::vector<Plane> planes = StretchToCommonGrid({ch}, kGrid, 633e-9);
  CHECK(planes[0].off_grid == doctest::Approx(1.0 - std::pow(1.28 / 1.536, 2)).epsilon(1e-9));
  const std::vector<std::string> w = PlaneWarnings(planes);
  REQUIRE(w.size() == 2);  // and the ROI border's
  CHECK(w[0] == "channel z220: 30.6 % of its light falls off the retrieval grid once stretched by S and is "
                "lost to the retrieval; widen retrieval.grid or retrieval.pitch");
  // Zero-mean read noise off the grid is not counted as lost light.
  MeasuredChannel noisy = Spot("noisy");
  noisy.scale = 2.4;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 10.0);
  for (Eigen::Index k = 0; k < noisy.electrons.size(); ++k) noisy.electrons.data()[k] += noise(rng);
  // The spot (sigma 5 px = 120 um on the grid) is well inside; the noise's
  // sum off the grid is 0 +- 10 sqrt(1900) = 440 e- against 1.6e6 e-.
  CHECK(StretchToCommonGrid({noisy}, kGrid, 633e-9)[0].off_grid < 1e-3);
}
