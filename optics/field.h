// Complex optical fields and real images that carry their sampling.
//
// A field never travels without its grid, wavelength and plane (STYLE.md
// habit 3). `z` is the position of the plane along the optical path in metres
// (informational: propagators set it, nothing depends on its origin).
// Power is the discrete integral sum |u|^2 dx dy, in W if u is in sqrt(W)/m.
#pragma once

#include <cmath>
#include <string_view>

#include "core/error.h"
#include "optics/grid.h"

namespace nlcs {

template <typename T>
struct BasicField {
  Grid grid;
  double wavelength = 0.0;  // m
  double z = 0.0;           // m, plane position along the path
  ComplexArray<T> data;     // ny rows x nx columns

  BasicField() = default;
  // Zero field on `grid`. Throws InvalidArgument on a bad grid or wavelength.
  BasicField(const Grid& grid_in, double wavelength_in, double z_in = 0.0)
      : grid(grid_in), wavelength(wavelength_in), z(z_in) {
    grid.Validate("field grid");
    RequirePositive(wavelength, "wavelength (m)");
    data = ComplexArray<T>::Zero(grid.ny, grid.nx);
  }

  double Power() const { return static_cast<double>(data.abs2().sum()) * grid.CellArea(); }
  bool AllFinite() const { return data.allFinite(); }
};

template <typename T>
struct BasicImage {
  Grid grid;
  double z = 0.0;     // m, plane position along the path
  RealArray<T> data;  // ny rows x nx columns

  BasicImage() = default;
  explicit BasicImage(const Grid& grid_in, double z_in = 0.0) : grid(grid_in), z(z_in) {
    grid.Validate("image grid");
    data = RealArray<T>::Zero(grid.ny, grid.nx);
  }
  double Sum() const { return static_cast<double>(data.sum()); }
};

using Field = BasicField<double>;
using FieldF = BasicField<float>;
using Image = BasicImage<double>;

// |u|^2 on the field's grid.
template <typename T>
BasicImage<T> Intensity(const BasicField<T>& field) {
  BasicImage<T> image(field.grid, field.z);
  image.data = field.data.abs2();
  return image;
}

// Converts precision (e.g. a double field to float for a fast path).
template <typename To, typename From>
BasicField<To> CastField(const BasicField<From>& in) {
  BasicField<To> out;
  out.grid = in.grid;
  out.wavelength = in.wavelength;
  out.z = in.z;
  out.data = in.data.template cast<std::complex<To>>();
  return out;
}

// Embeds (zero-pads) or crops the field about the grid centre onto nx x ny
// samples at the same pitch; the sample at the origin stays at the origin.
template <typename T>
BasicField<T> Resize(const BasicField<T>& in, int nx, int ny) {
  Grid grid = Grid::Make(nx, ny, in.grid.dx, in.grid.dy, "resized field grid");
  BasicField<T> out(grid, in.wavelength, in.z);
  // Offset of the input's origin relative to the output's, in samples.
  const int off_x = nx / 2 - in.grid.nx / 2;
  const int off_y = ny / 2 - in.grid.ny / 2;
  for (int i = 0; i < ny; ++i) {
    const int si = i - off_y;
    if (si < 0 || si >= in.grid.ny) continue;
    for (int j = 0; j < nx; ++j) {
      const int sj = j - off_x;
      if (sj >= 0 && sj < in.grid.nx) out.data(i, j) = in.data(si, sj);
    }
  }
  return out;
}

}  // namespace nlcs
