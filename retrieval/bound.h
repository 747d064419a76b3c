// The Cramer-Rao bound on the retrieved pupil phase's leading Zernike modes,
// from the Fisher information of the likelihood misfit's own forward model
// (retrieval/solver.h): plane i's cell k expects mu_k = c_i |u_k|^2
// electrons, u = ForwardToPlane(U) for the pupil field U = P exp(i phi) (P
// the pupil amplitude at unit power over the grid, phi in rad), and counts
// with the shifted-Poisson noise of variance mu_k + s_i (photon shot noise,
// then read, quantisation and dark noise: s_i = Plane::cell_variance plus
// the likelihood's floor, LikelihoodConstantsOf). For the parameters
// a_j (the coefficients of Noll's Z_j in rad RMS, phi = phi_0 + sum_j a_j Z_j,
// j = 2..J; piston moves no count) and the planes' fluxes c_i,
//   F_ab = sum_i sum_k w_k (d mu_k / d theta_a)(d mu_k / d theta_b) / (mu_k + s_i),
//   d mu_k / d a_j = 2 c_i Re(conj(u_k) du_jk),  du_j = ForwardToPlane(i Z_j U),
//   d mu_k / d c_i = |u_k|^2,
// w the plane's weight (the covered fraction of a cell, 0 where saturated:
// the likelihood's weight, which scales a cell's information by the part of
// it that is measured). Any unbiased estimator of the a_j has covariance
// >= C, the modes' block of F^-1: each plane's flux is a nuisance
// estimated alongside, as the likelihood does (its c_i is the plane's
// measured sum), which costs the modes nothing with Poisson noise alone and
// unit weights (sum_k |u_k|^2 = 1 whatever the phase) and a little with
// read noise. The bound is local: F is evaluated at the true phase phi_0.
//
// What the bound leaves out, so a measured residual above it is not
// automatically a sub-optimal estimator:
//  * the modes above J: the retrieval fits every pupil sample, and each
//    further parameter can only raise the bound on the first J (a J-mode
//    bound is optimistic for a pixel-wise retrieval), while the truth's own
//    power above J is no part of it either;
//  * the stretch: a cell's count is an interpolation of detector pixels, so
//    neighbouring cells' noise is correlated and a cell's variance is only
//    approximately mu + s; F treats the cells as independent;
//  * the estimator's bias (a maximum-likelihood estimate is biased at low
//    flux, and a biased estimator may beat the bound), and the gap between
//    the retrieval's forward model and the detector's optics (the simulator
//    reaches the detector by another route, DESIGN.md).
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "optics/grid.h"
#include "retrieval/stretch.h"

namespace nlcs {

struct ModalBound {
  std::vector<int> noll;            // the modes' Noll indices: 2 .. J
  // rad^-2: F over the modes (in `noll`'s order), the fluxes known.
  Eigen::MatrixXd fisher;
  // rad^2: the bound on the modes' covariance, the modes' block of the
  // inverse of F over the modes and the planes' fluxes.
  Eigen::MatrixXd covariance;
  std::vector<double> sigma_rad;    // sqrt(diag(covariance)): per mode, rad RMS
  // rad: the bound on the residual phase's RMS over the mask (samples with
  // mask > 0.5) as retrieval/metrics.h's ComparePhase measures it,
  // sqrt(trace(G C)) with G the modes' Gram matrix over those samples after
  // removing their mean (piston), or their least-squares piston, tip and tilt
  // (x, y). On an unobstructed disk G is near the identity (Noll's modes are
  // orthonormal there), and rms_rad near sqrt(trace(C)).
  double rms_rad = 0.0;
  double rms_rad_no_tilt = 0.0;
  std::vector<double> plane_electrons;  // c_i (e-), in the planes' order
};

// The bound for the planes' expected counts: each Plane's `electrons` holds
// the noiseless counts of the scene (c_i is their sum), `weight` and
// `cell_variance` what the sensor measured with; `phase` (rad, on `grid`) is
// the true pupil phase; the modes are Z_2 .. Z_num_modes over the disk of
// `radius` (m) about the grid origin (sampled as polynomials wherever the
// pupil is lit, so that a lit sample just outside `radius` moves with them).
// Throws InvalidArgument for num_modes < 2, arrays off the grid or not
// finite, a plane without light (as the likelihood does), a mask selecting
// fewer samples than modes, or a Fisher matrix the planes leave singular.
ModalBound ZernikeCramerRao(const Grid& grid, double wavelength, const std::vector<Plane>& planes,
                            const RealArray<double>& pupil_amplitude, const RealArray<double>& phase,
                            const RealArray<double>& mask, double radius, int num_modes);

}  // namespace nlcs
