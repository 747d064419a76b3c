#include "sim/turbulence.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <tuple>
#include <utility>
#include <vector>

#include "core/error.h"
#include "optics/fft.h"

namespace nlcs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kMaxSide = 65536;
constexpr int kMaxLevels = 16;
// Each subharmonic level replaces the FFT cells with |kx|, |ky| <= this
// (5 x 5 around DC) by 15 x 15 cells a third the size, and so on inwards.
// The pupil-scale modes of a screen twice the pupil (f ~ 2 df) then see
// frequencies a third as far apart: with Lane's 3 x 3 (half-width 0) the
// FFT grid's coarse angles at f ~ 2 df make the two astigmatisms of a
// D = n/2 pupil differ by 25 %; with 2 they agree to 0.5 %.
constexpr int kSubdividedHalfWidth = 2;
constexpr long long kMaxCachedSamples = 1LL << 20;  // 16 MiB of complex doubles
// Positions this close to a sample are that sample: k * 0.3 / 0.1 is not
// exactly 3 k in binary, and whole-sample wind should shift frames exactly.
constexpr double kSnap = 1e-9;

using Complex = std::complex<double>;

struct Quadrature {
  std::vector<double> nodes;  // on [-1, 1]
  std::vector<double> weights;
};

// Gauss-Legendre rule by Newton iteration on P_n (exact for degree 2n - 1).
Quadrature GaussLegendre(int n) {
  Quadrature q{std::vector<double>(n), std::vector<double>(n)};
  for (int i = 0; i < n; ++i) {
    double x = std::cos(kPi * (i + 0.75) / (n + 0.5));
    double derivative = 1.0;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p_prev = 1.0, p = x;
      for (int k = 2; k <= n; ++k) {
        const double p_next = ((2 * k - 1) * x * p - (k - 1) * p_prev) / k;
        p_prev = p;
        p = p_next;
      }
      derivative = n * (x * p - p_prev) / (x * x - 1.0);
      const double step = p / derivative;
      x -= step;
      if (std::abs(step) < 1e-15) break;
    }
    q.nodes[i] = x;
    q.weights[i] = 2.0 / ((1.0 - x * x) * derivative * derivative);
  }
  return q;
}

// 12 points integrate a cell's PSD |f|^2 (smooth; it varies at most
// 3^(5/3) = 6x across a cell next to the origin) to ~1e-8.
const Quadrature& CellRule() {
  static const Quadrature rule = GaussLegendre(12);
  return rule;
}
const Quadrature& HoleRule() {
  static const Quadrature rule = GaussLegendre(24);
  return rule;
}

// 0.023 r0^(-5/3) (f^2 + 1/L0^2)^(-11/6), rad^2 m^2, as a function of f^2.
class VonKarmanPsd {
 public:
  VonKarmanPsd(double r0, const std::optional<double>& outer_scale)
      : scale_(0.023 * std::pow(r0, -5.0 / 3.0)),
        inv_l0_squared_(outer_scale ? 1.0 / (*outer_scale * *outer_scale) : 0.0) {}
  double operator()(double f_squared) const {
    return scale_ * std::pow(f_squared + inv_l0_squared_, -11.0 / 6.0);
  }

 private:
  double scale_;
  double inv_l0_squared_;
};

// Variance (rad^2) carried by the cell of width wx x wy (cycles/m) centred
// on (cx, cy) != 0: integral of PSD(f) |f|^2 / |f_c|^2, the cell's exact
// share of D(r) while 2 pi f r << 1 (header comment).
double CellWeight(const VonKarmanPsd& psd, double cx, double cy, double wx, double wy) {
  const Quadrature& q = CellRule();
  double sum = 0.0;
  for (std::size_t a = 0; a < q.nodes.size(); ++a) {
    const double fx = cx + 0.5 * wx * q.nodes[a];
    for (std::size_t b = 0; b < q.nodes.size(); ++b) {
      const double fy = cy + 0.5 * wy * q.nodes[b];
      const double f2 = fx * fx + fy * fy;
      sum += q.weights[a] * q.weights[b] * psd(f2) * f2;
    }
  }
  return sum * 0.25 * wx * wy / (cx * cx + cy * cy);
}

// Variances (rad^2/m^2) of the x and y phase gradients that the cell
// |fx| < wx/2, |fy| < wy/2 holds: integral of PSD(f) (2 pi f_x)^2 (resp. f_y).
// In polar coordinates with u = t^3 the Kolmogorov integrand PSD u^3 du
// becomes a constant in t, so Gauss-Legendre stays exact at the singular
// origin; the angle is split at the cell's corner, where R(theta) kinks.
std::pair<double, double> HoleTiltVariance(const VonKarmanPsd& psd, double wx, double wy) {
  const Quadrature& q = HoleRule();
  const double hx = 0.5 * wx, hy = 0.5 * wy;
  auto radial = [&](double radius) {  // integral_0^R PSD(u) u^3 du
    const double t_max = std::cbrt(radius);
    double sum = 0.0;
    for (std::size_t i = 0; i < q.nodes.size(); ++i) {
      const double t = 0.5 * t_max * (1.0 + q.nodes[i]);
      const double u = t * t * t;
      sum += q.weights[i] * psd(u * u) * u * u * u * 3.0 * t * t;
    }
    return 0.5 * t_max * sum;
  };
  const double corner = std::atan2(hy, hx);
  double cos2 = 0.0, sin2 = 0.0;
  for (int segment = 0; segment < 2; ++segment) {
    const double lo = segment == 0 ? 0.0 : corner;
    const double hi = segment == 0 ? corner : 0.5 * kPi;
    for (std::size_t i = 0; i < q.nodes.size(); ++i) {
      const double theta = lo + 0.5 * (hi - lo) * (1.0 + q.nodes[i]);
      const double c = std::cos(theta), s = std::sin(theta);
      const double inner = radial(segment == 0 ? hx / c : hy / s);
      cos2 += 0.5 * (hi - lo) * q.weights[i] * c * c * inner;
      sin2 += 0.5 * (hi - lo) * q.weights[i] * s * s * inner;
    }
  }
  // Four quadrants, and (2 pi f_x)^2 = 4 pi^2 u^2 cos^2.
  const double factor = 4.0 * 4.0 * kPi * kPi;
  return {factor * cos2, factor * sin2};
}

double Snap(double x) {
  const double nearest = std::round(x);
  return std::abs(x - nearest) < kSnap ? nearest : x;
}

// Smallest size >= m whose only prime factors are 2, 3, 5, 7 (fast FFTs).
long long SmoothSize(long long m) {
  for (long long s = std::max(m, 1LL);; ++s) {
    long long r = s;
    for (long long p : {2, 3, 5, 7}) {
      while (r % p == 0) r /= p;
    }
    if (r == 1) return s;
  }
}

void RequirePositiveLength(double value, const char* field, const char* extra = "") {
  if (!std::isfinite(value) || value <= 0.0) {
    throw InvalidArgument(
        Concat("phase screen ", field, " = ", value, " m: must be finite and > 0", extra));
  }
}

}  // namespace

namespace internal {

// An ny x nx screen at one pitch; FrozenFlow needs non-square ones.
class ScreenSynthesizer {
 public:
  ScreenSynthesizer(int ny, int nx, const PhaseScreenOptions& options)
      : ny_(ny), nx_(nx), pitch_(options.pitch), fft_(ny, nx) {
    const VonKarmanPsd psd(options.r0, options.outer_scale);
    const double dfx = 1.0 / (nx * options.pitch);
    const double dfy = 1.0 / (ny * options.pitch);
    const int levels = options.subharmonic_levels;

    amplitude_.resize(ny, nx);
    for (int i = 0; i < ny; ++i) {
      const int ky = FftFrequency(i, ny);
      const double fy = ky * dfy;
      for (int j = 0; j < nx; ++j) {
        const int kx = FftFrequency(j, nx);
        const double fx = kx * dfx;
        // DC is piston (arbitrary); with subharmonics the central block is theirs.
        const bool subdivided = levels > 0 && std::abs(kx) <= kSubdividedHalfWidth &&
                                std::abs(ky) <= kSubdividedHalfWidth;
        const double weight =
            (kx == 0 && ky == 0) || subdivided ? 0.0 : psd(fx * fx + fy * fy) * dfx * dfy;
        amplitude_(i, j) = std::sqrt(weight);
      }
    }

    x_.resize(nx);
    y_.resize(ny);
    for (int j = 0; j < nx; ++j) x_(j) = (j - nx / 2) * options.pitch;
    for (int i = 0; i < ny; ++i) y_(i) = (i - ny / 2) * options.pitch;

    // Level p: cells of side df / 3^p at a df / 3^p, |a|, |b| <= 3 m + 1 (they
    // tile the previous level's central (2 m + 1)^2 cells), less their own
    // central (2 m + 1)^2 cells, which the next level takes; the last level
    // keeps all but (0, 0), whose content is the tilt below.
    ey_.resize(ny, 2 * kWidth * levels);
    double sx = dfx, sy = dfy;  // cell side at the current level
    for (int p = 1; p <= levels; ++p) {
      sx /= 3.0;
      sy /= 3.0;
      Level level;
      level.sx = sx;
      level.sy = sy;
      level.ex.resize(nx, kWidth);
      level.amplitude = RealArray<double>::Zero(kWidth, kWidth);
      for (int a = -kReach; a <= kReach; ++a) {
        for (int j = 0; j < nx; ++j) {
          level.ex(j, a + kReach) = std::polar(1.0, 2.0 * kPi * a * sx * x_(j));
        }
        for (int i = 0; i < ny; ++i) {
          const Complex e = std::polar(1.0, 2.0 * kPi * a * sy * y_(i));
          ey_(i, 2 * kWidth * (p - 1) + a + kReach) = e.real();
          ey_(i, 2 * kWidth * (p - 1) + kWidth + a + kReach) = e.imag();
        }
      }
      for (int b = -kReach; b <= kReach; ++b) {
        for (int a = -kReach; a <= kReach; ++a) {
          const bool inner =
              std::abs(a) <= kSubdividedHalfWidth && std::abs(b) <= kSubdividedHalfWidth;
          if ((a == 0 && b == 0) || (inner && p < levels)) continue;
          level.amplitude(b + kReach, a + kReach) =
              std::sqrt(CellWeight(psd, a * sx, b * sy, sx, sy));
        }
      }
      levels_.push_back(std::move(level));
    }
    if (levels > 0) {
      const auto [var_x, var_y] = HoleTiltVariance(psd, sx, sy);
      tilt_sigma_x_ = std::sqrt(var_x);
      tilt_sigma_y_ = std::sqrt(var_y);
    }
  }

  // The real part of the sum into *re and, if im != nullptr, the imaginary
  // part into *im. The two are independent screens with the same statistics:
  // Cov(Re phi(x), Im phi(x')) = sum_k w_k sin(2 pi f_k . (x' - x)) vanishes
  // because the weights are even in f. Deviates: the spectrum, the levels,
  // then one tilt per screen made.
  void Make(std::mt19937_64& rng, RealArray<double>* re, RealArray<double>* im) const {
    std::normal_distribution<double> normal;
    // The spectrum's scratch is kept per thread for screens up to
    // kMaxCachedSamples: allocating 256 KB afresh for each 128^2 screen costs
    // as much in page faults as the synthesis. Larger screens are rare enough
    // to allocate, and too big to keep.
    thread_local ComplexArray<double> cached;
    ComplexArray<double> local;
    ComplexArray<double>& spectrum =
        static_cast<long long>(ny_) * nx_ <= kMaxCachedSamples ? cached : local;
    Synthesise(normal, rng, spectrum);
    *re = spectrum.real();
    if (im != nullptr) *im = spectrum.imag();

    if (!levels_.empty()) {
      // sum_{a,b} c_ba exp(2 pi i (a sx x + b sy y)) is separable: Ey C Ex^T,
      // with B = C Ex^T (small). Re(Ey B) = Re Ey Re B - Im Ey Im B and
      // Im(Ey B) = Re Ey Im B + Im Ey Re B: one real product per screen over
      // all levels, accumulated in place.
      const Eigen::Index rows = ey_.cols();
      Eigen::MatrixXd b_re(rows, nx_), b_im;
      if (im != nullptr) b_im.resize(rows, nx_);
      for (std::size_t p = 0; p < levels_.size(); ++p) {
        const Level& level = levels_[p];
        const Eigen::MatrixXcd c = DrawCoefficients(level, normal, rng);
        const Eigen::MatrixXcd product = c * level.ex.transpose();
        const Eigen::Index top = 2 * kWidth * static_cast<Eigen::Index>(p);
        b_re.middleRows(top, kWidth) = product.real();
        b_re.middleRows(top + kWidth, kWidth) = -product.imag();
        if (im != nullptr) {
          b_im.middleRows(top, kWidth) = product.imag();
          b_im.middleRows(top + kWidth, kWidth) = product.real();
        }
      }
      AddProduct(b_re, *re);
      if (im != nullptr) AddProduct(b_im, *im);
    }

    AddTilt(normal, rng, *re);
    if (im != nullptr) AddTilt(normal, rng, *im);
  }

  // The same draws as Make(rng, re, nullptr), kept apart: the FFT part (an
  // ny x nx screen that is periodic with the grid), and the subharmonic
  // coefficients and tilt, which AddLowOrder evaluates at any sample, on the
  // grid or beyond it. FrozenFlow wraps the first and extends the second.
  void MakeSplit(std::mt19937_64& rng, RealArray<double>* periodic, LowOrder* low) const {
    std::normal_distribution<double> normal;
    ComplexArray<double> spectrum;
    Synthesise(normal, rng, spectrum);
    *periodic = spectrum.real();
    low->coefficients.clear();
    for (const Level& level : levels_) low->coefficients.push_back(DrawCoefficients(level, normal, rng));
    std::tie(low->gx, low->gy) = DrawTilt(normal, rng);
  }

  // lattice(i, j) += the subharmonics and tilt of `low` at grid sample (row
  // i0 + i, column j0 + j), any integers: x = (j0 + j - nx / 2) pitch as in
  // Make. Each sample's value depends only on its (row, column), summed in
  // one fixed order, so a window moved by whole samples gets the very same
  // numbers (frozen flow's exact shifts).
  void AddLowOrder(const LowOrder& low, long long i0, long long j0, RealArray<double>& lattice) const {
    const Eigen::Index rows = lattice.rows(), cols = lattice.cols();
    RealArray<double> sum = RealArray<double>::Zero(rows, cols);
    Eigen::MatrixXcd ex(kWidth, cols), ey(rows, kWidth);
    Eigen::MatrixXcd bx(kWidth, cols);
    for (std::size_t p = 0; p < low.coefficients.size(); ++p) {
      const double sx = levels_[p].sx, sy = levels_[p].sy;
      for (int a = -kReach; a <= kReach; ++a) {
        for (Eigen::Index j = 0; j < cols; ++j) {
          ex(a + kReach, j) = std::polar(1.0, 2.0 * kPi * a * sx * X(j0 + j));
        }
        for (Eigen::Index i = 0; i < rows; ++i) {
          ey(i, a + kReach) = std::polar(1.0, 2.0 * kPi * a * sy * Y(i0 + i));
        }
      }
      const Eigen::MatrixXcd& c = low.coefficients[p];
      for (int b = 0; b < kWidth; ++b) {
        for (Eigen::Index j = 0; j < cols; ++j) {
          Complex t = 0.0;
          for (int a = 0; a < kWidth; ++a) t += c(b, a) * ex(a, j);
          bx(b, j) = t;
        }
      }
      for (Eigen::Index i = 0; i < rows; ++i) {
        for (int b = 0; b < kWidth; ++b) {
          const Complex e = ey(i, b);
          for (Eigen::Index j = 0; j < cols; ++j) sum(i, j) += (e * bx(b, j)).real();
        }
      }
    }
    for (Eigen::Index i = 0; i < rows; ++i) {
      for (Eigen::Index j = 0; j < cols; ++j) {
        lattice(i, j) += sum(i, j);
        lattice(i, j) += low.gx * X(j0 + j);
        lattice(i, j) += low.gy * Y(i0 + i);
      }
    }
  }

 private:
  static constexpr int kReach = 3 * kSubdividedHalfWidth + 1;
  static constexpr int kWidth = 2 * kReach + 1;

  struct Level {
    Eigen::MatrixXcd ex;          // exp(2 pi i a sx x_j): row j, column a + kReach
    RealArray<double> amplitude;  // sqrt(weight): row b + kReach, column a + kReach
    double sx = 0.0, sy = 0.0;    // cell side (cycles/m)
  };

  // Coordinates (m) of any column or row, on the grid (x_, y_) or beyond it.
  double X(long long j) const { return static_cast<double>(j - nx_ / 2) * pitch_; }
  double Y(long long i) const { return static_cast<double>(i - ny_ / 2) * pitch_; }

  // screen += Ey B, one matrix-vector product per row. A single matrix
  // product would be faster on an idle machine, but nlcs_sim builds with
  // OpenMP and Eigen would split this small product across threads, whose
  // barrier costs milliseconds whenever another process holds a core.
  void AddProduct(const Eigen::MatrixXd& b, RealArray<double>& screen) const {
    using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::Map<RowMajorMatrix> out(screen.data(), screen.rows(), screen.cols());
    for (Eigen::Index i = 0; i < out.rows(); ++i) out.row(i).noalias() += ey_.row(i) * b;
  }

  // A screen's deviates come in this order: the FFT part's (Synthesise:
  // drawn into `spectrum` and transformed), each level's c_ba, the tilt's.
  void Synthesise(std::normal_distribution<double>& normal, std::mt19937_64& rng,
                  ComplexArray<double>& spectrum) const {
    spectrum.resize(ny_, nx_);
    for (int i = 0; i < ny_; ++i) {
      for (int j = 0; j < nx_; ++j) spectrum(i, j) = amplitude_(i, j) * Draw(normal, rng);
    }
    fft_.InverseUnscaled(spectrum.data());
  }
  static Eigen::MatrixXcd DrawCoefficients(const Level& level, std::normal_distribution<double>& normal,
                                           std::mt19937_64& rng) {
    Eigen::MatrixXcd c(kWidth, kWidth);
    for (int b = 0; b < kWidth; ++b) {
      for (int a = 0; a < kWidth; ++a) c(b, a) = level.amplitude(b, a) * Draw(normal, rng);
    }
    return c;
  }
  std::pair<double, double> DrawTilt(std::normal_distribution<double>& normal, std::mt19937_64& rng) const {
    const double gx = tilt_sigma_x_ * normal(rng);
    const double gy = tilt_sigma_y_ * normal(rng);
    return {gx, gy};
  }
  // Two statements per deviate pair: argument evaluation order is unspecified.
  static Complex Draw(std::normal_distribution<double>& normal, std::mt19937_64& rng) {
    const double real = normal(rng);
    const double imag = normal(rng);
    return Complex(real, imag);
  }

  void AddTilt(std::normal_distribution<double>& normal, std::mt19937_64& rng,
               RealArray<double>& screen) const {
    const auto [gx, gy] = DrawTilt(normal, rng);
    screen.rowwise() += gx * x_;
    screen.colwise() += gy * y_.transpose();
  }

  int ny_;
  int nx_;
  double pitch_;
  Fft2<double> fft_;
  RealArray<double> amplitude_;                // sqrt(weight) per FFT cell, FFT order
  Eigen::Array<double, 1, Eigen::Dynamic> x_;  // m, grid.h coordinates
  Eigen::Array<double, 1, Eigen::Dynamic> y_;
  std::vector<Level> levels_;
  // [Re Ey_1, Im Ey_1, Re Ey_2, ...]: exp(2 pi i b sy y_i), row i, kWidth
  // columns each.
  Eigen::MatrixXd ey_;
  double tilt_sigma_x_ = 0.0;  // rad/m
  double tilt_sigma_y_ = 0.0;
};

}  // namespace internal

void PhaseScreenOptions::Validate() const {
  if (n < 8 || n > kMaxSide) {
    throw InvalidArgument(Concat("phase screen n = ", n, ": must be 8..", kMaxSide, " samples"));
  }
  RequirePositiveLength(pitch, "pitch");
  RequirePositiveLength(r0, "r0");
  if (outer_scale) {
    RequirePositiveLength(*outer_scale, "outer_scale", " (leave it unset for Kolmogorov)");
  }
  if (subharmonic_levels < 0 || subharmonic_levels > kMaxLevels) {
    throw InvalidArgument(Concat("phase screen subharmonic_levels = ", subharmonic_levels,
                                 ": must be 0..", kMaxLevels));
  }
}

PhaseScreenGenerator::PhaseScreenGenerator(const PhaseScreenOptions& options) : options_(options) {
  options_.Validate();
  synth_ = std::make_shared<const internal::ScreenSynthesizer>(options_.n, options_.n, options_);
}

RealArray<double> PhaseScreenGenerator::Make(std::mt19937_64& rng) const {
  RealArray<double> screen;
  synth_->Make(rng, &screen, nullptr);
  return screen;
}

std::pair<RealArray<double>, RealArray<double>> PhaseScreenGenerator::MakePair(
    std::mt19937_64& rng) const {
  std::pair<RealArray<double>, RealArray<double>> screens;
  synth_->Make(rng, &screens.first, &screens.second);
  return screens;
}

void PhaseScreenGenerator::MakeInto(std::mt19937_64& rng, RealArray<double>& first,
                                    RealArray<double>* second) const {
  synth_->Make(rng, &first, second);
}

RealArray<double> MakePhaseScreen(const PhaseScreenOptions& options, std::mt19937_64& rng) {
  return PhaseScreenGenerator(options).Make(rng);
}

double ScaleR0(double r0, double from_wavelength, double to_wavelength) {
  RequirePositive(r0, "ScaleR0 r0 (m)");
  RequirePositive(from_wavelength, "ScaleR0 from_wavelength (m)");
  RequirePositive(to_wavelength, "ScaleR0 to_wavelength (m)");
  return r0 * std::pow(to_wavelength / from_wavelength, 6.0 / 5.0);
}

FrozenFlow::FrozenFlow(const PhaseScreenOptions& window, double wind_speed, double wind_direction,
                       double frame_rate, std::uint64_t seed)
    : window_(window) {
  window_.Validate();
  if (!std::isfinite(wind_speed) || wind_speed < 0.0) {
    throw InvalidArgument(
        Concat("frozen flow wind_speed = ", wind_speed, " m/s: must be finite and >= 0"));
  }
  if (!std::isfinite(wind_direction)) {
    throw InvalidArgument(
        Concat("frozen flow wind_direction = ", wind_direction, " rad: must be finite"));
  }
  if (!std::isfinite(frame_rate) || frame_rate <= 0.0) {
    throw InvalidArgument(
        Concat("frozen flow frame_rate = ", frame_rate, " Hz: must be finite and > 0"));
  }
  const double step = wind_speed / frame_rate / window_.pitch;  // samples per frame
  shift_x_ = Snap(step * std::cos(wind_direction));
  shift_y_ = Snap(step * std::sin(wind_direction));
  // Twice the window, so the window spans at most half the FFT part's period.
  const int side = static_cast<int>(SmoothSize(2LL * window_.n));
  if (side > kMaxSide) {
    throw InvalidArgument(Concat("frozen flow: a window of n = ", window_.n, " needs a ", side,
                                 "-sample screen, more than ", kMaxSide, ": use a smaller window"));
  }
  synth_ = std::make_shared<const internal::ScreenSynthesizer>(side, side, window_);
  std::mt19937_64 rng(seed);
  synth_->MakeSplit(rng, &periodic_, &low_);
}

FrozenFlow::~FrozenFlow() = default;

RealArray<double> FrozenFlow::Frame(int k) const {
  // Screen sample under window sample (0, 0): the pattern moves downwind, so
  // the window moves upwind over the screen.
  const double u = Snap(-k * shift_x_);
  const double v = Snap(-k * shift_y_);
  constexpr double kMaxTravel = 1099511627776.0;  // 2^40 samples: exact in double, with room
  if (k < 0 || std::abs(u) > kMaxTravel || std::abs(v) > kMaxTravel) {
    throw InvalidArgument(Concat("frozen flow frame k = ", k,
                                 ": must be >= 0 and within 2^40 samples of travel"));
  }
  const int n = window_.n;
  const long long j0 = static_cast<long long>(std::floor(u));
  const long long i0 = static_cast<long long>(std::floor(v));
  const double fu = u - static_cast<double>(j0), fv = v - static_cast<double>(i0);
  // The screen on the samples the window needs (one more row or column for a
  // bilinear neighbour): the FFT part wrapped, plus the low orders there.
  const long long p = periodic_.rows();
  auto wrap = [p](long long m) { return ((m % p) + p) % p; };
  RealArray<double> lattice(n + (fv > 0.0), n + (fu > 0.0));
  for (Eigen::Index i = 0; i < lattice.rows(); ++i) {
    const long long r = wrap(i0 + i);
    for (Eigen::Index j = 0; j < lattice.cols(); ++j) lattice(i, j) = periodic_(r, wrap(j0 + j));
  }
  synth_->AddLowOrder(low_, i0, j0, lattice);
  // Weights of exactly 1 and 0 when on a sample, so whole shifts are exact.
  RealArray<double> frame = (1.0 - fu) * (1.0 - fv) * lattice.block(0, 0, n, n);
  if (fu > 0.0) frame += fu * (1.0 - fv) * lattice.block(0, 1, n, n);
  if (fv > 0.0) frame += (1.0 - fu) * fv * lattice.block(1, 0, n, n);
  if (fu > 0.0 && fv > 0.0) frame += fu * fv * lattice.block(1, 1, n, n);
  return frame;
}

Grid FrozenFlow::screen_grid() const {
  return Grid::Make(static_cast<int>(periodic_.cols()), static_cast<int>(periodic_.rows()),
                    window_.pitch, window_.pitch, "frozen flow screen");
}

}  // namespace nlcs
