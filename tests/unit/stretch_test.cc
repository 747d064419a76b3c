// Stretch onto the common grid: unusable pixels and the ROI-border signal
// (light leaving the ROI) are measured and reported per plane.
#include <doctest/doctest.h>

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
