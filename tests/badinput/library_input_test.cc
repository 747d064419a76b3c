// Bad arguments to the optics library: each throws InvalidArgument whose
// message names the argument and the rule. No crash, no NaN returned.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "optics/abcd.h"
#include "optics/aperture.h"
#include "core/error.h"
#include "optics/fft.h"
#include "optics/propagator.h"
#include "optics/resample.h"
#include "optics/select.h"
#include "optics/zernike.h"

using namespace nlcs;

#define CHECK_THROWS_SAYING(expr, text) \
  CHECK_THROWS_WITH_AS(expr, doctest::Contains(text), InvalidArgument)

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST_CASE("grids: non-positive or non-finite pitch, empty or enormous size") {
  CHECK_THROWS_SAYING(Grid::Square(64, 0.0), "pitch dx = 0 m: must be finite and > 0");
  CHECK_THROWS_SAYING(Grid::Square(64, -1e-6), "pitch dx = -1e-06 m: must be finite and > 0");
  CHECK_THROWS_SAYING(Grid::Make(8, 8, 1e-6, kNan), "pitch dy = nan m");
  CHECK_THROWS_SAYING(Grid::Square(0, 1e-6), "size 0x0: each side must be 1..65536");
  CHECK_THROWS_SAYING(Grid::Square(1 << 20, 1e-6), "each side must be 1..65536");
}

TEST_CASE("fields and propagators: bad wavelength, distance, mismatched grids, NaN input") {
  const Grid grid = Grid::Square(32, 5e-6);
  CHECK_THROWS_SAYING(Field(grid, 0.0), "wavelength (m) = 0: must be finite and > 0");
  CHECK_THROWS_SAYING(Field(grid, -633e-9), "wavelength (m) = -6.33e-07");
  CHECK_THROWS_SAYING(FresnelTransferFunction<double>(grid, 633e-9, 0.0),
                      "distance z = 0 m: nothing to propagate");
  CHECK_THROWS_SAYING(FresnelSingleFft<double>(grid, 633e-9, kInf), "distance z (m) = inf: must be finite");
  CHECK_THROWS_SAYING(AngularSpectrum<double>(grid, 633e-9, 0.1, {.band_limit = true, .pad_factor = 3}),
                      "pad_factor = 3: must be 1 or 2");
  CHECK_THROWS_SAYING(Fraunhofer<double>(grid, 633e-9, -0.3), "Fraunhofer focal length (m) = -0.3");

  const FresnelTransferFunction<double> p(grid, 633e-9, 0.01);
  CHECK_THROWS_SAYING(p.Forward(Field(Grid::Square(32, 4e-6), 633e-9)),
                      "fresnel-tf forward: field grid: grids differ (32x32 at 4 um vs 32x32 at 5 um)");
  CHECK_THROWS_SAYING(p.Forward(Field(grid, 532e-9)), "field wavelength 5.32e-07 m differs");
  Field nan_field(grid, 633e-9);
  nan_field.data(3, 4) = kNan;
  CHECK_THROWS_SAYING(p.Forward(nan_field), "input field has non-finite samples");
}

TEST_CASE("z = f asked of a Fresnel propagator, and B = 0 of a Collins operator") {
  const Grid grid = Grid::Square(32, 5e-6);
  // The lens + gap channel at z = f is the focal regime: no z_eff to hand to a Fresnel propagator.
  const ChannelOptics focus = AnalyseChannel(FreeSpace(0.3) * ThinLens(0.3), 0.3, 633e-9, 1e-3);
  CHECK(focus.regime == Regime::kAtFocus);
  CHECK_FALSE(focus.z_eff.has_value());
  // An imaging system (B = 0) has no Collins kernel.
  const Abcd imaging = FreeSpace(0.6) * ThinLens(0.3) * FreeSpace(0.6);
  CHECK(imaging.b == doctest::Approx(0.0).scale(1e-12));
  CHECK_THROWS_SAYING(FftCollins<double>(grid, 633e-9, Abcd{-1, 0, -1 / 0.3, -1}, 0.0),
                      "B = 0 (an imaging relation)");
  CHECK_THROWS_SAYING(MatrixCollins<double>(grid, grid, 633e-9, Abcd{-1, 0, -1 / 0.3, -1}),
                      "B = 0 (an imaging relation)");
  CHECK_THROWS_SAYING(MatrixCollins<double>(grid, grid, 633e-9, Abcd{2, 1, 0, 1}),
                      "det = 2: must be 1");
  CHECK_THROWS_SAYING(ChoosePropagator(grid, 633e-9, 0.0), "propagation distance z = 0 m");
  CHECK_THROWS_SAYING(ChoosePropagator(grid, kNan, 0.1), "wavelength (m) = nan");
}

TEST_CASE("ABCD elements and channel analysis") {
  CHECK_THROWS_SAYING(ThinLens(0.0), "focal length = 0 m: must be non-zero");
  CHECK_THROWS_SAYING(ThinLens(kNan), "focal length (m) = nan: must be finite");
  CHECK_THROWS_SAYING(GlassPlate(-1e-3, 1.5), "glass thickness = -0.001 m: must be finite and >= 0");
  CHECK_THROWS_SAYING(GlassPlate(1e-3, 0.0), "glass refractive index = 0");
  CHECK_THROWS_SAYING(FreeSpace(0.1, -1.5), "refractive index = -1.5");
  CHECK_THROWS_SAYING(CurvedInterface(0.0, 1.0, 1.5), "interface radius = 0 m");
  CHECK_THROWS_SAYING(AnalyseChannel(Abcd{1, 0.1, 0, 2}, 0.1, 633e-9, 1e-3),
                      "determinant = 2: must be 1");
  CHECK_THROWS_SAYING(AnalyseChannel(Abcd{1, kNan, 0, 1}, 0.1, 633e-9, 1e-3), "non-finite entry");
  CHECK_THROWS_SAYING(AnalyseChannel(FreeSpace(0.1), 0.1, 633e-9, 0.0), "pupil radius (m) = 0");
  CHECK_THROWS_SAYING(Abcd({1, 1, 1, 1}).Inverse(), "is singular");
  CHECK_THROWS_SAYING(QFromWaist(-1e-3, 633e-9, 0), "waist radius (m) = -0.001");
}

TEST_CASE("apertures, Zernike, resampling, FFT settings") {
  const Grid grid = Grid::Square(16, 1e-6);
  CHECK_THROWS_SAYING(CircularAperture(grid, -1.0), "aperture radius (m) = -1");
  CHECK_THROWS_SAYING(NollToNm(0), "Noll index j = 0: must be >= 1");
  CHECK_THROWS_SAYING(ZernikeOnGrid(4, grid, kNan), "Zernike disk radius (m) = nan");
  Image image(grid);
  CHECK_THROWS_SAYING(SampleScaled(image, grid, 0.0), "resample scale = 0: must be non-zero");
  CHECK_THROWS_SAYING(SampleScaled(image, grid, kInf), "resample scale = inf");
  CHECK_THROWS_SAYING(SetFftThreads(0), "FFT threads = 0: must be 1..1024");
}
