#include "optics/zernike.h"

#include <cmath>

#include "core/error.h"

namespace nlcs {

RadialAzimuthal NollToNm(int j) {
  if (j < 1) throw InvalidArgument(Concat("Noll index j = ", j, ": must be >= 1"));
  int n = 0;
  while ((n + 1) * (n + 2) / 2 < j) ++n;
  // Within radial order n, Noll lists |m| in increasing order, two j per m != 0.
  const int first = n * (n + 1) / 2 + 1;  // first j of this order
  const int offset = j - first;           // 0 .. n
  int m = 0;
  if (n % 2 == 0) {
    m = 2 * ((offset + 1) / 2);
  } else {
    m = 2 * (offset / 2) + 1;
  }
  return {n, m};
}

ZernikeMode::ZernikeMode(int j) : j_(j), nm_(NollToNm(j)) {
  const int n = nm_.n, m = nm_.m;
  for (int s = 0; s <= (n - m) / 2; ++s) {
    const double num = std::tgamma(n - s + 1.0);
    const double den = std::tgamma(s + 1.0) * std::tgamma((n + m) / 2.0 - s + 1.0) *
                       std::tgamma((n - m) / 2.0 - s + 1.0);
    coefficients_.push_back(((s % 2) ? -1.0 : 1.0) * num / den);
  }
}

double ZernikeMode::operator()(double rho, double theta) const {
  const int n = nm_.n, m = nm_.m;
  double radial = 0.0;
  for (int s = 0; s <= (n - m) / 2; ++s) radial += coefficients_[static_cast<size_t>(s)] * std::pow(rho, n - 2 * s);
  if (m == 0) return std::sqrt(n + 1.0) * radial;
  const double norm = std::sqrt(2.0 * (n + 1.0));
  return norm * radial * ((j_ % 2 == 0) ? std::cos(m * theta) : std::sin(m * theta));
}

double Zernike(int j, double rho, double theta) { return ZernikeMode(j)(rho, theta); }

RealArray<double> ZernikeOnGrid(int j, const Grid& grid, double radius) {
  grid.Validate("Zernike grid");
  RequirePositive(radius, "Zernike disk radius (m)");
  const ZernikeMode term(j);
  RealArray<double> out = RealArray<double>::Zero(grid.ny, grid.nx);
  for (int i = 0; i < grid.ny; ++i) {
    for (int k = 0; k < grid.nx; ++k) {
      const double x = grid.X(k) / radius;
      const double y = grid.Y(i) / radius;
      const double rho = std::hypot(x, y);
      if (rho <= 1.0) out(i, k) = term(rho, std::atan2(y, x));
    }
  }
  return out;
}

}  // namespace nlcs
