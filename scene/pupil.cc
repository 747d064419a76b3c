#include "scene/pupil.h"

#include <cmath>

#include "optics/aperture.h"
#include "core/error.h"

namespace nlcs {

RealArray<double> TelescopePupil(const TelescopeConfig& telescope, double beam_diameter,
                                 const Grid& grid) {
  RequirePositive(telescope.diameter, "telescope.diameter (m)");
  const double radius = 0.5 * beam_diameter;
  RealArray<double> pupil = CircularAperture(grid, radius);
  if (telescope.central_obstruction > 0.0) {
    pupil -= CircularAperture(grid, radius * telescope.central_obstruction);
  }
  if (telescope.num_spiders > 0 && telescope.spider_width > 0.0) {
    // Vanes from the centre outwards, width scaled into the relay frame;
    // 8x8 sub-samples decide each sample's open fraction near a vane.
    const double half_width = 0.5 * telescope.spider_width * beam_diameter / telescope.diameter;
    constexpr int kSub = 8;
    for (int i = 0; i < grid.ny; ++i) {
      for (int j = 0; j < grid.nx; ++j) {
        if (pupil(i, j) == 0.0) continue;
        int blocked = 0;
        for (int si = 0; si < kSub; ++si) {
          const double y = grid.Y(i) + ((si + 0.5) / kSub - 0.5) * grid.dy;
          for (int sj = 0; sj < kSub; ++sj) {
            const double x = grid.X(j) + ((sj + 0.5) / kSub - 0.5) * grid.dx;
            for (int k = 0; k < telescope.num_spiders; ++k) {
              const double angle = telescope.spider_angle + 2.0 * M_PI * k / telescope.num_spiders;
              const double along = x * std::cos(angle) + y * std::sin(angle);
              const double across = -x * std::sin(angle) + y * std::cos(angle);
              if (along >= 0.0 && std::abs(across) <= half_width) {
                ++blocked;
                break;
              }
            }
          }
        }
        pupil(i, j) *= 1.0 - static_cast<double>(blocked) / (kSub * kSub);
      }
    }
  }
  return pupil.max(0.0);
}

}  // namespace nlcs
