#include "optics/grid.h"

#include <cmath>

#include "core/error.h"

namespace nlcs {

Grid Grid::Square(int n, double pitch) { return Make(n, n, pitch, pitch); }

Grid Grid::Make(int nx, int ny, double dx, double dy, std::string_view what) {
  Grid grid{nx, ny, dx, dy};
  grid.Validate(what);
  return grid;
}

void Grid::Validate(std::string_view what) const {
  // 65536 per side already means 64 GiB of complex doubles: larger is a typo.
  constexpr int kMaxSide = 65536;
  if (nx < 1 || ny < 1 || nx > kMaxSide || ny > kMaxSide) {
    throw InvalidArgument(Concat(what, ": size ", nx, "x", ny, ": each side must be 1..",
                                 kMaxSide, " samples"));
  }
  if (!std::isfinite(dx) || dx <= 0.0) {
    throw InvalidArgument(Concat(what, ": pitch dx = ", dx, " m: must be finite and > 0"));
  }
  if (!std::isfinite(dy) || dy <= 0.0) {
    throw InvalidArgument(Concat(what, ": pitch dy = ", dy, " m: must be finite and > 0"));
  }
}

bool Grid::SameAs(const Grid& other) const {
  auto close = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(a, b); };
  return nx == other.nx && ny == other.ny && close(dx, other.dx) && close(dy, other.dy);
}

std::string Grid::Describe() const {
  if (dx == dy) return Concat(nx, "x", ny, " at ", dx * 1e6, " um");
  return Concat(nx, "x", ny, " at ", dx * 1e6, " x ", dy * 1e6, " um");
}

void RequireSameGrid(const Grid& a, const Grid& b, std::string_view what) {
  if (!a.SameAs(b)) {
    throw InvalidArgument(
        Concat(what, ": grids differ (", a.Describe(), " vs ", b.Describe(), ")"));
  }
}

void RequirePositive(double value, std::string_view name) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw InvalidArgument(Concat(name, " = ", value, ": must be finite and > 0"));
  }
}

void RequireFinite(double value, std::string_view name) {
  if (!std::isfinite(value)) throw InvalidArgument(Concat(name, " = ", value, ": must be finite"));
}

}  // namespace nlcs
