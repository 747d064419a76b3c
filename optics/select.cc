#include "optics/select.h"

#include <cmath>

#include "core/error.h"

namespace nlcs {

const char* PropagatorKindName(PropagatorKind kind) {
  switch (kind) {
    case PropagatorKind::kAngularSpectrum: return "angular-spectrum";
    case PropagatorKind::kBandLimitedAngularSpectrum: return "band-limited-angular-spectrum";
    case PropagatorKind::kFresnelTransferFunction: return "fresnel-tf";
    case PropagatorKind::kFresnelSingleFft: return "fresnel-single-fft";
  }
  return "?";
}

PropagatorChoice ChoosePropagator(const Grid& grid, double wavelength, double z,
                                  SelectionGoal goal) {
  grid.Validate("propagator selection grid");
  RequirePositive(wavelength, "wavelength (m)");
  RequireFinite(z, "propagation distance z (m)");
  if (z == 0.0) throw InvalidArgument("propagation distance z = 0 m: nothing to propagate");
  const double zc_x = grid.nx * grid.dx * grid.dx / wavelength;
  const double zc_y = grid.ny * grid.dy * grid.dy / wavelength;
  const double zc = std::min(zc_x, zc_y);
  const double abs_z = std::abs(z);
  const double pitch = std::min(grid.dx, grid.dy);

  PropagatorChoice choice{PropagatorKind::kAngularSpectrum, "", zc};
  if (pitch < wavelength) {
    // Frequencies near 1/lambda are on the grid: the paraxial kernels fail there.
    choice.kind = PropagatorKind::kBandLimitedAngularSpectrum;
    choice.reason = Concat("pitch ", pitch, " m < wavelength ", wavelength,
                           " m: non-paraxial frequencies on the grid need the exact angular "
                           "spectrum (2x padded, band-limited)");
  } else if (abs_z <= zc) {
    // Padding makes the convolution linear, so light leaving one side of the
    // grid does not re-enter at the other; the band limit cuts nothing here.
    choice.kind = PropagatorKind::kBandLimitedAngularSpectrum;
    choice.reason = Concat("|z| = ", abs_z, " m <= z_c = N dx^2/lambda = ", zc,
                           " m: the transfer function is sampled without aliasing; the angular "
                           "spectrum is exact, 2x padding stops periodic wrap-around");
  } else if (!goal.keep_grid) {
    choice.kind = PropagatorKind::kFresnelSingleFft;
    choice.reason = Concat("|z| = ", abs_z, " m > z_c = N dx^2/lambda = ", zc,
                           " m: the impulse-response kernel is well sampled; output pitch "
                           "becomes lambda |z| / (N dx) = ", wavelength * abs_z / (grid.nx * grid.dx),
                           " m");
  } else {
    choice.kind = PropagatorKind::kBandLimitedAngularSpectrum;
    choice.reason = Concat("|z| = ", abs_z, " m > z_c = N dx^2/lambda = ", zc,
                           " m and the grid must be kept: band-limited angular spectrum with 2x "
                           "padding drops the aliased frequencies (Matsushima & Shimobaba 2009)");
  }
  return choice;
}

template <typename T>
std::unique_ptr<Propagator<T>> MakePropagator(const PropagatorChoice& choice, const Grid& grid,
                                              double wavelength, double z) {
  switch (choice.kind) {
    case PropagatorKind::kAngularSpectrum:
      return std::make_unique<AngularSpectrum<T>>(
          grid, wavelength, z, AngularSpectrumOptions{.band_limit = false, .pad_factor = 1});
    case PropagatorKind::kBandLimitedAngularSpectrum:
      return std::make_unique<AngularSpectrum<T>>(
          grid, wavelength, z, AngularSpectrumOptions{.band_limit = true, .pad_factor = 2});
    case PropagatorKind::kFresnelTransferFunction:
      return std::make_unique<FresnelTransferFunction<T>>(grid, wavelength, z);
    case PropagatorKind::kFresnelSingleFft:
      return std::make_unique<FresnelSingleFft<T>>(grid, wavelength, z);
  }
  NLCS_CHECK(false, "unknown propagator kind ", static_cast<int>(choice.kind));
  return nullptr;
}

template std::unique_ptr<Propagator<float>> MakePropagator<float>(const PropagatorChoice&,
                                                                  const Grid&, double, double);
template std::unique_ptr<Propagator<double>> MakePropagator<double>(const PropagatorChoice&,
                                                                    const Grid&, double, double);

}  // namespace nlcs
