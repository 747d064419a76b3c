#include "sim/dm.h"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <random>

#include "core/error.h"
#include "optics/zernike.h"

using namespace nlcs;

#define CHECK_THROWS_SAYING(expr, text) \
  CHECK_THROWS_WITH_AS(expr, doctest::Contains(text), InvalidArgument)

namespace {

constexpr double kPitch = 400e-6;   // m on the DM
constexpr double kLambda = 633e-9;  // m
constexpr int kAcross = 12;
// One pitch spans kSamplesPerPitch pupil samples and the pupil (11 pitches)
// 110, so every actuator centre, at half-integer pitches for 12 across,
// falls on a sample (5.5 * 10 = 55 is whole).
constexpr int kSamplesPerPitch = 10;
constexpr int kGridSide = 128;
constexpr double kDiameter = 4.4e-3;  // m: unit magnification, 11 pitches
constexpr double kDx = kDiameter / ((kAcross - 1) * kSamplesPerPitch);

DmConfig MultiDm() {
  DmConfig c;
  c.enabled = true;
  c.actuators_across = kAcross;
  c.pitch = kPitch;
  c.mask = "square-minus-corners";
  c.coupling = 0.15;
  c.stroke = 3.5e-6;
  return c;
}

Grid PupilGrid() { return Grid::Square(kGridSide, kDx); }

int ActiveIndex(const DeformableMirror& dm, int row, int col) {
  const auto& idx = dm.actuator_indices();
  for (int p = 0; p < static_cast<int>(idx.size()); ++p) {
    if (idx[p].first == row && idx[p].second == col) return p;
  }
  return -1;
}

// Grid sample (i, j) nearest a pupil position.
std::pair<int, int> Sample(const Grid& g, double x, double y) {
  return {static_cast<int>(std::lround(y / g.dy)) + g.ny / 2,
          static_cast<int>(std::lround(x / g.dx)) + g.nx / 2};
}

// Least-squares coefficient of Z_j in w over the disk samples.
double ZernikeCoefficient(const RealArray<double>& w, int j, const Grid& grid, double radius) {
  const RealArray<double> z = ZernikeOnGrid(j, grid, radius);
  return (w * z).sum() / z.square().sum();
}

Eigen::VectorXd RandomCommand(int k, double amplitude, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  Eigen::VectorXd c(k);
  for (int p = 0; p < k; ++p) c(p) = u(rng);
  return c;
}

}  // namespace

TEST_CASE("DM geometry: actuator counts per mask, centred positions one pitch apart") {
  const Grid grid = PupilGrid();
  DmConfig config = MultiDm();
  const DeformableMirror multi(config, grid, kDiameter);
  CHECK(multi.num_actuators() == 140);
  config.mask = "square";
  CHECK(DeformableMirror(config, grid, kDiameter).num_actuators() == 144);
  config.mask = "circle";
  const DeformableMirror circle(config, grid, kDiameter);
  MESSAGE("12x12 circle mask keeps ", circle.num_actuators(), " actuators");
  CHECK(circle.num_actuators() < 140);
  CHECK(circle.num_actuators() % 4 == 0);  // the mask has the square's 4-fold symmetry

  CHECK(multi.pupil_to_dm_scale() == doctest::Approx((kAcross - 1) * kPitch / kDiameter));
  double sum_x = 0, sum_y = 0;
  const auto& pos = multi.actuator_positions();
  const auto& idx = multi.actuator_indices();
  REQUIRE(pos.size() == 140);
  for (size_t p = 0; p < pos.size(); ++p) {
    sum_x += pos[p].first;
    sum_y += pos[p].second;
    // Row-major order of the grid, row along y.
    if (p > 0)
      CHECK(idx[p - 1].first * kAcross + idx[p - 1].second <
            idx[p].first * kAcross + idx[p].second);
    const double x_dm = pos[p].first * multi.pupil_to_dm_scale();
    const double y_dm = pos[p].second * multi.pupil_to_dm_scale();
    // 1e-12 of a pitch: only rounding separates these from the closed form.
    CHECK(x_dm == doctest::Approx((idx[p].second - 5.5) * kPitch).epsilon(1e-12).scale(kPitch));
    CHECK(y_dm == doctest::Approx((idx[p].first - 5.5) * kPitch).epsilon(1e-12).scale(kPitch));
  }
  // Centred: the mean position is the axis to rounding (1e-15 m on 2 mm positions).
  CHECK(std::abs(sum_x / pos.size()) < 1e-15);
  CHECK(std::abs(sum_y / pos.size()) < 1e-15);
  // Neighbours in a row are one pitch apart on the DM.
  const int a = ActiveIndex(multi, 5, 5), b = ActiveIndex(multi, 5, 6);
  CHECK((pos[b].first - pos[a].first) * multi.pupil_to_dm_scale() ==
        doctest::Approx(kPitch).epsilon(1e-12));
  // The 4 corners are what "square-minus-corners" drops.
  CHECK(ActiveIndex(multi, 0, 0) == -1);
  CHECK(ActiveIndex(multi, 11, 11) == -1);
  CHECK(ActiveIndex(multi, 0, 1) == 0);
  // The pupil edge passes through the outermost actuator centres on the axes.
  CHECK(pos[ActiveIndex(multi, 5, 11)].first == doctest::Approx(0.5 * kDiameter));
}

TEST_CASE("DM single poke: peak at the commanded height, coupling one pitch away") {
  const Grid grid = PupilGrid();
  DeformableMirror dm(MultiDm(), grid, kDiameter);
  const int p = ActiveIndex(dm, 5, 5);
  const double height = 1.5e-6;  // within the 3.5 um stroke
  Eigen::VectorXd command = Eigen::VectorXd::Zero(dm.num_actuators());
  command(p) = height;
  CHECK(dm.SetCommand(command) == 0);
  const RealArray<double>& s = dm.Surface();
  const auto [i, j] =
      Sample(grid, dm.actuator_positions()[p].first, dm.actuator_positions()[p].second);
  // The actuator centre lies exactly on sample (i, j) (see kSamplesPerPitch)
  // and only one actuator is poked, so no neighbour adds to the peak: it is
  // exp(0) * height up to rounding. 1e-12 instead of 1 % because nothing is
  // interpolated.
  CHECK(s(i, j) == doctest::Approx(height).epsilon(1e-12));
  Eigen::Index imax = 0, jmax = 0;
  CHECK(s.maxCoeff(&imax, &jmax) == doctest::Approx(height).epsilon(1e-12));
  CHECK(imax == i);
  CHECK(jmax == j);
  const int d = kSamplesPerPitch;
  const double along[] = {s(i, j + d), s(i, j - d), s(i + d, j), s(i - d, j)};
  for (double v : along) {
    // Same reasoning: the Gaussian is evaluated exactly one pitch out.
    CHECK(v / height == doctest::Approx(0.15).epsilon(1e-12));
  }
  // Separable Gaussian: the diagonal neighbour (sqrt 2 pitches) sees coupling^2.
  CHECK(s(i + d, j + d) / height == doctest::Approx(0.15 * 0.15).epsilon(1e-12));
  MESSAGE("poke peak / height = ", s(i, j) / height,
          ", one pitch away / height = ", s(i, j + d) / height);
}

TEST_CASE("DM commands beyond the stroke are clipped and counted, dead actuators stay at 0") {
  const Grid grid = PupilGrid();
  DmConfig config = MultiDm();
  config.dead_actuators = {0, 70};
  DeformableMirror dm(config, grid, kDiameter);
  Eigen::VectorXd command = Eigen::VectorXd::Constant(dm.num_actuators(), 1e-6);
  command(3) = 5e-6;
  command(4) = -4e-6;
  command(5) = 3.5e-6;  // exactly at the limit: kept, not counted
  command(6) = -3.6e-6;
  command(70) = 9e-6;  // dead: held at 0, not counted as clipped
  CHECK(dm.SetCommand(command) == 3);
  const Eigen::VectorXd& applied = dm.command();
  CHECK(applied(3) == 3.5e-6);
  CHECK(applied(4) == -3.5e-6);
  CHECK(applied(5) == 3.5e-6);
  CHECK(applied(6) == -3.5e-6);
  CHECK(applied(7) == 1e-6);
  CHECK(applied(0) == 0.0);
  CHECK(applied(70) == 0.0);

  // Commanding only dead actuators leaves a flat mirror; the cached surface
  // from the previous command must not survive.
  const double before = dm.Surface().abs().maxCoeff();
  CHECK(before > 0.0);
  Eigen::VectorXd only_dead = Eigen::VectorXd::Zero(dm.num_actuators());
  only_dead(0) = 2e-6;
  only_dead(70) = -2e-6;
  CHECK(dm.SetCommand(only_dead) == 0);
  CHECK(dm.Surface().abs().maxCoeff() == 0.0);

  // A failed SetCommand leaves the mirror as it was.
  CHECK_THROWS_AS(dm.SetCommand(Eigen::VectorXd::Zero(3)), InvalidArgument);
  CHECK(dm.command().cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("DM reflected phase is 4 pi cos(theta) surface / lambda") {
  const Grid grid = PupilGrid();
  DmConfig config = MultiDm();
  config.incidence_angle = 0.2;  // rad
  DeformableMirror dm(config, grid, kDiameter);
  dm.SetCommand(RandomCommand(dm.num_actuators(), 1e-6, 11));
  const RealArray<double> expected =
      4.0 * std::numbers::pi * std::cos(0.2) * dm.Surface() / kLambda;
  const RealArray<double> phase = dm.Phase(kLambda);
  // Same arithmetic in a different order: rounding only, relative to the largest phase.
  CHECK((phase - expected).abs().maxCoeff() <= 1e-12 * expected.abs().maxCoeff());
  CHECK((dm.Wavefront() - 2 * std::cos(0.2) * dm.Surface()).abs().maxCoeff() <= 1e-20);

  Field in(grid, kLambda);
  in.data.setConstant(std::complex<double>(0.5, 0.0));
  const Field out = dm.Forward(in);
  const ComplexArray<double> expected_field =
      0.5 * phase.unaryExpr([](double p) { return std::polar(1.0, p); });
  CHECK((out.data - expected_field).abs().maxCoeff() < 1e-14);  // rounding in exp(i phase)
}

TEST_CASE("DM normal matrix from separable factors equals A^T A of the influence matrix") {
  // Small case so the dense matrix is cheap: 6 across on a 48^2 grid.
  DmConfig config = MultiDm();
  config.actuators_across = 6;
  config.coupling = 0.3;
  const Grid grid = Grid::Square(48, 1e-4);
  const DeformableMirror dm(config, grid, 4.0e-3);
  const Eigen::MatrixXd a = dm.InfluenceMatrix();
  CHECK(a.rows() == dm.num_pupil_samples());
  CHECK(a.cols() == dm.num_actuators());
  const Eigen::MatrixXd gram = a.transpose() * a;
  // Same sums in a different order: rounding only.
  CHECK((gram - dm.NormalMatrix()).cwiseAbs().maxCoeff() <= 1e-12 * gram.cwiseAbs().maxCoeff());
  // And a column of A is the surface of a unit poke, restricted to the disk.
  Eigen::VectorXd poke = Eigen::VectorXd::Zero(dm.num_actuators());
  poke(7) = 1.0;
  const RealArray<double> s = dm.SurfaceOf(poke);
  int row = 0;
  double worst = 0;
  for (int i = 0; i < grid.ny; ++i)
    for (int j = 0; j < grid.nx; ++j)
      if (dm.pupil_mask()(i, j) > 0) worst = std::max(worst, std::abs(a(row++, 7) - s(i, j)));
  CHECK(worst < 1e-15);
}

TEST_CASE("DM fit: 2 waves PV of x coma (Z8) at 633 nm on the 12x12 Multi-DM") {
  const Grid grid = PupilGrid();
  const auto build_start = std::chrono::steady_clock::now();
  const DeformableMirror dm(MultiDm(), grid, kDiameter);  // precomputes the Gram matrix
  const double build_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - build_start).count();
  const RealArray<double> target = ZernikeWavefront({{8, 2.0}}, grid, kDiameter, kLambda);
  const RealArray<double>& disk = dm.pupil_mask();
  const double pv =
      (disk > 0).select(target, -1.0).maxCoeff() - (disk > 0).select(target, 1.0).minCoeff();
  CHECK(pv == doctest::Approx(2.0 * kLambda).epsilon(1e-12));  // scaled by construction

  const auto start = std::chrono::steady_clock::now();
  const DeformableMirror::Fit fit = dm.FitWavefront(target);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  CHECK(fit.converged);
  CHECK(fit.clipped == 0);  // 0.63 um of surface PV is far inside the 3.5 um stroke
  const RealArray<double> fitted = 2.0 * dm.SurfaceOf(fit.command) * disk;
  const double radius = 0.5 * kDiameter;
  const double c_target = ZernikeCoefficient(target, 8, grid, radius);
  const double c_fitted = ZernikeCoefficient(fitted, 8, grid, radius);
  const double coefficient_error = std::abs(c_fitted / c_target - 1.0);
  MESSAGE("Z8 coefficient: target ", c_target * 1e9, " nm, fitted ", c_fitted * 1e9,
          " nm, relative error ", coefficient_error);
  MESSAGE("residual RMS ", fit.residual_rms / kLambda, " waves (target RMS ",
          fit.target_rms / kLambda, " waves, ratio ", fit.residual_rms / fit.target_rms,
          "); construction ", build_seconds * 1e3, " ms, fit ", seconds * 1e3, " ms in ",
          fit.iterations, " solve(s)");
  // 3 %: the acceptance bound for reproducing a low-order mode the actuators
  // sample well (measured ~0.1 %); what is lost goes into the residual below.
  CHECK(coefficient_error < 0.03);
  // Coma has radial order 3, about 1.5 cycles across the pupil, against 11
  // actuator pitches: ~7 actuators per cycle, well above the 2 of Nyquist,
  // so the fitting error is the Gaussian ripple between actuators (~1 % on a
  // flat made by equal commands at 15 % coupling) plus the edge, where a disk cuts the square array
  // and the last pixels are reached only by actuator tails. 5 % of the target RMS leaves room over
  // that without hiding a broken fit (a rigidly wrong scale or sign would be >= 100 %).
  CHECK(fit.residual_rms < 0.05 * fit.target_rms);
  // 140 actuators on 128^2: a few ms in Release; 1 s catches a complexity
  // regression even under sanitizers.
  CHECK(seconds < 1.0);
  CHECK(build_seconds < 1.0);
}

TEST_CASE("DM fit round trip: a random command is recovered from its own surface") {
  const Grid grid = PupilGrid();
  DmConfig config = MultiDm();
  config.incidence_angle = 0.1;
  DeformableMirror dm(config, grid, kDiameter);
  const Eigen::VectorXd truth = RandomCommand(dm.num_actuators(), 1e-6, 20240611);
  dm.SetCommand(truth);
  const RealArray<double> wavefront = dm.Wavefront();
  DmFitOptions plain;
  plain.regularization = 0.0;
  const DeformableMirror::Fit fit = dm.FitWavefront(wavefront, plain);
  const double error = (fit.command - truth).cwiseAbs().maxCoeff();
  MESSAGE("plain LS round trip: max command error ", error * 1e9, " nm, residual ",
          fit.residual_rms / kLambda, " waves");
  // The target lies in the span of A, so only rounding remains, amplified by
  // the normal matrix's condition number (~7e6: the actuators outside the
  // disk are seen only by their tails): ~1e-16 * 7e6 * 1 um ~ 1e-15 m.
  // 1e-13 m leaves a factor 100.
  CHECK(error < 1e-13);
  CHECK(fit.residual_rms < 1e-9 * fit.target_rms);  // same rounding, in the wavefront
  CHECK(fit.clipped == 0);

  // The default damping trades exactness on the actuators the disk barely
  // sees for sane commands; the wavefront still comes back to ~1e-3 of its
  // RMS (measured 8e-4), so 3e-3 flags a damping that bites elsewhere.
  const DeformableMirror::Fit damped = dm.FitWavefront(wavefront);
  const double damped_rms = std::sqrt((damped.command - truth).squaredNorm() / truth.size());
  MESSAGE("default-damped round trip: RMS command error ", damped_rms * 1e9,
          " nm, residual / target RMS ", damped.residual_rms / damped.target_rms);
  CHECK(damped.residual_rms < 3e-3 * damped.target_rms);
}

TEST_CASE("DM fit respects the stroke: bounded solution beats clipping the free one") {
  const Grid grid = PupilGrid();
  DmConfig config = MultiDm();
  config.dead_actuators = {60};
  const DeformableMirror dm(config, grid, kDiameter);
  // 30 waves PV of defocus = 19 um of wavefront, 9.5 um of surface PV: more
  // than the 7 um a +-3.5 um stroke spans, so the edge must saturate.
  const RealArray<double> target = ZernikeWavefront({{4, 30.0}}, grid, kDiameter, kLambda);
  const DeformableMirror::Fit fit = dm.FitWavefront(target);
  MESSAGE("saturated defocus: ", fit.clipped, " at the stroke, ", fit.iterations,
          " solves, residual ", fit.residual_rms / kLambda, " waves");
  CHECK(fit.converged);
  CHECK(fit.clipped > 0);
  CHECK(fit.command.cwiseAbs().maxCoeff() <= config.stroke);
  CHECK(fit.command(60) == 0.0);

  DmFitOptions one_solve;
  one_solve.max_iterations = 1;  // the unconstrained solve, then clipped
  const DeformableMirror::Fit clipped = dm.FitWavefront(target, one_solve);
  CHECK_FALSE(clipped.converged);
  MESSAGE("clipping the unconstrained solution instead: residual ", clipped.residual_rms / kLambda,
          " waves");
  CHECK(fit.residual_rms < clipped.residual_rms);
}

TEST_CASE("DM Zernike wavefront: each term's own PV, signs kept, terms add") {
  const Grid grid = Grid::Square(100, 1e-4);
  const double d = 8e-3;
  const RealArray<double> z4 = ZernikeWavefront({{4, 1.0}}, grid, d, kLambda);
  const RealArray<double> z7 = ZernikeWavefront({{7, -0.5}}, grid, d, kLambda);
  const RealArray<double> both = ZernikeWavefront({{4, 1.0}, {7, -0.5}}, grid, d, kLambda);
  CHECK((both - z4 - z7).abs().maxCoeff() < 1e-20);
  const RealArray<double> mask = (ZernikeOnGrid(1, grid, 0.5 * d) > 0).cast<double>();
  auto pv = [&](const RealArray<double>& w) {
    return (mask > 0).select(w, -1.0).maxCoeff() - (mask > 0).select(w, 1.0).minCoeff();
  };
  // Scaled by construction on the same samples: rounding only.
  CHECK(pv(z4) == doctest::Approx(kLambda).epsilon(1e-12));
  CHECK(pv(z7) == doctest::Approx(0.5 * kLambda).epsilon(1e-12));
  // Negative PV flips the sign: the Z7 coefficient is negative.
  CHECK(ZernikeCoefficient(z7, 7, grid, 0.5 * d) < 0);
  CHECK(ZernikeWavefront({}, grid, d, kLambda).abs().maxCoeff() == 0.0);
}

TEST_CASE("DM bad input names the field, the value and the rule") {
  const Grid grid = PupilGrid();
  DmConfig c = MultiDm();
  c.pitch = 0.0;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.pitch = 0: must be finite and > 0");
  c = MultiDm();
  c.pitch = -4e-4;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.pitch = -0.0004: must be");
  c = MultiDm();
  c.coupling = 1.5;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.coupling = 1.5: must be in (0, 1)");
  c.coupling = 0.0;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.coupling = 0: must be in (0, 1)");
  c = MultiDm();
  c.mask = "hexagon";
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter),
                      "dm.mask = \"hexagon\": must be one of");
  c = MultiDm();
  c.actuators_across = 1;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.actuators = 1: must be in [2, 64]");
  c = MultiDm();
  c.stroke = -1e-6;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.stroke = -1e-06: must be");
  c = MultiDm();
  c.incidence_angle = 2.0;
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter), "dm.incidence_angle = 2: must be in");
  c = MultiDm();
  c.dead_actuators = {3, 140};
  CHECK_THROWS_SAYING(DeformableMirror(c, grid, kDiameter),
                      "dm.dead_actuators[1] = 140: must be in [0, 140)");
  CHECK_THROWS_SAYING(DeformableMirror(MultiDm(), grid, -1.0), "dm pupil_diameter (m) = -1");

  DeformableMirror dm(MultiDm(), grid, kDiameter);
  CHECK_THROWS_SAYING(dm.SetCommand(Eigen::VectorXd::Zero(139)),
                      "dm command: length 139: must equal the number of active actuators (140)");
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(140);
  bad(17) = std::nan("");
  CHECK_THROWS_SAYING(dm.SetCommand(bad), "dm command[17] = nan: must be finite");
  bad(17) = INFINITY;
  CHECK_THROWS_SAYING(dm.SetCommand(bad), "dm command[17] = inf: must be finite");
  CHECK_THROWS_SAYING(dm.Phase(0.0), "wavelength (m) = 0: must be finite and > 0");

  CHECK_THROWS_SAYING(dm.FitWavefront(RealArray<double>::Zero(64, 64)),
                      "dm fit target: 64x64 samples: must match the pupil grid");
  RealArray<double> target = RealArray<double>::Zero(kGridSide, kGridSide);
  target(0, 0) = std::nan("");  // a corner, outside the disk: ignored
  CHECK_NOTHROW(dm.FitWavefront(target));
  target(kGridSide / 2, kGridSide / 2) = std::nan("");
  CHECK_THROWS_SAYING(dm.FitWavefront(target), "non-finite value inside the pupil disk");
  DmFitOptions options;
  options.regularization = -1.0;
  CHECK_THROWS_SAYING(dm.FitWavefront(RealArray<double>::Zero(kGridSide, kGridSide), options),
                      "dm fit.regularization = -1: must be finite and >= 0");

  CHECK_THROWS_SAYING(ZernikeWavefront({{0, 1.0}}, grid, kDiameter, kLambda),
                      "shape[0].noll = 0: must be >= 1");
  CHECK_THROWS_SAYING(ZernikeWavefront({{4, 1.0}, {1, 0.5}}, grid, kDiameter, kLambda),
                      "shape[1].noll = 1 with pv_waves = 0.5: piston has no peak-to-valley");
  CHECK_THROWS_SAYING(ZernikeWavefront({{4, NAN}}, grid, kDiameter, kLambda),
                      "shape[0].pv_waves = nan: must be finite");
}
