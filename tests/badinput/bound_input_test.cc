// Bad input to the Cramer-Rao bound (retrieval/bound.h, pipeline/bound.h):
// each refused with InvalidArgument saying what is wrong, before any NaN.
#include <doctest/doctest.h>

#include <filesystem>

#include "core/error.h"
#include "optics/aperture.h"
#include "pipeline/bound.h"
#include "retrieval/bound.h"
#include "scene/parse.h"

using namespace nlcs;

#define CHECK_THROWS_SAYING(expr, text) CHECK_THROWS_WITH_AS(expr, doctest::Contains(text), InvalidArgument)

namespace {

constexpr int kN = 24;

std::vector<Plane> Planes() {
  std::vector<Plane> planes;
  for (double z : {0.1, 0.3}) {
    Plane p;
    p.name = "z";
    p.z_eff = z;
    p.amplitude = RealArray<double>::Constant(kN, kN, 1.0 / kN);
    p.weight = RealArray<double>::Ones(kN, kN);
    p.electrons = RealArray<double>::Constant(kN, kN, 10.0);
    p.cell_variance = 4.0;
    planes.push_back(p);
  }
  return planes;
}

}  // namespace

TEST_CASE("Cramer-Rao bound: too few modes, arrays off the grid, a plane without light, a blind mode") {
  const Grid grid = Grid::Square(kN, 40e-6);
  RealArray<double> pupil = RealArray<double>::Zero(kN, kN);
  for (int y = 0; y < kN; ++y)
    for (int x = 0; x < kN; ++x) pupil(y, x) = std::hypot(grid.X(x), grid.Y(y)) <= 0.3e-3 ? 1.0 : 0.0;
  const RealArray<double> mask = PupilMask(pupil), flat = RealArray<double>::Zero(kN, kN);
  const std::vector<Plane> planes = Planes();
  auto bound = [&](const std::vector<Plane>& p, const RealArray<double>& phase, double radius, int modes) {
    return ZernikeCramerRao(grid, 633e-9, p, pupil, phase, mask, radius, modes);
  };
  CHECK_THROWS_SAYING(bound(planes, flat, 0.3e-3, 1), "Noll modes 2..1: give at least 2");
  CHECK_THROWS_SAYING(bound(planes, RealArray<double>::Zero(kN, kN + 1), 0.3e-3, 10), "the phase must be finite");
  RealArray<double> nan_phase = flat;
  nan_phase(3, 4) = std::nan("");
  CHECK_THROWS_SAYING(bound(planes, nan_phase, 0.3e-3, 10), "the phase must be finite");
  CHECK_THROWS_SAYING(bound(planes, flat, 0.0, 10), "Zernike radius (m) = 0");
  std::vector<Plane> dark = planes;
  dark[1].electrons.setZero();
  CHECK_THROWS_SAYING(bound(dark, flat, 0.3e-3, 10), "electrons on the grid; the likelihood needs light");
  // Every cell unusable: no mode moves a measured count.
  std::vector<Plane> blind = planes;
  for (Plane& p : blind) p.weight.setZero();
  CHECK_THROWS_AS(bound(blind, flat, 0.3e-3, 10), InvalidArgument);
  // More modes than the mask has samples.
  CHECK_THROWS_SAYING(bound(planes, flat, 0.3e-3, 400), "samples for 400 modes");
}

TEST_CASE("Cramer-Rao bound of a scene: too few modes, a channel without light") {
  const std::string scene_path = (std::filesystem::path(NLCS_SOURCE_DIR) / "scenes/paper-sim-f300.toml").string();
  const Scene scene = LoadScene(scene_path, {"simulation.pupil_samples = 64", "retrieval.grid = 64",
                                             "retrieval.pitch = \"64 um\""});
  CHECK_THROWS_SAYING(SceneZernikeBound(scene, 1), "give at least 2");
  // 100 photons: ~16 e- per channel over thousands of pixels of read noise.
  const Scene faint = LoadScene(scene_path, {"simulation.pupil_samples = 64", "retrieval.grid = 64",
                                             "retrieval.pitch = \"64 um\"", "source.photons_per_frame = 100"});
  CHECK_THROWS_AS(SceneZernikeBound(faint, 10), InvalidArgument);
}
