#include <doctest/doctest.h>

#include <numbers>

#include "optics/abcd.h"
#include "core/error.h"

using namespace nlcs;

namespace {
ChannelOptics LensGap(double f, double z) {
  OpticalSystem s;
  s.ThenThinLens(f).ThenFreeSpace(z);
  return AnalyseChannel(s.Matrix(), s.PhysicalLength(), 633e-9, 1e-3);
}
}  // namespace

TEST_CASE("paper's simulation channels: f = 300 mm, z = 100..220 mm") {
  const double z[] = {0.100, 0.140, 0.180, 0.220};
  const double z_eff[] = {0.150, 0.2625, 0.450, 0.825};
  const double scale[] = {1.5, 1.875, 2.5, 3.75};
  for (int i = 0; i < 4; ++i) {
    const ChannelOptics ch = LensGap(0.3, z[i]);
    CHECK(ch.regime == Regime::kBeforeFocus);
    REQUIRE(ch.z_eff.has_value());
    CHECK(*ch.z_eff == doctest::Approx(z_eff[i]).epsilon(1e-12));
    CHECK(*ch.scale == doctest::Approx(scale[i]).epsilon(1e-12));
    CHECK(ch.matrix.a == doctest::Approx(1.0 - z[i] / 0.3));
    CHECK(ch.matrix.b == doctest::Approx(z[i]));
    CHECK(ch.matrix.c == doctest::Approx(-1.0 / 0.3));
    CHECK(ch.matrix.d == doctest::Approx(1.0));
    CHECK(ch.physical_length == doctest::Approx(z[i]));
    // N_F = a^2 / (lambda z_eff) and dx <= lambda z_eff / (2a).
    CHECK(ch.fresnel_number == doctest::Approx(1e-6 / (633e-9 * z_eff[i])));
    CHECK(*ch.sampling_limit == doctest::Approx(633e-9 * z_eff[i] / 2e-3));
  }
}

TEST_CASE("lab channels: f = 500 mm, z = 200..350 mm") {
  const double z[] = {0.200, 0.250, 0.300, 0.350};
  const double z_eff[] = {0.333333333333, 0.5, 0.75, 1.166666666667};
  const double scale[] = {1.666666666667, 2.0, 2.5, 3.333333333333};
  for (int i = 0; i < 4; ++i) {
    const ChannelOptics ch = LensGap(0.5, z[i]);
    CHECK(*ch.z_eff == doctest::Approx(z_eff[i]).epsilon(1e-10));
    CHECK(*ch.scale == doctest::Approx(scale[i]).epsilon(1e-10));
  }
}

TEST_CASE("beyond focus: negative z_eff and S, at focus: the focal regime, no division") {
  const ChannelOptics beyond = LensGap(0.3, 0.4);
  CHECK(beyond.regime == Regime::kBeyondFocus);
  CHECK(*beyond.z_eff == doctest::Approx(0.4 * 0.3 / (0.3 - 0.4)));
  CHECK(*beyond.scale == doctest::Approx(0.3 / (0.3 - 0.4)));

  const ChannelOptics focus = LensGap(0.3, 0.3);
  CHECK(focus.regime == Regime::kAtFocus);
  CHECK_FALSE(focus.z_eff.has_value());
  CHECK_FALSE(focus.scale.has_value());
  CHECK_FALSE(focus.sampling_limit.has_value());
  CHECK(focus.fresnel_number == 0.0);
  CHECK(focus.fraunhofer_distance == doctest::Approx(0.3));
  CHECK(std::string(RegimeName(focus.regime)) == "at-focus");
}

TEST_CASE("composition order and determinant") {
  const Abcd m = FreeSpace(0.1) * ThinLens(0.3);  // lens first, then 100 mm
  CHECK(m.a == doctest::Approx(1.0 - 0.1 / 0.3));
  CHECK(m.b == doctest::Approx(0.1));
  CHECK(m.Determinant() == doctest::Approx(1.0));
  const Abcd round = m.Inverse() * m;
  CHECK(round.a == doctest::Approx(1.0));
  CHECK(round.b == doctest::Approx(0.0).epsilon(1e-15));
  CHECK(round.c == doctest::Approx(0.0).epsilon(1e-15));
  CHECK(round.d == doctest::Approx(1.0));
}

TEST_CASE("refraction at an interface has det n1/n2 and a thick lens obeys the lensmaker formula") {
  const Abcd s = CurvedInterface(0.05, 1.0, 1.5);
  CHECK(s.Determinant() == doctest::Approx(1.0 / 1.5));
  // Biconvex R1 = 100 mm, R2 = -100 mm, t = 5 mm, n = 1.5168.
  const double r1 = 0.1, r2 = -0.1, t = 0.005, n = 1.5168;
  const Abcd lens = ThickLens(r1, r2, t, n);
  const double inv_f = (n - 1) * (1 / r1 - 1 / r2 + (n - 1) * t / (n * r1 * r2));
  CHECK(-lens.c == doctest::Approx(inv_f).epsilon(1e-12));
  CHECK(lens.Determinant() == doctest::Approx(1.0).epsilon(1e-12));
}

TEST_CASE("a glass plate moves the focus back by t (1 - 1/n)") {
  // Lens f, then air gap g, plate t, then air to focus: the plate's reduced
  // length t/n replaces t, so focus lies t (1 - 1/n) further than without glass.
  const double f = 0.3, g = 0.05, t = 0.025, n = 1.5168;
  const Abcd before = GlassPlate(t, n) * FreeSpace(g) * ThinLens(f);
  // Remaining air distance d to focus: A(d) = before.a + d before.c = 0.
  const double d = -before.a / before.c;
  const double focus_with_glass = g + t + d;
  CHECK(focus_with_glass - f == doctest::Approx(t * (1 - 1 / n)).epsilon(1e-12));
}

TEST_CASE("spherical mirror acts as a lens of f = R/2") {
  const Abcd m = SphericalMirror(0.6);
  CHECK(m.c == doctest::Approx(-1.0 / 0.3));
}

TEST_CASE("Gaussian q-law: free space and a thin lens") {
  const double w0 = 1e-3, lambda = 633e-9;
  const double zr = std::numbers::pi * w0 * w0 / lambda;
  // Free space: w(z) = w0 sqrt(1 + (z/zR)^2).
  const auto q = PropagateQ(FreeSpace(2.0), QFromWaist(w0, lambda, 0.0));
  CHECK(BeamRadius(q, lambda) == doctest::Approx(w0 * std::sqrt(1 + 4.0 / (zr * zr))));
  // Thin lens at the waist: new waist at f / (1 + (f/zR)^2).
  const double f = 0.5;
  const auto q1 = PropagateQ(ThinLens(f), QFromWaist(w0, lambda, 0.0));
  const GaussianWaist waist = WaistFromQ(q1, lambda);
  const double ratio = f / zr;
  CHECK(waist.distance == doctest::Approx(f / (1 + ratio * ratio)));
  CHECK(waist.radius == doctest::Approx(w0 * ratio / std::sqrt(1 + ratio * ratio)));
}
