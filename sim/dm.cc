#include "sim/dm.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "core/error.h"
#include "optics/zernike.h"
#include "scene/layout.h"

namespace nlcs {
namespace {

void ValidateConfig(const DmConfig& config) {
  // The scene's range: the Gram matrix over actuator pairs grows as n^4.
  if (config.actuators_across < 2 || config.actuators_across > 64) {
    throw InvalidArgument(
        Concat("dm.actuators = ", config.actuators_across, ": must be in [2, 64]"));
  }
  RequirePositive(config.pitch, "dm.pitch");
  if (!(config.coupling > 0.0 && config.coupling < 1.0)) {
    throw InvalidArgument(Concat("dm.coupling = ", config.coupling, ": must be in (0, 1)"));
  }
  RequirePositive(config.stroke, "dm.stroke");
  if (!(config.incidence_angle >= 0.0 && config.incidence_angle < std::numbers::pi / 2)) {
    throw InvalidArgument(
        Concat("dm.incidence_angle = ", config.incidence_angle, ": must be in [0, pi/2) rad"));
  }
  if (config.mask != "square" && config.mask != "square-minus-corners" && config.mask != "circle") {
    throw InvalidArgument(Concat("dm.mask = \"", config.mask,
                                 "\": must be one of \"square-minus-corners\", \"square\", "
                                 "\"circle\""));
  }
}

// Throws InvalidArgument unless `command` has one finite value per actuator.
void CheckCommand(const Eigen::VectorXd& command, int num_actuators) {
  if (command.size() != num_actuators) {
    throw InvalidArgument(Concat("dm command: length ", command.size(),
                                 ": must equal the number of active actuators (", num_actuators,
                                 ")"));
  }
  for (Eigen::Index i = 0; i < command.size(); ++i) {
    if (!std::isfinite(command(i))) {
      throw InvalidArgument(Concat("dm command[", i, "] = ", command(i), ": must be finite"));
    }
  }
}

// Solves (H_FF) x_F = rhs_F for the index set F.
Eigen::VectorXd SolveSubset(const Eigen::MatrixXd& h, const Eigen::VectorXd& rhs,
                            const std::vector<int>& free) {
  const int m = static_cast<int>(free.size());
  Eigen::MatrixXd h_ff(m, m);
  Eigen::VectorXd r(m);
  for (int a = 0; a < m; ++a) {
    r(a) = rhs(free[a]);
    for (int b = 0; b < m; ++b) h_ff(a, b) = h(free[a], free[b]);
  }
  return h_ff.ldlt().solve(r);
}

}  // namespace

void DmFitOptions::Validate() const {
  if (!std::isfinite(regularization) || regularization < 0.0) {
    throw InvalidArgument(
        Concat("dm fit.regularization = ", regularization, ": must be finite and >= 0"));
  }
  if (max_iterations < 0) {
    throw InvalidArgument(Concat("dm fit.max_iterations = ", max_iterations, ": must be >= 0"));
  }
}

DeformableMirror::DeformableMirror(const DmConfig& config, const Grid& pupil_grid,
                                   double pupil_diameter)
    : config_(config), pupil_grid_(pupil_grid), pupil_diameter_(pupil_diameter) {
  ValidateConfig(config_);
  pupil_grid_.Validate("dm pupil grid");
  RequirePositive(pupil_diameter_, "dm pupil_diameter (m)");
  n_ = config_.actuators_across;
  const double pitch = config_.pitch;
  pupil_to_dm_ = (n_ - 1) * pitch / pupil_diameter_;

  // Registration: nominal positions magnified, rotated, then shifted (in
  // pupil pitches); influence functions scale with the magnification.
  const DmRegistration& reg = config_.registration;
  if (!(reg.magnification > 0.0) || !std::isfinite(reg.rotation) || !std::isfinite(reg.shift_x) ||
      !std::isfinite(reg.shift_y)) {
    throw InvalidArgument(Concat("dm.registration: magnification ", reg.magnification,
                                 " must be > 0 and shift, rotation finite"));
  }
  const double pupil_pitch = pitch / pupil_to_dm_ * reg.magnification;  // m on the pupil
  const double cos_r = std::cos(reg.rotation), sin_r = std::sin(reg.rotation);
  rotated_ = reg.rotation != 0.0;
  const double sx = reg.shift_x * pitch / pupil_to_dm_, sy = reg.shift_y * pitch / pupil_to_dm_;
  for (int r = 0; r < n_; ++r) {
    for (int c = 0; c < n_; ++c) {
      if (!DmActuatorActive(config_.mask, n_, r, c)) continue;
      indices_.emplace_back(r, c);
      const double u = (c - 0.5 * (n_ - 1)) * pupil_pitch, v = (r - 0.5 * (n_ - 1)) * pupil_pitch;
      positions_.emplace_back(cos_r * u - sin_r * v + sx, sin_r * u + cos_r * v + sy);
    }
  }
  const int k = num_actuators();
  dead_.assign(k, false);
  for (size_t i = 0; i < config_.dead_actuators.size(); ++i) {
    const int d = config_.dead_actuators[i];
    if (d < 0 || d >= k) {
      throw InvalidArgument(Concat("dm.dead_actuators[", i, "] = ", d, ": must be in [0, ", k,
                                   ") (the active actuators, row-major)"));
    }
    dead_[d] = true;
  }

  // An isotropic Gaussian is separable about any centre: g_k(x, y) =
  // gxk(k, x) gyk(k, y). Unrotated, the centres also form a tensor grid and
  // the n x N factors gx_, gy_ give the faster separable products.
  const double log_coupling = std::log(config_.coupling);
  auto gauss = [&](double coordinate, double centre) {
    const double u = (coordinate - centre) / pupil_pitch;
    return std::exp(log_coupling * u * u);
  };
  gxk_.resize(k, pupil_grid_.nx);
  gyk_.resize(k, pupil_grid_.ny);
  for (int p = 0; p < k; ++p) {
    for (int j = 0; j < pupil_grid_.nx; ++j) gxk_(p, j) = gauss(pupil_grid_.X(j), positions_[p].first);
    for (int i = 0; i < pupil_grid_.ny; ++i) gyk_(p, i) = gauss(pupil_grid_.Y(i), positions_[p].second);
  }
  if (!rotated_) {
    gx_.resize(n_, pupil_grid_.nx);
    gy_.resize(n_, pupil_grid_.ny);
    for (int a = 0; a < n_; ++a) {
      const double centre_x = (a - 0.5 * (n_ - 1)) * pupil_pitch + sx;
      const double centre_y = (a - 0.5 * (n_ - 1)) * pupil_pitch + sy;
      for (int j = 0; j < pupil_grid_.nx; ++j) gx_(a, j) = gauss(pupil_grid_.X(j), centre_x);
      for (int i = 0; i < pupil_grid_.ny; ++i) gy_(a, i) = gauss(pupil_grid_.Y(i), centre_y);
    }
  }

  const double radius = 0.5 * pupil_diameter_;
  pupil_mask_ = RealArray<double>::Zero(pupil_grid_.ny, pupil_grid_.nx);
  for (int i = 0; i < pupil_grid_.ny; ++i) {
    for (int j = 0; j < pupil_grid_.nx; ++j) {
      if (std::hypot(pupil_grid_.X(j), pupil_grid_.Y(i)) <= radius) pupil_mask_(i, j) = 1.0;
    }
  }
  num_pupil_samples_ = static_cast<int>(pupil_mask_.sum());
  if (num_pupil_samples_ < 1) {
    throw InvalidArgument(Concat("dm pupil_diameter = ", pupil_diameter_, " m on ",
                                 pupil_grid_.Describe(),
                                 ": the pupil disk must cover at least one sample"));
  }

  if (!rotated_) {
    // Gram matrix over the disk without forming A: with g_k(i, j) = gy(r, i) gx(c, j),
    //   sum_ij m(i, j) g_k g_l = sum_j [sum_i gy(r, i) gy(r', i) m(i, j)] gx(c, j) gx(c', j),
    // two dense products over n^2 pair rows instead of K^2 sums over the disk.
    const int n2 = n_ * n_;
    Eigen::MatrixXd py(n2, pupil_grid_.ny);
    Eigen::MatrixXd px(n2, pupil_grid_.nx);
    for (int a = 0; a < n_; ++a) {
      for (int b = 0; b < n_; ++b) {
        py.row(a * n_ + b) = gy_.row(a).cwiseProduct(gy_.row(b));
        px.row(a * n_ + b) = gx_.row(a).cwiseProduct(gx_.row(b));
      }
    }
    const Eigen::MatrixXd mask = pupil_mask_.matrix();
    const Eigen::MatrixXd pair_gram = (py * mask) * px.transpose();  // (r r') x (c c')
    normal_.resize(k, k);
    for (int p = 0; p < k; ++p) {
      const auto [r, c] = indices_[p];
      for (int q = 0; q < k; ++q) {
        const auto [r2, c2] = indices_[q];
        normal_(p, q) = pair_gram(r * n_ + r2, c * n_ + c2);
      }
    }
    normal_valid_ = true;
  }

  command_ = Eigen::VectorXd::Zero(k);
}

int DeformableMirror::SetCommand(const Eigen::VectorXd& command) {
  CheckCommand(command, num_actuators());
  const double stroke = config_.stroke;
  int clipped = 0;
  for (Eigen::Index i = 0; i < command.size(); ++i) {
    if (dead_[i]) {
      command_(i) = 0.0;
      continue;
    }
    const double v = command(i);
    if (std::abs(v) > stroke) ++clipped;
    command_(i) = std::clamp(v, -stroke, stroke);
  }
  surface_valid_ = false;
  return clipped;
}

RealArray<double> DeformableMirror::SurfaceOf(const Eigen::VectorXd& command) const {
  CheckCommand(command, num_actuators());
  if (rotated_) {
    const Eigen::MatrixXd surface = gyk_.transpose() * command.asDiagonal() * gxk_;
    return surface.array();
  }
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n_, n_);
  for (int p = 0; p < num_actuators(); ++p) c(indices_[p].first, indices_[p].second) = command(p);
  const Eigen::MatrixXd surface = gy_.transpose() * c * gx_;  // ny x nx
  return surface.array();
}

const RealArray<double>& DeformableMirror::Surface() const {
  if (!surface_valid_) {
    surface_ = SurfaceOf(command_);
    surface_valid_ = true;
  }
  return surface_;
}

double ReflectionFactor(double incidence_angle) { return 2.0 * std::cos(incidence_angle); }

RealArray<double> DeformableMirror::Wavefront() const {
  return ReflectionFactor(config_.incidence_angle) * Surface();
}

RealArray<double> DeformableMirror::PhaseOf(const Eigen::VectorXd& command, double wavelength) const {
  RequirePositive(wavelength, "dm phase wavelength (m)");
  return SurfaceOf(command) * (ReflectionFactor(config_.incidence_angle) * 2.0 * std::numbers::pi / wavelength);
}

RealArray<double> DeformableMirror::Phase(double wavelength) const {
  RequirePositive(wavelength, "dm phase wavelength (m)");
  return (2.0 * std::numbers::pi / wavelength) * Wavefront();
}

Field DeformableMirror::Forward(const Field& in) const {
  RequireSameGrid(in.grid, pupil_grid_, "dm Forward: field vs pupil grid");
  Field out = in;
  const RealArray<double> phase = Phase(in.wavelength);
  out.data *= phase.unaryExpr([](double p) { return std::polar(1.0, p); });
  return out;
}

const Eigen::MatrixXd& DeformableMirror::NormalMatrix() const {
  if (!normal_valid_) {
    // Rotated: no tensor grid, so form A (disk samples x K) once.
    const Eigen::MatrixXd a = InfluenceMatrix();
    normal_ = a.transpose() * a;
    normal_valid_ = true;
  }
  return normal_;
}

Eigen::MatrixXd DeformableMirror::InfluenceMatrix() const {
  Eigen::MatrixXd a(num_pupil_samples_, num_actuators());
  int row = 0;
  for (int i = 0; i < pupil_grid_.ny; ++i) {
    for (int j = 0; j < pupil_grid_.nx; ++j) {
      if (pupil_mask_(i, j) == 0.0) continue;
      for (int p = 0; p < num_actuators(); ++p) {
        a(row, p) = gyk_(p, i) * gxk_(p, j);
      }
      ++row;
    }
  }
  return a;
}

DeformableMirror::Fit DeformableMirror::FitWavefront(const RealArray<double>& target_wavefront,
                                                     const DmFitOptions& options) const {
  options.Validate();
  if (target_wavefront.rows() != pupil_grid_.ny || target_wavefront.cols() != pupil_grid_.nx) {
    throw InvalidArgument(Concat("dm fit target: ", target_wavefront.cols(), "x",
                                 target_wavefront.rows(), " samples: must match the pupil grid (",
                                 pupil_grid_.Describe(), ")"));
  }
  // Select, not multiply: a NaN outside the disk must not leak in through 0 * NaN.
  const RealArray<double> target = (pupil_mask_ > 0.0).select(target_wavefront, 0.0);
  if (!target.allFinite()) {
    throw InvalidArgument("dm fit target: non-finite value inside the pupil disk");
  }
  const int k = num_actuators();
  const double stroke = config_.stroke;
  // Fit the surface t / (2 cos theta): the same minimiser, in command units.
  const double reflect = ReflectionFactor(config_.incidence_angle);
  // A^T t: b_p = sum_ij gyk(p, i) t(i, j) gxk(p, j).
  const Eigen::VectorXd b =
      ((gyk_ * (target.matrix() / reflect)).array() * gxk_.array()).rowwise().sum();

  Eigen::MatrixXd h = NormalMatrix();
  const double lambda = options.regularization * h.diagonal().mean();
  h.diagonal().array() += lambda;

  // State per actuator: 0 free, +1 / -1 pinned at +-stroke, 2 dead (pinned at 0).
  std::vector<int> state(k, 0);
  for (int p = 0; p < k; ++p) {
    if (dead_[p]) state[p] = 2;
  }
  Eigen::VectorXd c = Eigen::VectorXd::Zero(k);
  const int max_iterations = options.max_iterations > 0 ? options.max_iterations : 4 * k + 10;
  // Gradients below this are rounding, not a reason to free a bound.
  const double gradient_tolerance = std::max(1e-10 * (b.cwiseAbs().maxCoeff() + lambda * stroke),
                                             std::numeric_limits<double>::min());

  Fit fit;
  while (fit.iterations < max_iterations) {
    ++fit.iterations;
    std::vector<int> free;
    for (int p = 0; p < k; ++p) {
      if (state[p] == 0) {
        free.push_back(p);
      } else {
        c(p) = state[p] == 2 ? 0.0 : state[p] * stroke;
      }
    }
    if (!free.empty()) {
      // rhs_F = b_F - H_FX c_X; pinned entries of c are already set, free ones zeroed.
      for (int p : free) c(p) = 0.0;
      const Eigen::VectorXd rhs = b - h * c;
      const Eigen::VectorXd x = SolveSubset(h, rhs, free);
      for (size_t a = 0; a < free.size(); ++a) c(free[a]) = x(a);
    }
    bool pinned_any = false;
    for (int p : free) {
      if (std::abs(c(p)) > stroke) {
        state[p] = c(p) > 0 ? 1 : -1;
        pinned_any = true;
      }
    }
    if (pinned_any) continue;
    // KKT at the bounds: the cost's gradient g = H c - b must push a pinned
    // actuator outward (g <= 0 at +stroke, g >= 0 at -stroke). Free the worst offender.
    const Eigen::VectorXd g = h * c - b;
    int worst = -1;
    double worst_violation = gradient_tolerance;
    for (int p = 0; p < k; ++p) {
      if (state[p] != 1 && state[p] != -1) continue;
      const double violation = state[p] * g(p);  // > 0: moving inward lowers the cost
      if (violation > worst_violation) {
        worst_violation = violation;
        worst = p;
      }
    }
    if (worst < 0) {
      fit.converged = true;
      break;
    }
    state[worst] = 0;
  }
  for (int p = 0; p < k; ++p) c(p) = std::clamp(c(p), -stroke, stroke);

  fit.command = c;
  fit.clipped = static_cast<int>(
      std::count_if(state.begin(), state.end(), [](int s) { return s == 1 || s == -1; }));
  const RealArray<double> fitted = reflect * SurfaceOf(c);
  const RealArray<double> residual = (pupil_mask_ > 0.0).select(fitted - target, 0.0);
  fit.residual_rms = std::sqrt(residual.square().sum() / num_pupil_samples_);
  fit.target_rms = std::sqrt(target.square().sum() / num_pupil_samples_);
  return fit;
}

RealArray<double> ZernikeWavefront(const std::vector<ZernikeTerm>& terms, const Grid& grid,
                                   double pupil_diameter, double wavelength) {
  grid.Validate("Zernike wavefront grid");
  RequirePositive(pupil_diameter, "Zernike wavefront pupil_diameter (m)");
  RequirePositive(wavelength, "Zernike wavefront wavelength (m)");
  const double radius = 0.5 * pupil_diameter;
  RealArray<double> inside = RealArray<double>::Zero(grid.ny, grid.nx);
  for (int i = 0; i < grid.ny; ++i) {
    for (int j = 0; j < grid.nx; ++j) {
      if (std::hypot(grid.X(j), grid.Y(i)) <= radius) inside(i, j) = 1.0;
    }
  }
  RealArray<double> wavefront = RealArray<double>::Zero(grid.ny, grid.nx);
  for (size_t t = 0; t < terms.size(); ++t) {
    const ZernikeTerm& term = terms[t];
    if (term.noll < 1) {
      throw InvalidArgument(Concat("shape[", t, "].noll = ", term.noll, ": must be >= 1"));
    }
    if (!std::isfinite(term.pv_waves)) {
      throw InvalidArgument(
          Concat("shape[", t, "].pv_waves = ", term.pv_waves, ": must be finite"));
    }
    if (term.pv_waves == 0.0) continue;
    if (term.noll == 1) {
      throw InvalidArgument(Concat("shape[", t, "].noll = 1 with pv_waves = ", term.pv_waves,
                                   ": piston has no peak-to-valley; drop the term"));
    }
    const RealArray<double> z = ZernikeOnGrid(term.noll, grid, radius);
    // Max and min over the disk only: zeros outside must not count as a valley.
    const double high = (inside > 0.0).select(z, -HUGE_VAL).maxCoeff();
    const double low = (inside > 0.0).select(z, HUGE_VAL).minCoeff();
    const double pv = high - low;
    if (!(pv > 0.0)) {
      throw InvalidArgument(Concat("shape[", t, "]: Z", term.noll, " has zero peak-to-valley on ",
                                   grid.Describe(), " over a ", pupil_diameter,
                                   " m disk: sample the disk more finely"));
    }
    wavefront += (term.pv_waves * wavelength / pv) * z;
  }
  return wavefront;
}

}  // namespace nlcs
