// The vectorised GS kernels (retrieval/internal/gs_kernels.h) and the GS loop
// built on them agree with the plain per-sample formulas they replaced,
// (on an AVX-512 CPU the vrsqrt14 path, with the portable loop on the remainder),
// including the edge cases the branch-free code handles by selects: a zero
// field sample, zero and fractional weights.
#include <doctest/doctest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <vector>

#include "optics/fft.h"
#include "optics/grid.h"
#include "retrieval/internal/gs_kernels.h"
#include "retrieval/solver.h"

using namespace nlcs;

namespace {

template <typename T>
ComplexArray<T> RandomField(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  ComplexArray<T> a(n, n);
  for (Eigen::Index k = 0; k < a.size(); ++k) a.data()[k] = std::complex<T>(T(g(rng)), T(g(rng)));
  a(0, 0) = 0;  // v = 0: v/|v| is taken as 1
  a(1, 1) = 0;
  return a;
}

// The per-sample formula of the original loop (retrieval/solver.cc before vectorising).
template <typename T>
double ReferenceReplace(ComplexArray<T>& field, const RealArray<T>& a, const RealArray<T>& w) {
  double misfit = 0.0;
  for (Eigen::Index k = 0; k < field.size(); ++k) {
    std::complex<T>& v = field.data()[k];
    const T m = std::sqrt(std::norm(v));
    const T wk = w.data()[k];
    misfit += static_cast<double>(wk * (m - a.data()[k]) * (m - a.data()[k]));
    if (wk == T(0)) continue;
    const std::complex<T> unit = m > T(0) ? v / m : std::complex<T>(1);
    v = wk * a.data()[k] * unit + (T(1) - wk) * v;
  }
  return misfit;
}

template <typename T>
void CheckKernels(double tolerance) {
  const int n = 37;  // odd, so vector loops have a remainder
  const ComplexArray<T> v0 = RandomField<T>(n, 1);
  RealArray<T> a = RealArray<T>::Random(n, n).abs();
  RealArray<T> w = RealArray<T>::Ones(n, n);
  w(0, 0) = 0;      // zero weight on a zero sample
  w(2, 3) = 0;      // zero weight on a lit sample
  w(4, 5) = 0.25;   // fractional weights blend
  w(1, 1) = 0.5;
  ComplexArray<T> expected = v0, got = v0;
  const double misfit_expected = ReferenceReplace(expected, a, w);
  const double misfit_got = internal::ReplaceAmplitude(got.data(), a.data(), w.data(), got.size());
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  CHECK(misfit_got == doctest::Approx(misfit_expected).epsilon(tolerance));
  // Unit weight: the null weight pointer gives the same as an array of ones.
  const RealArray<T> ones = RealArray<T>::Ones(n, n);
  expected = v0;
  got = v0;
  const double m1 = ReferenceReplace(expected, a, ones);
  const double m2 = internal::ReplaceAmplitude(got.data(), a.data(), static_cast<const T*>(nullptr),
                                               got.size());
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  CHECK(m2 == doctest::Approx(m1).epsilon(tolerance));
  // Pupil amplitude: p v/|v|, and p where v = 0.
  expected = v0;
  got = v0;
  for (Eigen::Index k = 0; k < expected.size(); ++k) {
    const T m = std::abs(expected.data()[k]);
    expected.data()[k] = m > T(0) ? expected.data()[k] * (a.data()[k] / m) : a.data()[k];
  }
  internal::ReplacePupilAmplitude(got.data(), a.data(), got.size());
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  // Separable product: v[i][j] hy[i] hx[j].
  std::vector<std::complex<T>> hy(n), hx(n);
  for (int k = 0; k < n; ++k) {
    hy[k] = std::polar(T(0.5), T(0.1 * k * k));
    hx[k] = std::polar(T(1), T(-0.07 * k * k));
  }
  expected = v0;
  got = v0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) expected(i, j) *= hy[i] * hx[j];
  internal::MultiplySeparable(got.data(), hy.data(), hx.data(), n, n);
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  // Accumulated separable product: sum + v[i][j] hy[i] hx[j].
  const ComplexArray<T> sum0 = RandomField<T>(n, 2);
  expected = sum0;
  got = sum0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) expected(i, j) += v0(i, j) * hy[i] * hx[j];
  internal::AddSeparableProduct(got.data(), v0.data(), hy.data(), hx.data(), n, n);
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  // A wide, short grid: rows of 19 samples (whole registers and a remainder) and 5 of them.
  {
    const int ny = 5, nx = 19;
    ComplexArray<T> wide_expected(ny, nx), wide_got(ny, nx);
    for (int i = 0; i < ny; ++i)
      for (int j = 0; j < nx; ++j) wide_expected(i, j) = wide_got(i, j) = v0(i, j) * hy[j];
    for (int i = 0; i < ny; ++i)
      for (int j = 0; j < nx; ++j) wide_expected(i, j) *= hy[i] * hx[j];
    internal::MultiplySeparable(wide_got.data(), hy.data(), hx.data(), ny, nx);
    CHECK((wide_got - wide_expected).abs().maxCoeff() <= tolerance);
  }
  // Rows longer than the AVX-512 loop's strip of 2048 columns: two strips and a remainder.
  {
    const int ny = 2, nx = 2048 + 8 + 3;
    std::vector<std::complex<T>> long_hx(nx);
    for (int j = 0; j < nx; ++j) long_hx[j] = std::polar(T(1), T(1e-4 * j * j));
    ComplexArray<T> v_long(ny, nx);
    std::mt19937 rng(3);
    std::normal_distribution<double> g;
    for (Eigen::Index k = 0; k < v_long.size(); ++k) v_long.data()[k] = std::complex<T>(T(g(rng)), T(g(rng)));
    ComplexArray<T> long_expected = v_long, long_got = v_long;
    for (int i = 0; i < ny; ++i)
      for (int j = 0; j < nx; ++j) long_expected(i, j) *= hy[i] * long_hx[j];
    internal::MultiplySeparable(long_got.data(), hy.data(), long_hx.data(), ny, nx);
    CHECK((long_got - long_expected).abs().maxCoeff() <= tolerance);
  }
  // L-BFGS misfit and gradient field: sum w (|v| - a)^2 and w (|v| - a) v/|v|, 0 where v = 0.
  expected = v0;
  got = v0;
  double misfit = 0.0;
  for (Eigen::Index k = 0; k < expected.size(); ++k) {
    std::complex<T>& v = expected.data()[k];
    const T m = std::sqrt(std::norm(v));
    const T d = m - a.data()[k];
    misfit += static_cast<double>(w.data()[k] * d * d);
    v = m > T(0) ? v * (w.data()[k] * d / m) : std::complex<T>(0);
  }
  const double misfit_kernel = internal::MisfitGradient(got.data(), a.data(), w.data(), got.size());
  CHECK((got - expected).abs().maxCoeff() <= tolerance);
  CHECK(misfit_kernel == doctest::Approx(misfit).epsilon(tolerance));
}

}  // namespace

TEST_CASE("GS kernels match the per-sample formulas, zero samples and weights included") {
  // The samples are O(1): a few ulp of rounding (FMA contraction, 1/sqrt vs division).
  CheckKernels<double>(1e-14);
  CheckKernels<float>(1e-5);
}

TEST_CASE("GS loop matches the original unvectorised loop to round-off") {
  // Three free-space planes with a partly zero-weighted one, pupil constraint on.
  // The pupil (radius n/4) leaves half the rows dark, so the loop runs its two
  // pupil-plane transforms as row-band ones (optics/fft.h Fft2Band); the
  // reference below uses whole transforms.
  const int n = 64;
  const Grid grid = Grid::Square(n, 60e-6);
  const double wavelength = 633e-9;
  const std::vector<double> z = {0.15, 0.45, 0.825};
  std::vector<Plane> planes;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.2, 1.0);
  for (size_t p = 0; p < z.size(); ++p) {
    Plane plane;
    plane.name = "z" + std::to_string(p);
    plane.z_eff = z[p];
    plane.amplitude = RealArray<double>(n, n);
    for (Eigen::Index k = 0; k < plane.amplitude.size(); ++k) plane.amplitude.data()[k] = u(rng);
    plane.amplitude /= std::sqrt(plane.amplitude.square().sum());
    plane.weight = RealArray<double>::Ones(n, n);
    if (p == 1) plane.weight.block(0, 0, 10, n).setZero();  // an edge without data
    planes.push_back(plane);
  }
  RealArray<double> pupil = RealArray<double>::Zero(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) pupil(i, j) = std::hypot(i - n / 2, j - n / 2) < n / 4 ? 1.0 : 0.0;
  RetrievalOptions options;
  options.algorithm = "gs";
  options.iterations = 25;
  options.tolerance = 0;
  const RetrievalResult got = MultiPlaneRetrieval<double>(grid, wavelength, planes, pupil, options).Run();

  // The original loop: full transfer functions, per-sample replacement.
  const Fft2<double> fft(n, n);
  auto transfer = [&](double dz) {
    ComplexArray<double> h(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const double fy = FftFrequency(i, n) / (n * grid.dy), fx = FftFrequency(j, n) / (n * grid.dx);
        h(i, j) = std::polar(1.0 / (n * n), -std::numbers::pi * wavelength * dz * (fx * fx + fy * fy));
      }
    return h;
  };
  const RealArray<double> p = pupil / std::sqrt(pupil.square().sum());
  double norm = 0;
  for (const Plane& plane : planes) norm += (plane.weight * plane.amplitude.square()).sum();
  ComplexArray<double> field = p.cast<std::complex<double>>();
  std::vector<double> history;
  for (int it = 0; it < options.iterations; ++it) {
    double cost = 0, previous = 0;
    for (size_t s = 0; s <= planes.size(); ++s) {
      const double next = s < planes.size() ? planes[s].z_eff : 0.0;
      fft.Forward(field.data());
      field *= transfer(next - previous);
      fft.InverseUnscaled(field.data());
      previous = next;
      if (s < planes.size()) {
        RealArray<double> a = planes[s].amplitude, w = planes[s].weight;
        cost += ReferenceReplace(field, a, w);
      }
    }
    for (Eigen::Index k = 0; k < field.size(); ++k) {
      const double m = std::abs(field.data()[k]);
      field.data()[k] = m > 0 ? field.data()[k] * (p.data()[k] / m) : p.data()[k];
    }
    history.push_back(cost / norm);
  }
  REQUIRE(got.summary.cost_history.size() == history.size());
  for (size_t k = 0; k < history.size(); ++k) {
    // Round-off of 25 x 8 transforms and products of unit-power fields: ~1e-13 relative.
    CHECK(got.summary.cost_history[k] == doctest::Approx(history[k]).epsilon(1e-9));
  }
  const ComplexArray<double> expected_field = field;
  double worst = 0;
  const RealArray<double> mask = (pupil > 0).cast<double>();
  for (Eigen::Index k = 0; k < field.size(); ++k) {
    if (mask.data()[k] == 0) continue;
    const std::complex<double> g = std::polar(got.amplitude.data()[k], got.phase.data()[k]);
    worst = std::max(worst, std::abs(g - expected_field.data()[k]) / p.data()[k]);
  }
  // Relative to the pupil amplitude. GS on these inconsistent random data
  // amplifies round-off: the fields agree to < 1e-9 after 1 and 5 iterations,
  // 2.5e-7 after 25 (measured), while the costs stay within 1e-9.
  MESSAGE("largest field difference after 25 iterations: ", worst);
  CHECK(worst < 1e-5);
  // Outside the pupil the field is exactly 0: amplitude 0 and phase 0 (not
  // atan2's 0 or pi by the signs of the zeros).
  int dark = 0;
  for (Eigen::Index k = 0; k < field.size(); ++k) {
    if (mask.data()[k] != 0) continue;
    ++dark;
    CHECK(got.amplitude.data()[k] == 0.0);
    CHECK(got.phase.data()[k] == 0.0);
  }
  CHECK(dark > 0);
}

TEST_CASE("GS kernels: tiny and subnormal fields stay finite") {
  // |v|^2 below the smallest normal number counts as dark (v/|v| = 1); just
  // above it the inverse square root by Newton steps still holds.
  auto check = [](auto tiny, auto small) {
    using T = decltype(tiny);
    std::vector<std::complex<T>> v = {{tiny, 0}, {0, small}, {small, small}};
    const std::vector<T> a = {T(0.5), T(0.5), T(0.5)};
    std::vector<std::complex<T>> p = v;
    internal::ReplaceAmplitude(v.data(), a.data(), static_cast<const T*>(nullptr), 3);
    CHECK(v[0] == std::complex<T>(T(0.5), 0));                        // dark: the measured amplitude, phase 0
    CHECK(std::abs(v[1] - std::complex<T>(0, T(0.5))) < T(1e-6));    // phase kept
    CHECK(std::abs(std::abs(v[2]) - T(0.5)) < T(1e-6));
    internal::ReplacePupilAmplitude(p.data(), a.data(), 3);
    CHECK(p[0] == std::complex<T>(T(0.5), 0));
    CHECK(std::abs(p[1] - std::complex<T>(0, T(0.5))) < T(1e-6));
  };
  check(1e-20f, 1e-18f);    // |v|^2 = 1e-40 (subnormal) and 1e-36 (normal) in float
  check(1e-160, 1e-150);    // 1e-320 (subnormal) and 1e-300 in double
}

TEST_CASE("PupilRowBand: the rows holding the pupil, or none when that is every row or no row") {
  RealArray<double> pupil = RealArray<double>::Zero(16, 12);
  CHECK_FALSE(internal::PupilRowBand<float>(pupil, FftRigor::kEstimate).has_value());  // no light
  pupil(3, 5) = 1.0;
  pupil(9, 0) = 0.5;
  const auto band = internal::PupilRowBand<double>(pupil, FftRigor::kEstimate);
  REQUIRE(band.has_value());
  CHECK(band->row_begin() == 3);
  CHECK(band->row_end() == 10);
  pupil(0, 2) = pupil(15, 11) = 1e-300;  // any non-zero sample counts: the band would be every row
  CHECK_FALSE(internal::PupilRowBand<double>(pupil, FftRigor::kEstimate).has_value());
}

namespace {

// LikelihoodGradient against the per-sample formula in long double with
// std::log: counts from far below to far above the model (d = mu / ns - 1
// from -0.999 to 1e3, and |d| < 0.01 where the series takes over), on
// both sides of the series' switch, and fractional and zero weights.
template <typename T>
void CheckLikelihoodKernel(double tolerance) {
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> u01;
  const std::ptrdiff_t count = 3000;  // more than one chunk
  std::vector<std::complex<T>> v(count), expected(count);
  std::vector<T> ns(count), w(count);
  const T c = T(5e4), s = T(3.5);
  long double sum = 0;
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    v[k] = std::complex<T>(T(u01(rng) * 0.02), T(u01(rng) * 0.02));
    const long double mu = (long double)c * std::norm(std::complex<long double>(v[k])) + s;
    // ns = mu / (1 + d) with log10(1 + d) spread over [-3, 3], a tenth very close to mu.
    const double d = k % 10 == 0 ? (u01(rng) - 0.5) * 0.03 : std::pow(10.0, 6.0 * u01(rng) - 3.0) - 1.0;
    ns[k] = T(mu / (1.0L + d));
    w[k] = k % 7 == 0 ? T(0) : k % 3 == 0 ? T(u01(rng)) : T(1);
    const long double n = ns[k];
    sum += w[k] * (mu - n - n * std::log(mu / n));
    expected[k] = std::complex<T>(std::complex<long double>(v[k]) * ((long double)w[k] * c * (1.0L - n / mu)));
  }
  const std::vector<std::complex<T>> v0 = v;
  const double misfit = internal::LikelihoodGradient(v.data(), ns.data(), w.data(), c, s, count);
  CHECK(misfit == doctest::Approx(double(sum)).epsilon(tolerance));
  // The gradient against its value plus its scale w c |v|: near mu = ns
  // the factor 1 - ns / mu is a difference of nearly equal numbers, which no
  // arithmetic resolves better than T's rounding of mu.
  double worst = 0.0;
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    const double scale = std::max(std::abs(std::complex<double>(expected[k])) +
                                      double(w[k]) * double(c) * std::abs(std::complex<double>(v0[k])),
                                  1e-30);
    worst = std::max(worst, std::abs(std::complex<double>(v[k]) - std::complex<double>(expected[k])) / scale);
  }
  MESSAGE(std::string(sizeof(T) == 4 ? "float" : "double"), ": misfit ", std::abs(misfit / double(sum) - 1.0),
          " relative, gradient ", worst);
  CHECK(worst < tolerance);
}

}  // namespace

TEST_CASE("likelihood kernel matches the per-sample formula (long double, std::log), float and double") {
  // Double: the own logarithm's series is exact to ~3e-17 and each sample
  // rounds a few times (~1e-16 each; measured 4e-16); 1e-13 is the check.
  // Float: ~6e-8 per operation, a few per sample, and partial sums over
  // chunks of 1024 in float (measured 2e-7); 2e-6 is the check.
  CheckLikelihoodKernel<double>(1e-13);
  CheckLikelihoodKernel<float>(2e-6);
}
