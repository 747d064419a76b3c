// Zernike polynomials in Noll's ordering and normalisation (Noll 1976):
// j = 1 piston, 2 tilt x, 3 tilt y, 4 defocus, 5-6 astigmatism, 7-8 coma
// (7: y, 8: x), 9-10 trefoil, 11 spherical. Each has unit RMS over the unit
// disk. Even j carries cos(m theta), odd j sin(m theta) (m != 0).
#pragma once

#include <vector>

#include "optics/grid.h"

namespace nlcs {

struct RadialAzimuthal {
  int n = 0;
  int m = 0;  // >= 0; the cos/sin choice follows from the parity of j
};

// Noll index (>= 1) to (n, m). Throws InvalidArgument for j < 1.
RadialAzimuthal NollToNm(int j);

// Z_j at polar coordinates (rho in [0, 1], theta in rad). rho > 1 gives the
// polynomial's value (no masking).
double Zernike(int j, double rho, double theta);

// Z_j with its radial coefficients worked out once, for sampling many
// points (Zernike() per point spent most of a Zernike fit in tgamma); the
// same arithmetic as Zernike(), so the same bits.
class ZernikeMode {
 public:
  explicit ZernikeMode(int j);  // throws InvalidArgument for j < 1
  double operator()(double rho, double theta) const;

 private:
  int j_ = 1;
  RadialAzimuthal nm_;
  std::vector<double> coefficients_;  // of rho^(n - 2s), s = 0 .. (n - m) / 2
};

// Z_j sampled at each grid point for a disk of `radius` (m) centred on the
// origin; zero outside the disk.
RealArray<double> ZernikeOnGrid(int j, const Grid& grid, double radius);

}  // namespace nlcs
