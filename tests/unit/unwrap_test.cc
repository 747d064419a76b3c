// Phase unwrapping (optics/unwrap.h) and the DCT convention it relies on
// (optics/fft.h, Dct2).
#include "optics/unwrap.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "core/error.h"
#include "optics/fft.h"
#include "optics/grid.h"
#include "test_util.h"

using namespace nlcs;

#define CHECK_THROWS_SAYING(expr, text) \
  CHECK_THROWS_WITH_AS(expr, doctest::Contains(text), InvalidArgument)

namespace {

constexpr double kPi = std::numbers::pi;

// 1 inside the disk of `radius` samples centred on sample (ci, cj), else 0.
RealArray<double> Disk(int ny, int nx, double ci, double cj, double radius) {
  RealArray<double> mask(ny, nx);
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) mask(i, j) = std::hypot(i - ci, j - cj) <= radius ? 1.0 : 0.0;
  return mask;
}

// A smooth test phase (rad) on the whole ny x nx grid, in pupil coordinates
// x = (j - cj) / radius, y = (i - ci) / radius: tilt, defocus and x coma with
// the given coefficients plus a seeded sum of 12 low-frequency cosines
// (<= 1.5 cycles per pupil radius, amplitude ~ 0.4 rad each).
RealArray<double> SmoothPhase(int ny, int nx, double ci, double cj, double radius, double tilt,
                              double defocus, double coma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> amplitude(0.0, 0.4);
  std::uniform_real_distribution<double> frequency(-1.5, 1.5);
  std::uniform_real_distribution<double> offset(0.0, 2.0 * kPi);
  struct Mode {
    double a, fx, fy, phase;
  };
  std::vector<Mode> modes(12);
  for (Mode& m : modes) m = {amplitude(rng), frequency(rng), frequency(rng), offset(rng)};
  RealArray<double> phase(ny, nx);
  for (int i = 0; i < ny; ++i) {
    for (int j = 0; j < nx; ++j) {
      const double x = (j - cj) / radius, y = (i - ci) / radius;
      const double rho2 = x * x + y * y;
      double v = tilt * x + defocus * (2.0 * rho2 - 1.0) + coma * (3.0 * rho2 - 2.0) * x;
      for (const Mode& m : modes) v += m.a * std::cos(2.0 * kPi * (m.fx * x + m.fy * y) + m.phase);
      phase(i, j) = v;
    }
  }
  return phase;
}

// Largest |a(p) - a(q)| over 4-neighbours p, q both inside the mask.
double MaxNeighbourDifference(const RealArray<double>& a, const RealArray<double>& mask) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      if (mask(i, j) <= 0.5) continue;
      if (j + 1 < a.cols() && mask(i, j + 1) > 0.5)
        worst = std::max(worst, std::abs(a(i, j + 1) - a(i, j)));
      if (i + 1 < a.rows() && mask(i + 1, j) > 0.5)
        worst = std::max(worst, std::abs(a(i + 1, j) - a(i, j)));
    }
  }
  return worst;
}

struct ErrorStats {
  double max = 0.0;  // rad
  double rms = 0.0;  // rad
};

// Error of `got` against `truth` inside the mask after removing its mean
// there (unwrapped phase is defined up to a constant).
ErrorStats ErrorUpToConstant(const RealArray<double>& got, const RealArray<double>& truth,
                             const RealArray<double>& mask) {
  double sum = 0.0;
  int count = 0;
  for (Eigen::Index k = 0; k < got.size(); ++k) {
    if (mask.data()[k] > 0.5) {
      sum += got.data()[k] - truth.data()[k];
      ++count;
    }
  }
  const double mean = sum / count;
  ErrorStats s;
  for (Eigen::Index k = 0; k < got.size(); ++k) {
    if (mask.data()[k] > 0.5) {
      const double e = got.data()[k] - truth.data()[k] - mean;
      s.max = std::max(s.max, std::abs(e));
      s.rms += e * e;
    }
  }
  s.rms = std::sqrt(s.rms / count);
  return s;
}

double MaxOutside(const RealArray<double>& a, const RealArray<double>& mask) {
  return (mask > 0.5).select(0.0, a.abs()).maxCoeff();
}

// The 128 x 128 pupil of the recovery tests: a disk of radius 60 samples.
constexpr int kN = 128;
constexpr double kRadius = 60.0;

}  // namespace

TEST_CASE("unwrap DCT: inverse undoes forward and Parseval holds (orthonormal)") {
  for (auto [ny, nx] : {std::pair{8, 8}, {6, 10}, {9, 7}, {2, 2}, {1, 5}}) {
    const RealArray<double> a0 = test::RandomReal(ny, nx, 42);
    RealArray<double> a = a0;
    Dct2 dct(ny, nx);
    dct.Forward(a.data());
    // Orthonormal transform: sum X^2 = sum x^2; round-off ~ N eps.
    CHECK(a.square().sum() == doctest::Approx(a0.square().sum()).epsilon(1e-13));
    dct.Inverse(a.data());
    CHECK((a - a0).abs().maxCoeff() < 1e-13);  // a few eps times log N on O(1) samples
  }
}

TEST_CASE("unwrap DCT: forward matches the direct DCT-II sum and inverse is its transpose") {
  const int ny = 5, nx = 6;
  const RealArray<double> x = test::RandomReal(ny, nx, 7);
  auto s = [](int k, int n) { return std::sqrt((k == 0 ? 1.0 : 2.0) / n); };
  RealArray<double> direct = RealArray<double>::Zero(ny, nx);
  for (int l = 0; l < ny; ++l)
    for (int k = 0; k < nx; ++k)
      for (int i = 0; i < ny; ++i)
        for (int j = 0; j < nx; ++j)
          direct(l, k) += s(l, ny) * s(k, nx) * x(i, j) * std::cos(kPi * l * (i + 0.5) / ny) *
                          std::cos(kPi * k * (j + 0.5) / nx);
  RealArray<double> fast = x;
  const Dct2 dct(ny, nx);
  dct.Forward(fast.data());
  CHECK((fast - direct).abs().maxCoeff() < 1e-13);  // 30-term sums of O(1) values, eps-level

  // Inverse of a unit coefficient is the basis function s_y(l) s_x(k) cos cos.
  RealArray<double> mode = RealArray<double>::Zero(ny, nx);
  mode(2, 3) = 1.0;
  dct.Inverse(mode.data());
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j)
      CHECK(mode(i, j) == doctest::Approx(s(2, ny) * s(3, nx) * std::cos(kPi * 2 * (i + 0.5) / ny) *
                                          std::cos(kPi * 3 * (j + 0.5) / nx))
                              .epsilon(1e-12));

  // Element [0][0] is the mean times sqrt(nx ny).
  CHECK(fast(0, 0) == doctest::Approx(x.mean() * std::sqrt(double(nx * ny))).epsilon(1e-12));
}

TEST_CASE("unwrap DCT: basis modes are eigenvectors of the Neumann Laplacian") {
  const int ny = 7, nx = 10, l = 3, k = 4;
  RealArray<double> mode = RealArray<double>::Zero(ny, nx);
  mode(l, k) = 1.0;
  Dct2(ny, nx).Inverse(mode.data());
  auto at = [&](int i, int j) {  // mirror boundary: x[-1] = x[0], x[N] = x[N-1]
    return mode(std::clamp(i, 0, ny - 1), std::clamp(j, 0, nx - 1));
  };
  const double eigenvalue = 2.0 * std::cos(kPi * k / nx) + 2.0 * std::cos(kPi * l / ny) - 4.0;
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) {
      const double laplacian =
          at(i, j - 1) + at(i, j + 1) + at(i - 1, j) + at(i + 1, j) - 4.0 * at(i, j);
      CHECK(std::abs(laplacian - eigenvalue * mode(i, j)) < 1e-14);  // O(1) values, eps-level
    }
}

TEST_CASE("unwrap DCT: misaligned data gives the same result as aligned data") {
  const int n = 16;
  const RealArray<double> a0 = test::RandomReal(n, n, 3);
  RealArray<double> aligned = a0;
  const Dct2 dct(n, n);
  dct.Forward(aligned.data());
  std::vector<double> storage(n * n + 1);
  double* shifted = storage.data() + 1;  // 8 bytes off the vector's (16-byte) alignment
  std::copy(a0.data(), a0.data() + n * n, shifted);
  dct.Forward(shifted);
  double max_diff = 0.0;
  for (int k = 0; k < n * n; ++k)
    max_diff = std::max(max_diff, std::abs(shifted[k] - aligned.data()[k]));
  CHECK(max_diff < 1e-13);  // same plan, possibly different codelets: eps-level
}

TEST_CASE("unwrap: WrapPhase maps into (-pi, pi) closed above and keeps the value modulo 2 pi") {
  RealArray<double> phase(1, 8);
  phase << kPi, -kPi, 3.0 * kPi, 0.0, 1.0, -1.0, 7.0, -123.456;
  const RealArray<double> w = WrapPhase(phase);
  CHECK(w(0, 0) == kPi);
  CHECK(w(0, 1) == kPi);  // -pi is outside the half-open interval
  CHECK(w(0, 2) == doctest::Approx(kPi).epsilon(1e-15));
  CHECK(w(0, 3) == 0.0);
  CHECK(w(0, 4) == 1.0);
  CHECK(w(0, 5) == -1.0);
  CHECK(w(0, 6) == doctest::Approx(7.0 - 2.0 * kPi).epsilon(1e-15));
  for (int j = 0; j < 8; ++j) {
    CHECK(w(0, j) > -kPi);
    CHECK(w(0, j) <= kPi);
    const double turns = (phase(0, j) - w(0, j)) / (2.0 * kPi);
    CHECK(std::abs(turns - std::round(turns)) < 1e-13);  // |phase| <= 124 rad: round-off ~1e-14
  }
}

TEST_CASE("unwrap: smooth > 10 pi phase on a masked pupil is recovered by both unwrappers") {
  const RealArray<double> mask = Disk(kN, kN, kN / 2, kN / 2, kRadius);
  const RealArray<double> truth = SmoothPhase(kN, kN, kN / 2, kN / 2, kRadius, /*tilt=*/14.0,
                                              /*defocus=*/5.0, /*coma=*/4.0, /*seed=*/2024);
  const double peak_to_valley =
      (mask > 0.5).select(truth, -1e300).maxCoeff() - (mask > 0.5).select(truth, 1e300).minCoeff();
  REQUIRE(peak_to_valley > 10.0 * kPi);
  // The premise of exact recovery: every wrapped neighbour difference is the true one.
  REQUIRE(MaxNeighbourDifference(truth, mask) < kPi);
  const RealArray<double> wrapped = WrapPhase(truth);

  // 1e-6 rad is reachable because the phase is smooth and all neighbour
  // differences are < pi: the reliability unwrapper then returns
  // wrapped + 2 pi k with the exact k (error = round-off of the wrap,
  // ~1e-14), and the weighted least-squares problem is consistent, so CG
  // converges to the exact integrable field (error ~ tolerance times the
  // conditioning, far below 1e-6).
  const RealArray<double> reliability = UnwrapReliability(wrapped, mask);
  const ErrorStats e1 = ErrorUpToConstant(reliability, truth, mask);
  MESSAGE("PV ", peak_to_valley / kPi, " pi; reliability: max error ", e1.max, " rad");
  CHECK(e1.max < 1e-6);
  CHECK(MaxOutside(reliability, mask) == 0.0);

  UnwrapSummary summary;
  const RealArray<double> least_squares = UnwrapLeastSquares(wrapped, mask, {}, &summary);
  const ErrorStats e2 = ErrorUpToConstant(least_squares, truth, mask);
  MESSAGE("least squares (0/1 mask): max error ", e2.max, " rad, ", summary.iterations,
          " PCG iterations, relative residual ", summary.relative_residual, ", ",
          summary.solve_time_s * 1e3, " ms; ", summary.message);
  CHECK(summary.converged);
  CHECK(summary.iterations >= 1);
  CHECK(summary.relative_residual <= 1e-10);
  CHECK(e2.max < 1e-6);
  CHECK(MaxOutside(least_squares, mask) == 0.0);

  // Soft weights (an apodised pupil) leave the consistent problem's solution unchanged.
  RealArray<double> soft = mask;
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j)
      soft(i, j) *=
          0.2 + 0.8 * std::exp(-std::pow(std::hypot(i - kN / 2, j - kN / 2) / kRadius, 2));
  const RealArray<double> soft_result = UnwrapLeastSquares(wrapped, soft, {}, &summary);
  const ErrorStats e3 = ErrorUpToConstant(soft_result, truth, mask);
  MESSAGE("least squares (soft weights): max error ", e3.max, " rad, ", summary.iterations,
          " PCG iterations");
  CHECK(summary.converged);
  CHECK(e3.max < 1e-6);
}

TEST_CASE("unwrap: least squares with uniform weights is one direct DCT solve") {
  // A gentler phase so that neighbour differences stay < pi over the whole square grid.
  const RealArray<double> truth =
      SmoothPhase(kN, kN, kN / 2, kN / 2, kRadius, 10.0, 4.0, 1.0, /*seed=*/5);
  const RealArray<double> all = RealArray<double>::Ones(kN, kN);
  REQUIRE(MaxNeighbourDifference(truth, all) < kPi);
  UnwrapSummary summary;
  const RealArray<double> got = UnwrapLeastSquares(WrapPhase(truth), all, {}, &summary);
  const ErrorStats e = ErrorUpToConstant(got, truth, all);
  MESSAGE("uniform weights: max error ", e.max, " rad, relative residual ",
          summary.relative_residual);
  CHECK(summary.iterations == 0);
  CHECK(summary.converged);
  CHECK(e.max < 1e-9);  // a direct solve: round-off of two DCTs times the conditioning
  // The same weights scaled by 0.5 are still uniform and give the same answer.
  const RealArray<double> half = UnwrapLeastSquares(WrapPhase(truth), 0.5 * all, {}, &summary);
  CHECK(summary.iterations == 0);
  CHECK((half - got).abs().maxCoeff() < 1e-12);  // identical arithmetic up to the weighted mean
}

TEST_CASE("unwrap: two disconnected regions unwrap independently and outside the mask is 0") {
  const int ny = 64, nx = 128;
  const RealArray<double> left = Disk(ny, nx, 32, 32, 25);
  const RealArray<double> right = Disk(ny, nx, 32, 96, 25);
  const RealArray<double> both = left + right;
  // Unrelated phases in the two regions, the right one offset by 40.3 rad.
  const RealArray<double> truth =
      (left > 0.5)
          .select(SmoothPhase(ny, nx, 32, 32, 25, 8.0, 4.0, 2.0, /*seed=*/11),
                  SmoothPhase(ny, nx, 32, 96, 25, -6.0, -5.0, 3.0, /*seed=*/12) + 40.3);
  REQUIRE(MaxNeighbourDifference(truth, left) < kPi);
  REQUIRE(MaxNeighbourDifference(truth, right) < kPi);
  const RealArray<double> wrapped = WrapPhase(truth);

  const RealArray<double> joint = UnwrapReliability(wrapped, both);
  CHECK(MaxOutside(joint, both) == 0.0);
  // Each region up to its own constant; exact up to round-off as in the pupil test.
  CHECK(ErrorUpToConstant(joint, truth, left).max < 1e-6);
  CHECK(ErrorUpToConstant(joint, truth, right).max < 1e-6);
  // Independence: a region alone unwraps to the same numbers as with the
  // other present (reliabilities use only the 3x3 in-mask neighbourhood and
  // each region's constant is fixed by its own mean), bit for bit.
  const RealArray<double> left_alone = UnwrapReliability(wrapped, left);
  CHECK((left > 0.5).select(joint - left_alone, 0.0).abs().maxCoeff() == 0.0);
  CHECK(MaxOutside(left_alone, left) == 0.0);

  UnwrapSummary summary;
  const RealArray<double> ls = UnwrapLeastSquares(wrapped, both, {}, &summary);
  CHECK(summary.converged);
  CHECK(MaxOutside(ls, both) == 0.0);
  // Consistent problem in each region: CG converges to the exact field (see the pupil test).
  const double left_error = ErrorUpToConstant(ls, truth, left).max;
  const double right_error = ErrorUpToConstant(ls, truth, right).max;
  MESSAGE("two regions, least squares: max errors ", left_error, ", ", right_error, " rad after ",
          summary.iterations, " iterations");
  CHECK(left_error < 1e-6);
  CHECK(right_error < 1e-6);
}

TEST_CASE("unwrap: noisy wrapped phase unwraps with an error of a few times the noise") {
  const RealArray<double> mask = Disk(kN, kN, kN / 2, kN / 2, kRadius);
  const RealArray<double> truth =
      SmoothPhase(kN, kN, kN / 2, kN / 2, kRadius, 14.0, 5.0, 4.0, /*seed=*/2024);
  const double max_step = MaxNeighbourDifference(truth, mask);
  for (double sigma : {0.25, 0.6}) {  // rad
    CAPTURE(sigma);
    std::mt19937 rng(99);
    std::normal_distribution<double> gauss(0.0, sigma);
    RealArray<double> noise(kN, kN);
    for (Eigen::Index k = 0; k < noise.size(); ++k) noise.data()[k] = gauss(rng);
    const RealArray<double> noisy = WrapPhase(WrapPhase(truth) + noise);
    const RealArray<double> truth_plus_noise = truth + noise;
    // sigma = 0.25: steps stay < pi (no residues); sigma = 0.6: some exceed pi.
    const double noisy_step = MaxNeighbourDifference(truth_plus_noise, mask);

    const RealArray<double> reliability = UnwrapReliability(noisy, mask);
    UnwrapSummary summary;
    const RealArray<double> least_squares = UnwrapLeastSquares(noisy, mask, {}, &summary);
    const ErrorStats r = ErrorUpToConstant(reliability, truth, mask);
    const ErrorStats l = ErrorUpToConstant(least_squares, truth, mask);
    // Samples the reliability unwrapper put a 2 pi slip away from truth + noise.
    const RealArray<double> off = reliability - truth_plus_noise;
    const double ref = off(kN / 2, kN / 2);
    int slips = 0, inside = 0;
    for (Eigen::Index k = 0; k < off.size(); ++k) {
      if (mask.data()[k] <= 0.5) continue;
      ++inside;
      slips += std::abs(off.data()[k] - ref) > kPi;
    }
    MESSAGE("noise sigma ", sigma, " rad (largest in-pupil step ", noisy_step, " rad, ", max_step,
            " without noise); reliability: rms ", r.rms, " max ", r.max, " rad, ", slips, " of ",
            inside, " samples slipped by 2 pi; least squares: rms ", l.rms, " max ", l.max,
            " rad (", summary.iterations, " iterations)");
    CHECK(summary.converged);
    if (noisy_step < kPi) {
      // Consistent data: both return truth + noise exactly (up to a constant),
      // so the error is the noise itself and cannot be smaller.
      CHECK(ErrorUpToConstant(reliability, truth_plus_noise, mask).max < 1e-6);
      CHECK(ErrorUpToConstant(least_squares, truth_plus_noise, mask).max < 1e-6);
    }
    // Without slips the rms error is the sample rms of the noise (~ sigma to
    // 1%, ~11300 samples); 1.2 sigma leaves room for a handful of slips
    // (each adds (2 pi)^2 / 11300 to the mean square) but not for a
    // wrongly unwrapped patch.
    CHECK(r.rms < 1.2 * sigma);
    CHECK(l.rms < 1.2 * sigma);
    // Least squares never slips; it spreads residues smoothly, so its worst
    // sample stays near the worst noise sample (~ 4.2 sigma for this count).
    CHECK(l.max < 6.0 * sigma);
    CHECK(slips <= inside / 1000);  // isolated slips only, next to residues
  }
}

TEST_CASE("unwrap: bad input throws InvalidArgument naming the argument and rule") {
  const RealArray<double> ok = RealArray<double>::Zero(8, 8);
  const RealArray<double> ones = RealArray<double>::Ones(8, 8);
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  constexpr double kInf = std::numeric_limits<double>::infinity();

  CHECK_THROWS_SAYING(UnwrapReliability(ok, RealArray<double>::Ones(8, 9)),
                      "UnwrapReliability: mask is 8x9 but wrapped is 8x8: shapes must match");
  CHECK_THROWS_SAYING(
      UnwrapReliability(RealArray<double>::Zero(1, 8), RealArray<double>::Ones(1, 8)),
      "wrapped is 1x8: must be at least 2x2");
  RealArray<double> nan_phase = ok;
  nan_phase(2, 3) = kNan;
  CHECK_THROWS_SAYING(UnwrapReliability(nan_phase, ones), "wrapped(2, 3) = nan: must be finite");
  CHECK_THROWS_SAYING(UnwrapLeastSquares(nan_phase, ones),
                      "UnwrapLeastSquares: wrapped(2, 3) = nan");
  RealArray<double> bad_mask = ones;
  bad_mask(0, 0) = 1.5;
  CHECK_THROWS_SAYING(UnwrapReliability(ok, bad_mask),
                      "mask(0, 0) = 1.5: must be finite and in [0, 1]");
  RealArray<double> bad_weights = ones;
  bad_weights(4, 1) = -0.1;
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, bad_weights),
                      "weights(4, 1) = -0.1: must be finite and in [0, 1]");
  bad_weights(4, 1) = kInf;
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, bad_weights), "weights(4, 1) = inf");
  bad_weights(4, 1) = kNan;
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, bad_weights), "weights(4, 1) = nan");
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, RealArray<double>::Ones(7, 8)),
                      "weights is 7x8 but wrapped is 8x8: shapes must match");

  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, ones, {.max_iterations = 0}),
                      "options.max_iterations = 0: must be >= 1");
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, ones, {.tolerance = 0.0}),
                      "options.tolerance = 0: must be finite and in (0, 1)");
  CHECK_THROWS_SAYING(UnwrapLeastSquares(ok, ones, {.tolerance = kNan}), "options.tolerance = nan");

  CHECK_THROWS_SAYING(WrapPhase(nan_phase), "WrapPhase: phase(2, 3) = nan: must be finite");
  CHECK_THROWS_SAYING(WrapPhase(RealArray<double>()), "WrapPhase: phase is empty");
  CHECK_THROWS_SAYING(Dct2(0, 4), "DCT shape 0x4: both sides must be >= 1");
}

TEST_CASE("unwrap: an empty mask or zero weights give zeros, not NaN") {
  const RealArray<double> phase = WrapPhase(test::RandomReal(6, 6, 1) * 3.0);
  const RealArray<double> none = RealArray<double>::Zero(6, 6);
  CHECK(UnwrapReliability(phase, none).abs().maxCoeff() == 0.0);
  UnwrapSummary summary;
  CHECK(UnwrapLeastSquares(phase, none, {}, &summary).abs().maxCoeff() == 0.0);
  CHECK(summary.converged);
  CHECK(summary.relative_residual == 0.0);
}
