#include "retrieval/metrics.h"

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <numbers>

#include "core/error.h"
#include "optics/zernike.h"

namespace nlcs {

PhaseResidual ComparePhase(const RealArray<double>& retrieved, const RealArray<double>& truth,
                           const RealArray<double>& mask, const Grid& grid) {
  if (retrieved.rows() != truth.rows() || retrieved.cols() != truth.cols() ||
      mask.rows() != truth.rows() || mask.cols() != truth.cols()) {
    throw InvalidArgument("ComparePhase: retrieved, truth and mask must have one shape");
  }
  // Circular mean of the difference: the piston, immune to 2 pi wraps.
  std::complex<double> sum = 0.0;
  for (Eigen::Index k = 0; k < truth.size(); ++k) {
    if (mask.data()[k] > 0.5) sum += std::polar(1.0, retrieved.data()[k] - truth.data()[k]);
  }
  if (std::abs(sum) == 0.0) throw InvalidArgument("ComparePhase: the mask selects nothing");
  const double piston = std::arg(sum);
  PhaseResidual out;
  out.residual = RealArray<double>::Zero(truth.rows(), truth.cols());
  Eigen::MatrixXd design(0, 3);
  std::vector<double> values;
  std::vector<std::array<double, 3>> rows;
  for (int i = 0; i < grid.ny; ++i) {
    for (int j = 0; j < grid.nx; ++j) {
      if (mask(i, j) <= 0.5) continue;
      const double d = std::remainder(retrieved(i, j) - truth(i, j) - piston, 2 * std::numbers::pi);
      out.residual(i, j) = d;
      values.push_back(d);
      rows.push_back({1.0, grid.X(j), grid.Y(i)});
    }
  }
  const Eigen::Index n = static_cast<Eigen::Index>(values.size());
  Eigen::VectorXd v = Eigen::Map<Eigen::VectorXd>(values.data(), n);
  const double mean = v.mean();
  out.residual = (mask > 0.5).select(out.residual - mean, 0.0);
  out.rms_rad = std::sqrt((v.array() - mean).square().mean());
  Eigen::MatrixXd a(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) a.row(k) << rows[k][0], rows[k][1], rows[k][2];
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(v);
  out.rms_rad_no_tilt = std::sqrt((v - a * c).array().square().mean());
  return out;
}

std::vector<double> ZernikeCoefficients(const RealArray<double>& phase, const RealArray<double>& mask,
                                        const Grid& grid, double radius, int num_modes) {
  RequirePositive(radius, "Zernike radius (m)");
  if (num_modes < 1) throw InvalidArgument(Concat("Zernike modes = ", num_modes, ": must be >= 1"));
  std::vector<std::pair<int, int>> samples;
  for (int i = 0; i < grid.ny; ++i)
    for (int j = 0; j < grid.nx; ++j)
      if (mask(i, j) > 0.5 && std::hypot(grid.X(j), grid.Y(i)) <= radius) samples.push_back({i, j});
  if (static_cast<int>(samples.size()) < num_modes) {
    throw InvalidArgument("Zernike fit: fewer samples in the disk than modes");
  }
  std::vector<ZernikeMode> terms;
  for (int m = 0; m < num_modes; ++m) terms.emplace_back(m + 1);
  Eigen::MatrixXd a(samples.size(), num_modes);
  Eigen::VectorXd b(samples.size());
  for (size_t s = 0; s < samples.size(); ++s) {
    const auto [i, j] = samples[s];
    const double x = grid.X(j) / radius, y = grid.Y(i) / radius;
    const double rho = std::hypot(x, y), theta = std::atan2(y, x);
    for (int m = 0; m < num_modes; ++m) a(s, m) = terms[static_cast<size_t>(m)](rho, theta);
    b(s) = phase(i, j);
  }
  // Zernike modes on a sampled disk are well conditioned (full rank), so
  // Householder QR without pivoting: the same least-squares solution as the
  // pivoting QR to round-off, blocked, ~3x faster for 36 modes x 12k samples.
  const Eigen::VectorXd c = a.householderQr().solve(b);
  return std::vector<double>(c.data(), c.data() + c.size());
}

}  // namespace nlcs
