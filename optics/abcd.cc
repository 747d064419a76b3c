#include "optics/abcd.h"

#include <cmath>
#include <numbers>

#include "core/error.h"
#include "optics/grid.h"

namespace nlcs {

Abcd Abcd::Inverse() const {
  const double det = Determinant();
  if (!std::isfinite(det) || det == 0.0) {
    throw InvalidArgument(Concat("ABCD matrix [", a, " ", b, "; ", c, " ", d,
                                 "] is singular (det = ", det, "): it has no inverse"));
  }
  return {d / det, -b / det, -c / det, a / det};
}

bool Abcd::AllFinite() const {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(d);
}

Abcd FreeSpace(double length, double index) {
  RequireFinite(length, "free-space length (m)");
  RequirePositive(index, "refractive index");
  return {1.0, length / index, 0.0, 1.0};
}

Abcd ThinLens(double focal_length) {
  RequireFinite(focal_length, "focal length (m)");
  if (focal_length == 0.0) throw InvalidArgument("focal length = 0 m: must be non-zero");
  return {1.0, 0.0, -1.0 / focal_length, 1.0};
}

Abcd SphericalMirror(double radius_of_curvature) {
  RequireFinite(radius_of_curvature, "mirror radius of curvature (m)");
  if (radius_of_curvature == 0.0) {
    throw InvalidArgument("mirror radius of curvature = 0 m: must be non-zero (use a flat mirror: "
                          "no element)");
  }
  return {1.0, 0.0, -2.0 / radius_of_curvature, 1.0};
}

Abcd GlassPlate(double thickness, double index) {
  if (!std::isfinite(thickness) || thickness < 0.0) {
    throw InvalidArgument(Concat("glass thickness = ", thickness, " m: must be finite and >= 0"));
  }
  RequirePositive(index, "glass refractive index");
  return FreeSpace(thickness, index);
}

Abcd CurvedInterface(double radius, double n1, double n2) {
  RequireFinite(radius, "interface radius (m)");
  RequirePositive(n1, "index before the interface");
  RequirePositive(n2, "index after the interface");
  if (radius == 0.0) throw InvalidArgument("interface radius = 0 m: must be non-zero");
  return {1.0, 0.0, (n1 - n2) / (radius * n2), n1 / n2};
}

Abcd ThickLens(double radius1, double radius2, double thickness, double index,
               double outside_index) {
  if (!std::isfinite(thickness) || thickness < 0.0) {
    throw InvalidArgument(Concat("lens thickness = ", thickness, " m: must be finite and >= 0"));
  }
  // Inside the glass the ray angle is the real one, so the gap is t (not t/n).
  const Abcd entry = CurvedInterface(radius1, outside_index, index);
  const Abcd exit = CurvedInterface(radius2, index, outside_index);
  return exit * FreeSpace(thickness) * entry;
}

OpticalSystem& OpticalSystem::Then(OpticalElement element) {
  if (!element.matrix.AllFinite()) {
    throw InvalidArgument(Concat("optical element '", element.name, "' has a non-finite matrix"));
  }
  elements_.push_back(std::move(element));
  return *this;
}

OpticalSystem& OpticalSystem::ThenFreeSpace(double length, double index) {
  return Then({index == 1.0 ? "air" : "medium", FreeSpace(length, index), length});
}
OpticalSystem& OpticalSystem::ThenThinLens(double focal_length) {
  return Then({"thin lens", ThinLens(focal_length), 0.0});
}
OpticalSystem& OpticalSystem::ThenGlass(double thickness, double index) {
  return Then({"glass", GlassPlate(thickness, index), thickness});
}

Abcd OpticalSystem::Matrix() const {
  Abcd m;
  for (const OpticalElement& e : elements_) m = e.matrix * m;
  return m;
}

double OpticalSystem::PhysicalLength() const {
  double sum = 0.0;
  for (const OpticalElement& e : elements_) sum += e.physical_length;
  return sum;
}

const char* RegimeName(Regime regime) {
  switch (regime) {
    case Regime::kBeforeFocus: return "before-focus";
    case Regime::kAtFocus: return "at-focus";
    case Regime::kBeyondFocus: return "beyond-focus";
  }
  return "?";
}

ChannelOptics AnalyseChannel(const Abcd& m, double physical_length, double wavelength,
                             double pupil_radius) {
  if (!m.AllFinite()) {
    throw InvalidArgument(Concat("channel matrix [", m.a, " ", m.b, "; ", m.c, " ", m.d,
                                 "] has a non-finite entry"));
  }
  RequirePositive(wavelength, "wavelength (m)");
  RequirePositive(pupil_radius, "pupil radius (m)");
  RequireFinite(physical_length, "channel physical length (m)");
  if (std::abs(m.Determinant() - 1.0) > 1e-9) {
    throw InvalidArgument(Concat("channel matrix determinant = ", m.Determinant(),
                                 ": must be 1 (a channel starts and ends in air)"));
  }
  if (m.b == 0.0) {
    throw InvalidArgument(Concat("channel matrix has B = 0: the detector is conjugate to the "
                                 "pupil (an image), so there is no diffraction distance"));
  }
  ChannelOptics ch;
  ch.matrix = m;
  ch.physical_length = physical_length;
  ch.fraunhofer_distance = m.b;
  ch.beam_diameter = 2.0 * pupil_radius * std::abs(m.a);
  if (std::abs(m.a) < kFocusTolerance) {
    ch.regime = Regime::kAtFocus;
    return ch;  // z_eff, S and the sampling limit are undefined; N_F -> 0
  }
  ch.regime = m.a > 0.0 ? Regime::kBeforeFocus : Regime::kBeyondFocus;
  ch.z_eff = m.b / m.a;
  ch.scale = 1.0 / m.a;
  const double abs_z_eff = std::abs(*ch.z_eff);
  ch.fresnel_number = pupil_radius * pupil_radius / (wavelength * abs_z_eff);
  ch.sampling_limit = wavelength * abs_z_eff / (2.0 * pupil_radius);
  return ch;
}

std::complex<double> PropagateQ(const Abcd& m, std::complex<double> q) {
  const std::complex<double> denominator = m.c * q + m.d;
  if (std::abs(denominator) == 0.0) throw InvalidArgument("PropagateQ: C q + D = 0");
  return (m.a * q + m.b) / denominator;
}

std::complex<double> QFromWaist(double waist_radius, double wavelength,
                                double distance_from_waist) {
  RequirePositive(waist_radius, "waist radius (m)");
  RequirePositive(wavelength, "wavelength (m)");
  RequireFinite(distance_from_waist, "distance from waist (m)");
  const double rayleigh = std::numbers::pi * waist_radius * waist_radius / wavelength;
  return {distance_from_waist, rayleigh};
}

GaussianWaist WaistFromQ(std::complex<double> q, double wavelength) {
  RequirePositive(q.imag(), "Im q (Rayleigh range, m)");
  return {std::sqrt(wavelength * q.imag() / std::numbers::pi), -q.real()};
}

double BeamRadius(std::complex<double> q, double wavelength) {
  // 1/q = 1/R - i lambda / (pi w^2)
  const double inv_imag = -(1.0 / q).imag();
  RequirePositive(inv_imag, "-Im(1/q)");
  return std::sqrt(wavelength / (std::numbers::pi * inv_imag));
}

}  // namespace nlcs
