// Phase screens against closed forms: the Kolmogorov structure function,
// Noll's (1976) Zernike residuals, von Karman variances, and frozen flow's
// exact shifts. Every draw is seeded; screens are n = 128 with a 64-sample
// pupil (D / r0 = 16) centred on sample (64, 64).
#include "sim/turbulence.h"

#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "optics/zernike.h"

using namespace nlcs;

#define CHECK_THROWS_SAYING(expr, text) \
  CHECK_THROWS_WITH_AS(expr, doctest::Contains(text), InvalidArgument)

namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kScreen = 128;
constexpr double kPitch = 0.01;                // m
constexpr double kR0 = 0.04;                   // m: 4 samples
constexpr int kRadiusSamples = 32;             // pupil D = 64 samples = 0.64 m
constexpr int kSide = 2 * kRadiusSamples + 1;  // the pupil's bounding block
constexpr int kCorner = kScreen / 2 - kRadiusSamples;
constexpr double kDiameter = 2 * kRadiusSamples * kPitch;

PhaseScreenOptions ScreenOptions(std::optional<double> outer_scale = std::nullopt) {
  PhaseScreenOptions o;
  o.n = kScreen;
  o.pitch = kPitch;
  o.r0 = kR0;
  o.outer_scale = outer_scale;
  return o;
}

// The pupil's bounding block of a screen.
RealArray<double> PupilBlock(const RealArray<double>& screen) {
  return screen.block(kCorner, kCorner, kSide, kSide);
}

// Zernike j (Noll) on the pupil block: the samples ZernikeOnGrid counts as
// inside the disk (rho <= 1), zero outside.
RealArray<double> ZernikeBlock(int j) {
  return PupilBlock(ZernikeOnGrid(j, Grid::Square(kScreen, kPitch), kRadiusSamples * kPitch));
}

// Orthonormal basis (over the disk samples) of the span of Z_1..Z_J for every
// J <= num_modes: Householder QR keeps the nested spans of the leading
// columns, so the residual after a least-squares fit of Z_1..Z_J is
// |phi|^2 - sum_{i <= J} (q_i . phi)^2.
struct ZernikeFit {
  explicit ZernikeFit(int num_modes) {
    const RealArray<double> disk = (ZernikeBlock(1) != 0.0).cast<double>();
    mask = Eigen::Map<const Eigen::VectorXd>(disk.data(), disk.size());
    num_samples = mask.sum();
    Eigen::MatrixXd z(disk.size(), num_modes);
    for (int j = 1; j <= num_modes; ++j) {
      const RealArray<double> zj = ZernikeBlock(j);
      z.col(j - 1) = Eigen::Map<const Eigen::VectorXd>(zj.data(), zj.size());
    }
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(z);
    q = qr.householderQ() * Eigen::MatrixXd::Identity(disk.size(), num_modes);
  }
  // Mean square over the disk after removing Z_1..Z_J, for J = 1..num_modes.
  Eigen::VectorXd Residuals(const RealArray<double>& screen) const {
    const RealArray<double> block = PupilBlock(screen);
    const Eigen::VectorXd phi =
        Eigen::Map<const Eigen::VectorXd>(block.data(), block.size()).cwiseProduct(mask);
    const Eigen::VectorXd c = q.transpose() * phi;
    Eigen::VectorXd out(c.size());
    double removed = 0.0;
    for (int k = 0; k < c.size(); ++k) {
      removed += c(k) * c(k);
      out(k) = (phi.squaredNorm() - removed) / num_samples;
    }
    return out;
  }
  Eigen::VectorXd mask;  // 1 inside the disk
  Eigen::MatrixXd q;
  double num_samples = 0.0;
};

// Small-argument-safe 1 - 2 J1(x) / x (the series avoids cancellation,
// which would otherwise meet PSD ~ f^(-11/3) near f = 0).
double OneMinusAiry(double x) {
  if (x < 0.1) return x * x / 8 - std::pow(x, 4) / 192 + std::pow(x, 6) / 9216;
  return 1.0 - 2.0 * std::cyl_bessel_j(1.0, x) / x;
}

// Theory for a pupil of diameter D: piston-removed variance
// int PSD(f) (1 - [2 J1(pi D f) / (pi D f)]^2) d^2f and the Zernike tilt pair
// int PSD(f) 4 [2 J2(pi D f) / (pi D f)]^2 d^2f (Noll 1976, eq. 14 filters).
// Radial midpoint rule in t = (f D)^(1/3), where the Kolmogorov integrand is
// smooth at the origin, up to f = 100 / D (the J oscillations get >= 20
// points a period); beyond that the filters are 1 and 0 to 1e-7 and the
// Kolmogorov tail 0.023 r0^(-5/3) 2 pi (3/5) f^(-5/3) is added.
struct TheoryVariances {
  double piston_removed = 0.0;  // rad^2
  double tilt = 0.0;            // rad^2, both tilts
};
TheoryVariances VonKarmanTheory(double diameter, double r0, std::optional<double> outer_scale) {
  const double inv_l0 = outer_scale ? 1.0 / *outer_scale : 0.0;
  const double f_max = 100.0 / diameter;
  const double t_max = std::cbrt(f_max * diameter);
  const int steps = 4000;
  TheoryVariances v;
  for (int k = 0; k < steps; ++k) {
    const double t = (k + 0.5) * t_max / steps;
    const double f = t * t * t / diameter;
    const double df = 3.0 * t * t / diameter * t_max / steps;
    const double psd =
        0.023 * std::pow(r0, -5.0 / 3.0) * std::pow(f * f + inv_l0 * inv_l0, -11.0 / 6.0);
    const double x = kPi * diameter * f;
    const double oma = OneMinusAiry(x);
    const double j2 = x < 1e-4 ? x / 4 : 2.0 * std::cyl_bessel_j(2.0, x) / x;
    v.piston_removed += psd * oma * (2.0 - oma) * 2 * kPi * f * df;
    v.tilt += psd * 4 * j2 * j2 * 2 * kPi * f * df;
  }
  v.piston_removed +=
      0.023 * std::pow(r0, -5.0 / 3.0) * 2 * kPi * 0.6 * std::pow(f_max, -5.0 / 3.0);
  return v;
}

}  // namespace

TEST_CASE(
    "phase screen: structure function is 6.88 (r/r0)^(5/3) within 5 % from 2 samples to D/2") {
  const PhaseScreenGenerator generator(ScreenOptions());
  std::mt19937_64 rng(1976);
  // Masked unbiased estimator: sum over screens and pairs both inside the disk
  // of (phi(x + r) - phi(x))^2, over the number of such pairs; r along x and y.
  const RealArray<double> disk = (ZernikeBlock(1) != 0.0).cast<double>();
  const int max_shift = kRadiusSamples;
  std::vector<RealArray<double>> pairs_x(max_shift + 1), pairs_y(max_shift + 1);
  std::vector<double> num_pairs(max_shift + 1, 0.0);
  for (int s = 2; s <= max_shift; ++s) {
    pairs_x[s] = disk.rightCols(kSide - s) * disk.leftCols(kSide - s);
    pairs_y[s] = disk.bottomRows(kSide - s) * disk.topRows(kSide - s);
    num_pairs[s] = pairs_x[s].sum() + pairs_y[s].sum();
  }
  // 2000 screens (1000 independent pairs) in 10 batches: the batch spread
  // gives the sampling error.
  const int num_batches = 10, per_batch = 200;
  std::vector<std::vector<double>> batch_sums(num_batches, std::vector<double>(max_shift + 1, 0.0));
  RealArray<double> first, second;
  for (int b = 0; b < num_batches; ++b) {
    for (int m = 0; m < per_batch / 2; ++m) {
      generator.MakeInto(rng, first, &second);
      for (const RealArray<double>* screen : {&first, &second}) {
        const RealArray<double> p = PupilBlock(*screen);
        for (int s = 2; s <= max_shift; ++s) {
          batch_sums[b][s] +=
              (pairs_x[s] * (p.rightCols(kSide - s) - p.leftCols(kSide - s)).square()).sum() +
              (pairs_y[s] * (p.bottomRows(kSide - s) - p.topRows(kSide - s)).square()).sum();
        }
      }
    }
  }
  double worst = 0.0, worst_sigma = 0.0;
  int worst_shift = 0;
  std::ostringstream table;
  table << "D(r) / 6.88 (r/r0)^(5/3), +- batch standard error:";
  for (int s = 2; s <= max_shift; ++s) {
    const double theory = 6.88 * std::pow(s * kPitch / kR0, 5.0 / 3.0);
    double mean = 0.0, square = 0.0;
    for (int b = 0; b < num_batches; ++b) {
      const double ratio = batch_sums[b][s] / (per_batch * num_pairs[s]) / theory;
      mean += ratio / num_batches;
      square += ratio * ratio / num_batches;
    }
    const double sigma = std::sqrt((square - mean * mean) / (num_batches - 1));
    if (s == 2 || s % 6 == 2 || s == max_shift) table << " " << s << ":" << mean << "+-" << sigma;
    if (std::abs(mean - 1.0) > worst) {
      worst = std::abs(mean - 1.0);
      worst_sigma = sigma;
      worst_shift = s;
    }
  }
  MESSAGE(table.str());
  MESSAGE("worst relative error ", worst, " at r = ", worst_shift, " samples (sampling error ",
          worst_sigma, ")");
  // 5 % as asked. The generator's expected D(r) (its spectrum summed exactly)
  // is 1.6 % low at 2 samples, where the band limit at Nyquist removes power
  // that a continuous screen has, and within 0.5 % from 4 samples on; 2000
  // screens add a sampling error of up to 2 % at D/2 (printed), where tilt
  // across the pupil dominates.
  CHECK(worst < 0.05);

  // Without subharmonics the screen has nothing below df = 1 / (128 dx): the
  // structure function at D/2 is 65 % short in expectation, and 200 screens
  // pin that to a few %, so "< 0.8" holds by a wide margin. The subharmonics
  // are what makes the 5 % above.
  PhaseScreenOptions plain = ScreenOptions();
  plain.subharmonic_levels = 0;
  const PhaseScreenGenerator plain_generator(plain);
  double plain_sum = 0.0;
  const int num_plain = 200;
  for (int m = 0; m < num_plain / 2; ++m) {
    plain_generator.MakeInto(rng, first, &second);
    for (const RealArray<double>* screen : {&first, &second}) {
      const RealArray<double> p = PupilBlock(*screen);
      const int s = max_shift;
      plain_sum += (pairs_x[s] * (p.rightCols(kSide - s) - p.leftCols(kSide - s)).square()).sum() +
                   (pairs_y[s] * (p.bottomRows(kSide - s) - p.topRows(kSide - s)).square()).sum();
    }
  }
  const double plain_ratio = plain_sum / (num_plain * num_pairs[max_shift]) /
                             (6.88 * std::pow(max_shift * kPitch / kR0, 5.0 / 3.0));
  MESSAGE("plain FFT (no subharmonics): D(D/2) / theory = ", plain_ratio);
  CHECK(plain_ratio < 0.8);
}

TEST_CASE("phase screen: Noll residuals Delta_1..Delta_10 match Noll (1976) within 10 %") {
  const PhaseScreenGenerator generator(ScreenOptions());
  const ZernikeFit fit(10);
  std::mt19937_64 rng(1992);
  const int num_screens = 2000;
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(10), sum_sq = Eigen::VectorXd::Zero(10);
  RealArray<double> first, second;
  for (int m = 0; m < num_screens / 2; ++m) {
    generator.MakeInto(rng, first, &second);
    for (const RealArray<double>* screen : {&first, &second}) {
      const Eigen::VectorXd r = fit.Residuals(*screen);
      sum += r;
      sum_sq += r.cwiseProduct(r);
    }
  }
  const double noll[10] = {1.0299, 0.582,  0.134,  0.111,  0.0880,
                           0.0648, 0.0587, 0.0525, 0.0463, 0.0401};
  const double scale = std::pow(kDiameter / kR0, 5.0 / 3.0);
  std::ostringstream table;
  table << "Delta_J / (D/r0)^(5/3): measured (+- standard error) vs Noll;";
  for (int j = 0; j < 10; ++j) {
    const double mean = sum(j) / num_screens;
    const double sigma = std::sqrt((sum_sq(j) / num_screens - mean * mean) / (num_screens - 1));
    table << " " << j + 1 << ": " << mean / scale << " (" << sigma / scale << ") vs " << noll[j]
          << ";";
    // 10 % as asked. The generator's expected Delta_J (spectrum summed
    // exactly, continuous disk) are within 1 % of Noll's; Delta_1 and
    // Delta_2 are tilt dominated, whose per-screen spread (~1.0 of the mean)
    // gives ~2.3 % sampling error on 2000 screens (printed), so the check sits
    // at >= 4 sigma; higher J scatter less.
    CHECK(mean / scale == doctest::Approx(noll[j]).epsilon(0.10));
  }
  MESSAGE(table.str());
}

TEST_CASE("phase screen: von Karman piston-removed variance follows theory as L0 shrinks") {
  // Theory (Noll's filters on the von Karman PSD, computed below): the outer
  // scale removes mostly tilt, so the piston-removed variance falls fast (to
  // 0.44 of Kolmogorov already at L0 = 10 D: not "within a few %" of it),
  // while the tilt-removed variance at L0 = 10 D is 4 % below Kolmogorov's.
  // So the test asserts: measured variances strictly decreasing with L0,
  // each matching its own theory, and the tilt-removed ratio
  // (L0 = 10 D) / Kolmogorov matching theory's within 3 %.
  const std::optional<double> outer_scales[] = {std::nullopt, 10 * kDiameter, 2 * kDiameter,
                                                0.5 * kDiameter};
  const char* names[] = {"inf", "10 D", "2 D", "D/2"};
  const ZernikeFit fit(3);
  const int num_screens = 1000;
  double measured[4], tilt_removed[4], theory[4], theory_tilt_removed[4];
  std::ostringstream table;
  table << "piston-removed variance / (D/r0)^(5/3), measured (+- standard error) vs theory;";
  const double scale = std::pow(kDiameter / kR0, 5.0 / 3.0);
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    const PhaseScreenGenerator generator(ScreenOptions(outer_scales[k]));
    // The same seed for every L0: the screens share their random numbers, so
    // the comparisons between outer scales see little sampling noise.
    std::mt19937_64 rng(1994);
    double sum = 0.0, sum_sq = 0.0, sum_tilt_removed = 0.0;
    RealArray<double> first, second;
    for (int m = 0; m < num_screens / 2; ++m) {
      generator.MakeInto(rng, first, &second);
      for (const RealArray<double>* screen : {&first, &second}) {
        const Eigen::VectorXd r = fit.Residuals(*screen);
        sum += r(0);
        sum_sq += r(0) * r(0);
        sum_tilt_removed += r(2);
      }
    }
    measured[k] = sum / num_screens;
    tilt_removed[k] = sum_tilt_removed / num_screens;
    const double sigma =
        std::sqrt((sum_sq / num_screens - measured[k] * measured[k]) / (num_screens - 1));
    const TheoryVariances t = VonKarmanTheory(kDiameter, kR0, outer_scales[k]);
    theory[k] = t.piston_removed;
    theory_tilt_removed[k] = t.piston_removed - t.tilt;
    worst = std::max(worst, std::abs(measured[k] / theory[k] - 1.0));
    table << " L0 = " << names[k] << ": " << measured[k] / scale << " (" << sigma / scale << ") vs "
          << theory[k] / scale << ";";
  }
  MESSAGE(table.str());
  MESSAGE("worst relative error vs theory ", worst);
  CHECK(measured[0] > measured[1]);
  CHECK(measured[1] > measured[2]);
  CHECK(measured[2] > measured[3]);
  // The generator's expected variances (spectrum summed exactly) are 0.3,
  // 0.6, 1.0 and 1.0 % low (the last two mostly the band limit: no power
  // above Nyquist). On 1000 screens the per-screen spread, 0.9, 0.75, 0.5
  // and 0.2 of the mean as tilt fades with L0, gives sampling errors of 2.9,
  // 2.4, 1.6 and 0.7 % (printed); each tolerance is the bias plus 3 of those.
  // (This seed draws tilt 3 sigma high: 1.14 at L0 = inf, where the Noll
  // test's 2000 screens give Delta_1 = 1.03; the shared draws lift the other
  // outer scales by 1-2 sigma with it.)
  const double tolerance[4] = {0.10, 0.08, 0.06, 0.035};
  for (int k = 0; k < 4; ++k) {
    CHECK(measured[k] == doctest::Approx(theory[k]).epsilon(tolerance[k]));
  }
  const double ratio = tilt_removed[1] / tilt_removed[0];
  const double theory_ratio = theory_tilt_removed[1] / theory_tilt_removed[0];
  MESSAGE("tilt-removed variance, L0 = 10 D over Kolmogorov: ", ratio, " (theory ", theory_ratio,
          ")");
  // 3 %: shared random numbers cancel most sampling error in the ratio, and
  // tilt-removed power lives at f >~ 1 / D where the FFT grid samples finely.
  CHECK(ratio == doctest::Approx(theory_ratio).epsilon(0.03));
}

TEST_CASE(
    "phase screen: seeded and reproducible, ScaleR0 goes as lambda^(6/5), bad options throw") {
  const PhaseScreenOptions o = ScreenOptions();
  std::mt19937_64 a(7), b(7), c(8);
  const RealArray<double> first = MakePhaseScreen(o, a);
  CHECK((first == MakePhaseScreen(o, b)).all());  // bit-identical, not just close
  // The generator is MakePhaseScreen with its set-up kept: same draws, same screen.
  std::mt19937_64 a_again(7);
  CHECK((PhaseScreenGenerator(o).Make(a_again) == first).all());
  // A different seed, or the next draw of the same generator, is a new screen.
  // Compare Laplacians: whole screens are dominated by a few large-scale
  // modes, so two independent ones correlate by +-0.5 by chance (seeds 7 and
  // 8: 0.65), whereas Laplacian samples decorrelate within a few samples,
  // leaving a chance correlation of ~1 / sqrt(126^2) = 0.01: "< 0.1" is safe.
  const RealArray<double> other = MakePhaseScreen(o, c);
  const RealArray<double> next = MakePhaseScreen(o, a);
  auto laplacian = [](const RealArray<double>& x) -> RealArray<double> {
    const int m = static_cast<int>(x.rows()) - 2;
    return x.block(0, 1, m, m) + x.block(2, 1, m, m) + x.block(1, 0, m, m) + x.block(1, 2, m, m) -
           4 * x.block(1, 1, m, m);
  };
  auto correlation = [&](const RealArray<double>& x, const RealArray<double>& y) {
    const RealArray<double> lx = laplacian(x), ly = laplacian(y);
    const RealArray<double> dx = lx - lx.mean(), dy = ly - ly.mean();
    return (dx * dy).sum() / std::sqrt(dx.square().sum() * dy.square().sum());
  };
  MESSAGE("Laplacian correlation with seed 8: ", correlation(first, other),
          ", with the next draw: ", correlation(first, next), ", with itself ",
          correlation(first, first));
  CHECK(std::abs(correlation(first, other)) < 0.1);
  CHECK(std::abs(correlation(first, next)) < 0.1);
  // A pair: .first is Make's screen, .second an independent one; MakeInto
  // reproduces both from the same state.
  const PhaseScreenGenerator generator(o);
  std::mt19937_64 d(7), e(7);
  const auto pair = generator.MakePair(d);
  CHECK((pair.first == first).all());
  MESSAGE("Laplacian correlation within a pair: ", correlation(pair.first, pair.second));
  CHECK(std::abs(correlation(pair.first, pair.second)) < 0.1);
  RealArray<double> into_first, into_second;
  generator.MakeInto(e, into_first, &into_second);
  CHECK((into_first == pair.first).all());
  CHECK((into_second == pair.second).all());
  CHECK(first.rows() == kScreen);
  CHECK(first.cols() == kScreen);
  CHECK(first.allFinite());

  // r0 ~ lambda^(6/5): 500 nm -> 1000 nm multiplies r0 by 2^1.2 = 2.297.
  CHECK(ScaleR0(0.1, 500e-9, 1000e-9) == doctest::Approx(0.1 * std::pow(2.0, 1.2)).epsilon(1e-12));
  CHECK(ScaleR0(0.1, 500e-9, 500e-9) == doctest::Approx(0.1).epsilon(1e-15));
  CHECK_THROWS_SAYING(ScaleR0(-0.1, 500e-9, 1e-6), "r0");
  CHECK_THROWS_SAYING(ScaleR0(0.1, 0.0, 1e-6), "from_wavelength");
  CHECK_THROWS_SAYING(ScaleR0(0.1, 5e-7, std::nan("")), "to_wavelength");

  PhaseScreenOptions bad = o;
  bad.r0 = -1;
  CHECK_THROWS_SAYING(bad.Validate(), "phase screen r0 = -1 m: must be finite and > 0");
  CHECK_THROWS_SAYING(MakePhaseScreen(bad, a), "phase screen r0 = -1 m");
  bad = o;
  bad.n = 4;
  CHECK_THROWS_SAYING(PhaseScreenGenerator{bad}, "phase screen n = 4: must be 8..");
  bad = o;
  bad.pitch = 0;
  CHECK_THROWS_SAYING(bad.Validate(), "phase screen pitch = 0 m: must be finite and > 0");
  bad = o;
  bad.outer_scale = 0.0;
  CHECK_THROWS_SAYING(bad.Validate(), "phase screen outer_scale = 0 m: must be finite and > 0");
  bad = o;
  bad.subharmonic_levels = -1;
  CHECK_THROWS_SAYING(bad.Validate(), "phase screen subharmonic_levels = -1: must be 0..");
  CHECK_NOTHROW(o.Validate());
}

TEST_CASE("frozen flow: whole-sample wind shifts frames exactly, fractional wind interpolates") {
  PhaseScreenOptions window = ScreenOptions();
  window.n = 64;
  const double rate = 100.0;  // Hz
  const int n = window.n;

  SUBCASE("3 samples per frame along +x: exact") {
    // 0.03 m / 0.01 m is 2.9999999999999996 in binary: snapped to 3.
    const FrozenFlow flow(window, 3.0, 0.0, rate, 11);
    CHECK(flow.shift_x() == 3.0);
    CHECK(flow.shift_y() == 0.0);
    for (int k = 0; k + 1 < 20; ++k) {
      const RealArray<double> now = flow.Frame(k), later = flow.Frame(k + 1);
      // The pattern moves downwind: later(x) = now(x - 3 samples).
      CHECK((later.rightCols(n - 3) == now.leftCols(n - 3)).all());
      CHECK(!(later == now).all());
    }
  }
  SUBCASE("2 samples per frame along +y, and (1, 1) along 45 degrees: exact") {
    const FrozenFlow up(window, 2.0, kPi / 2, rate, 12);
    const FrozenFlow diagonal(window, std::sqrt(2.0), kPi / 4, rate, 13);
    for (int k = 0; k + 1 < 10; ++k) {
      CHECK((up.Frame(k + 1).bottomRows(n - 2) == up.Frame(k).topRows(n - 2)).all());
      CHECK((diagonal.Frame(k + 1).bottomRightCorner(n - 1, n - 1) ==
             diagonal.Frame(k).topLeftCorner(n - 1, n - 1))
                .all());
    }
  }
  SUBCASE("0.3 samples per frame along -x: bilinear") {
    const FrozenFlow flow(window, 0.3, kPi, rate, 14);
    const RealArray<double> f0 = flow.Frame(0), f1 = flow.Frame(1), f2 = flow.Frame(2);
    // Frame 0 sits on screen samples, so frame 1 (0.3 samples upwind of it in
    // the screen) is exactly the two-tap bilinear blend of frame 0; 1e-12 of
    // the phase range allows for rounding in the blend only.
    const RealArray<double> blend = 0.7 * f0.leftCols(n - 1) + 0.3 * f0.rightCols(n - 1);
    const double range = f0.maxCoeff() - f0.minCoeff();
    CHECK((f1.leftCols(n - 1) - blend).abs().maxCoeff() < 1e-12 * range);
    // Ten frames move 3 whole samples: frame 10 is frame 0 shifted exactly.
    const RealArray<double> f10 = flow.Frame(10);
    CHECK((f10.leftCols(n - 3) == f0.rightCols(n - 3)).all());
    // Frame 2 from frame 1 is a blend of blends, which is only approximately
    // bilinear: the rule predicts 0.49 b0 + 0.42 b1 + 0.09 b2 where the truth
    // is 0.4 b0 + 0.6 b1 (b = screen samples), an error of 0.09 times the
    // second difference. For Kolmogorov phase that is 0.27 of the frame-to-
    // frame change (0.09 sqrt(4 - 2^(5/3)) / 0.3); loosely, < 0.4 of it.
    const RealArray<double> predicted = 0.7 * f1.leftCols(n - 1) + 0.3 * f1.rightCols(n - 1);
    const double error = std::sqrt((f2.leftCols(n - 1) - predicted).square().mean());
    const double change = std::sqrt((f2 - f1).square().mean());
    MESSAGE("bilinear prediction of frame 2 from frame 1: rms error ", error / change,
            " of the frame-to-frame change");
    CHECK(error < 0.4 * change);
  }
  SUBCASE("on the screen's grid the frames are blocks of the 2n x 2n screen a generator makes") {
    // Wind along -x moves the window to +x over the screen: frame k is the
    // block at column 3 k while it fits. The generator makes the same draws
    // in the same order on the same 128^2 grid, as one array; the flow keeps
    // the FFT part and evaluates the subharmonics and tilt itself, so the two
    // agree to the rounding of that sum (1e-12 of the range).
    const FrozenFlow flow(window, 3.0, kPi, rate, 16);
    CHECK(flow.screen_grid().nx == 2 * n);
    CHECK(flow.screen_grid().ny == 2 * n);
    PhaseScreenOptions whole = window;
    whole.n = 2 * n;
    std::mt19937_64 rng(16);
    const RealArray<double> screen = PhaseScreenGenerator(whole).Make(rng);
    const double range = screen.maxCoeff() - screen.minCoeff();
    for (int k = 0; 3 * k + n <= 2 * n; k += 7) {
      CHECK((flow.Frame(k) - screen.block(0, 3 * k, n, n)).abs().maxCoeff() < 1e-12 * range);
    }
  }
  SUBCASE("any number of frames: the FFT part wraps, and whole shifts stay exact across the wrap") {
    // 10 samples a frame: 40 frames cross the 128-sample period three times.
    const FrozenFlow flow(window, 10.0, 0.0, rate, 15);
    const Grid g = flow.screen_grid();
    MESSAGE("frozen flow screen ", g.Describe());
    CHECK(g.nx == 2 * n);
    for (int k = 0; k < 40; ++k) {
      const RealArray<double> now = flow.Frame(k), later = flow.Frame(k + 1);
      CHECK((later.rightCols(n - 10) == now.leftCols(n - 10)).all());
      CHECK(later.allFinite());
    }
    // The FFT part repeats after the period (12.8 frames: frame 64 is 5
    // periods on), the low orders (subharmonics, tilt) do not: without them
    // (the textbook FFT screen) frame 64 is frame 0 exactly, with them it is not.
    CHECK(!(flow.Frame(64) == flow.Frame(0)).all());
    PhaseScreenOptions textbook = window;
    textbook.subharmonic_levels = 0;
    const FrozenFlow periodic(textbook, 10.0, 0.0, rate, 15);
    CHECK((periodic.Frame(64) == periodic.Frame(0)).all());
    CHECK(!(periodic.Frame(32) == periodic.Frame(0)).all());
  }
  SUBCASE("bad arguments name themselves") {
    CHECK_THROWS_SAYING(FrozenFlow(window, -1.0, 0.0, rate, 1),
                        "frozen flow wind_speed = -1 m/s: must be finite and >= 0");
    CHECK_THROWS_SAYING(FrozenFlow(window, 1.0, std::nan(""), rate, 1),
                        "frozen flow wind_direction = nan rad: must be finite");
    CHECK_THROWS_SAYING(FrozenFlow(window, 1.0, 0.0, 0.0, 1),
                        "frozen flow frame_rate = 0 Hz: must be finite and > 0");
    PhaseScreenOptions bad = window;
    bad.r0 = 0.0;
    CHECK_THROWS_SAYING(FrozenFlow(bad, 1.0, 0.0, rate, 1), "phase screen r0 = 0 m");
    const FrozenFlow flow(window, 1.0, 0.0, rate, 1);
    CHECK_THROWS_SAYING(flow.Frame(-1), "frozen flow frame k = -1: must be >= 0");
    const FrozenFlow gale(window, 1e12, 0.0, rate, 1);  // 1e12 samples a frame
    CHECK_THROWS_SAYING(gale.Frame(2), "within 2^40 samples of travel");
    CHECK(gale.Frame(0).allFinite());
  }
}
