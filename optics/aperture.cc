#include "optics/aperture.h"

#include <cmath>

namespace nlcs {

RealArray<double> CircularAperture(const Grid& grid, double radius, double cx, double cy) {
  grid.Validate("aperture grid");
  RequirePositive(radius, "aperture radius (m)");
  RequireFinite(cx, "aperture centre x (m)");
  RequireFinite(cy, "aperture centre y (m)");
  constexpr int kSub = 16;
  // A pixel whose centre lies within half a diagonal of the edge may be cut by it.
  const double half_diagonal = 0.5 * std::hypot(grid.dx, grid.dy);
  RealArray<double> mask(grid.ny, grid.nx);
  for (int i = 0; i < grid.ny; ++i) {
    const double y = grid.Y(i) - cy;
    for (int j = 0; j < grid.nx; ++j) {
      const double x = grid.X(j) - cx;
      const double r = std::hypot(x, y);
      if (r <= radius - half_diagonal) {
        mask(i, j) = 1.0;
      } else if (r >= radius + half_diagonal) {
        mask(i, j) = 0.0;
      } else {
        int inside = 0;
        for (int si = 0; si < kSub; ++si) {
          const double ys = y + ((si + 0.5) / kSub - 0.5) * grid.dy;
          for (int sj = 0; sj < kSub; ++sj) {
            const double xs = x + ((sj + 0.5) / kSub - 0.5) * grid.dx;
            inside += xs * xs + ys * ys <= radius * radius;
          }
        }
        mask(i, j) = static_cast<double>(inside) / (kSub * kSub);
      }
    }
  }
  return mask;
}

RealArray<double> PupilMask(const RealArray<double>& amplitude) {
  return amplitude.unaryExpr([](double a) { return InsidePupil(a) ? 1.0 : 0.0; });
}

}  // namespace nlcs
