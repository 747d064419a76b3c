#include "retrieval/bound.h"

#include <cmath>
#include <complex>

#include "core/error.h"
#include "optics/fft.h"
#include "optics/zernike.h"
#include "retrieval/solver.h"

namespace nlcs {
namespace {

void RequireOnGrid(const RealArray<double>& a, const Grid& grid, const char* what) {
  if (a.rows() != grid.ny || a.cols() != grid.nx || !a.allFinite()) {
    throw InvalidArgument(Concat("Cramer-Rao bound: the ", what, " must be finite and on the ", grid.ny, " x ",
                                 grid.nx, " retrieval grid (it is ", a.rows(), " x ", a.cols(), ")"));
  }
}

// rad^2: trace(G C) for the mode samples z (one row per sample, one column
// per mode) with their projection onto the columns of `removed` taken out.
double ResidualVariance(const Eigen::MatrixXd& z, const Eigen::MatrixXd& removed, const Eigen::MatrixXd& c) {
  const Eigen::MatrixXd r = z - removed * removed.householderQr().solve(z);
  const Eigen::MatrixXd gram = r.transpose() * r / static_cast<double>(z.rows());
  return (gram * c).trace();
}

}  // namespace

ModalBound ZernikeCramerRao(const Grid& grid, double wavelength, const std::vector<Plane>& planes,
                            const RealArray<double>& pupil_amplitude, const RealArray<double>& phase,
                            const RealArray<double>& mask, double radius, int num_modes) {
  if (num_modes < 2) {
    throw InvalidArgument(Concat("Cramer-Rao bound over Noll modes 2..", num_modes,
                                 ": give at least 2 (piston, mode 1, moves no count and is left out)"));
  }
  RequirePositive(radius, "Cramer-Rao bound: Zernike radius (m)");
  grid.Validate("Cramer-Rao bound grid");
  RequireOnGrid(pupil_amplitude, grid, "pupil amplitude");
  RequireOnGrid(phase, grid, "phase");
  RequireOnGrid(mask, grid, "mask");
  const Eigen::Index cells = Eigen::Index(grid.ny) * grid.nx;
  // The samples the residual's RMS is taken over (ComparePhase's).
  std::vector<Eigen::Index> samples;
  for (Eigen::Index k = 0; k < cells; ++k) {
    if (mask.data()[k] > 0.5) samples.push_back(k);
  }
  if (static_cast<int>(samples.size()) <= num_modes) {
    throw InvalidArgument(Concat("Cramer-Rao bound: the mask holds ", samples.size(), " samples for ", num_modes,
                                 " modes; it must hold more"));
  }
  // The retrieval's own forward model; the likelihood misfit checks each
  // plane's counts and variance as it would for a retrieval.
  RetrievalOptions options;
  options.misfit = "likelihood";
  options.fft_rigor = FftRigor::kEstimate;  // a few transforms per mode: no time to plan
  const MultiPlaneRetrieval<double> model(grid, wavelength, planes, pupil_amplitude, options);

  const int num_params = num_modes - 1;
  const int num_planes = static_cast<int>(planes.size());
  // Z_j at every lit or masked sample, as polynomials (zero elsewhere).
  std::vector<RealArray<double>> modes;
  for (int j = 2; j <= num_modes; ++j) {
    const ZernikeMode mode(j);
    RealArray<double> z = RealArray<double>::Zero(grid.ny, grid.nx);
    for (int y = 0; y < grid.ny; ++y) {
      for (int x = 0; x < grid.nx; ++x) {
        if (pupil_amplitude(y, x) == 0.0 && mask(y, x) <= 0.5) continue;
        const double px = grid.X(x) / radius, py = grid.Y(y) / radius;
        z(y, x) = mode(std::hypot(px, py), std::atan2(py, px));
      }
    }
    modes.push_back(std::move(z));
  }
  const double power = pupil_amplitude.square().sum();
  if (!(power > 0.0)) throw InvalidArgument("Cramer-Rao bound: the pupil amplitude is all zero");
  ComplexArray<double> pupil(grid.ny, grid.nx);
  for (Eigen::Index k = 0; k < cells; ++k) {
    pupil.data()[k] = std::polar(pupil_amplitude.data()[k] / std::sqrt(power), phase.data()[k]);
  }

  // Parameters: the modes, then one flux per plane.
  ModalBound out;
  Eigen::MatrixXd fisher = Eigen::MatrixXd::Zero(num_params + num_planes, num_params + num_planes);
  Eigen::MatrixXd d(cells, num_params + 1);  // one plane's d mu / d a_j, then d mu / d c_i, times sqrt(w / var)
  const std::complex<double> i_unit(0.0, 1.0);
  for (int i = 0; i < num_planes; ++i) {
    const LikelihoodConstants k = LikelihoodConstantsOf(planes[i], grid.ny, grid.nx);
    out.plane_electrons.push_back(k.counts);
    const ComplexArray<double> u = model.ForwardToPlane(pupil, i);
    const RealArray<double> intensity = u.abs2();
    const RealArray<double> root = (planes[i].weight.max(0.0) / (k.counts * intensity + k.shift)).sqrt();
    for (int j = 0; j < num_params; ++j) {
      const ComplexArray<double> du = model.ForwardToPlane(i_unit * modes[j].cast<std::complex<double>>() * pupil, i);
      const RealArray<double> dmu = 2.0 * k.counts * (u.conjugate() * du).real();
      d.col(j) = Eigen::Map<const Eigen::VectorXd>((dmu * root).eval().data(), cells);
    }
    d.col(num_params) = Eigen::Map<const Eigen::VectorXd>((intensity * root).eval().data(), cells);
    const Eigen::MatrixXd block = d.transpose() * d;
    fisher.topLeftCorner(num_params, num_params) += block.topLeftCorner(num_params, num_params);
    fisher.block(0, num_params + i, num_params, 1) = block.topRightCorner(num_params, 1);
    fisher.block(num_params + i, 0, 1, num_params) = block.bottomLeftCorner(1, num_params);
    fisher(num_params + i, num_params + i) = block(num_params, num_params);
  }
  out.fisher = fisher.topLeftCorner(num_params, num_params);

  // Inverted at unit diagonal: a flux's information (per e-^2) and a mode's
  // (per rad^2) differ by many decades.
  const Eigen::VectorXd diagonal = fisher.diagonal();
  if (!(diagonal.minCoeff() > 0.0) || !diagonal.allFinite()) {
    throw InvalidArgument(Concat("Cramer-Rao bound: a mode or a plane's flux leaves every count unchanged (no ",
                                 "information); check the planes' weights and the Zernike radius ", radius, " m"));
  }
  const Eigen::VectorXd scale = diagonal.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd normalised = scale.asDiagonal() * fisher * scale.asDiagonal();
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(normalised);
  // 1e-12: the Fisher matrix is summed in double from ~1e5 cells; below this
  // reciprocal condition its inverse is round-off, not information.
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(ldlt.rcond() > 1e-12)) {
    throw InvalidArgument(Concat("Cramer-Rao bound: the Fisher information of Noll modes 2..", num_modes,
                                 " is singular (reciprocal condition ", ldlt.rcond(), "): the planes do not ",
                                 "determine them all; use fewer modes"));
  }
  const Eigen::MatrixXd inverse =
      scale.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(fisher.rows(), fisher.cols())) * scale.asDiagonal();
  out.covariance = inverse.topLeftCorner(num_params, num_params);
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose()).eval();
  for (int j = 0; j < num_params; ++j) {
    out.noll.push_back(j + 2);
    out.sigma_rad.push_back(std::sqrt(out.covariance(j, j)));
  }

  // The residual's RMS over the mask, as ComparePhase measures it.
  const Eigen::Index n = static_cast<Eigen::Index>(samples.size());
  Eigen::MatrixXd z(n, num_params), removed(n, 3);
  for (Eigen::Index s = 0; s < n; ++s) {
    const Eigen::Index k = samples[s];
    for (int j = 0; j < num_params; ++j) z(s, j) = modes[j].data()[k];
    removed.row(s) << 1.0, grid.X(static_cast<int>(k % grid.nx)), grid.Y(static_cast<int>(k / grid.nx));
  }
  out.rms_rad = std::sqrt(ResidualVariance(z, removed.leftCols(1), out.covariance));
  out.rms_rad_no_tilt = std::sqrt(ResidualVariance(z, removed, out.covariance));
  return out;
}

}  // namespace nlcs
