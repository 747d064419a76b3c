// The physics and detector rules that live in one named function each, used
// by the simulator, the readers, the sensor and the calibration alike: the
// DM's reflection factor, the pupil mask, ADU <-> electrons, the saturation
// level, the ROI cut / paste and the Fresnel transfer function.
#include <doctest/doctest.h>

#include <cmath>
#include <complex>
#include <cstdint>
#include <numbers>

#include "core/error.h"
#include "optics/aperture.h"
#include "optics/fft.h"
#include "optics/propagator.h"
#include "retrieval/internal/gs_kernels.h"
#include "scene/detector.h"
#include "scene/pupil.h"
#include "sim/dm.h"
#include "test_util.h"

using namespace nlcs;

TEST_CASE("the DM's reflection factor is 2 cos(theta), and PhaseOf is Phase of the applied command") {
  CHECK(ReflectionFactor(0.0) == 2.0);
  // cos(pi/3) = 1/2 to round-off.
  CHECK(ReflectionFactor(std::numbers::pi / 3) == doctest::Approx(1.0).epsilon(1e-15));
  DmConfig config;
  config.enabled = true;
  config.actuators_across = 6;
  config.pitch = 400e-6;
  config.incidence_angle = 0.3;
  const Grid grid = Grid::Square(48, 50e-6);
  DeformableMirror dm(config, grid, 2e-3);
  Eigen::VectorXd c = Eigen::VectorXd::LinSpaced(dm.num_actuators(), -1e-7, 2e-7);
  const RealArray<double> before = dm.PhaseOf(c, 633e-9);
  dm.SetCommand(c);
  // The same products in another order: round-off of ~1 rad values.
  CHECK((before - dm.Phase(633e-9)).abs().maxCoeff() < 1e-12);
  CHECK((dm.Wavefront() - ReflectionFactor(0.3) * dm.Surface()).abs().maxCoeff() == 0.0);
}

TEST_CASE("the pupil mask holds the samples the pupil opens fully, not its soft edge") {
  CHECK(InsidePupil(1.0));
  CHECK_FALSE(InsidePupil(kPupilMaskThreshold));
  CHECK(InsidePupil(0.9995));
  const Grid grid = Grid::Square(64, 50e-6);
  TelescopeConfig telescope;
  telescope.diameter = 0.5;
  const RealArray<double> pupil = TelescopePupil(telescope, 2e-3, grid);
  const RealArray<double> mask = PupilMask(pupil);
  CHECK((mask == 0.0 || mask == 1.0).all());
  for (Eigen::Index k = 0; k < pupil.size(); ++k) {
    CHECK(mask.data()[k] == (pupil.data()[k] > kPupilMaskThreshold ? 1.0 : 0.0));
  }
  // A 2 mm disk on 50 um samples: pi 20^2 = 1257 samples, less the edge ring
  // (the ~2 pi 20 = 126 samples the edge crosses): the mask lies between.
  CHECK(mask.sum() < std::numbers::pi * 400);
  CHECK(mask.sum() > std::numbers::pi * 400 - 2 * std::numbers::pi * 20);
}

TEST_CASE("ADU and electrons convert both ways, with the bias or a dark frame as the zero") {
  DetectorConfig d;
  d.gain = 2.6;
  d.bias = 100.0;
  CHECK(AduToElectrons(150.0, d.bias, d.gain) == doctest::Approx(130.0).epsilon(1e-15));
  CHECK(ElectronsToAdu(130.0, d) == doctest::Approx(150.0).epsilon(1e-15));
  const RealArray<double> adu = RealArray<double>::Constant(3, 4, 200.0);
  const RealArray<double> dark = RealArray<double>::Constant(3, 4, 110.0);
  CHECK((AduToElectrons(adu, d.bias, d.gain) - 260.0).abs().maxCoeff() < 1e-12);
  CHECK((AduToElectrons(adu, dark, d.gain) - 234.0).abs().maxCoeff() < 1e-12);
  CHECK_THROWS_AS(AduToElectrons(adu, RealArray<double>::Zero(4, 3), d.gain), InvalidArgument);
}

TEST_CASE("saturation is the full well or the top ADU code, less the dark signal and half an ADU") {
  DetectorConfig d;
  d.gain = 2.6;
  d.bias = 100.0;
  d.bit_depth = 12;         // top code 4095: (4095 - 100) x 2.6 = 10387 e-
  d.dark_current = 1000.0;  // x 1 ms = 1 e-
  d.exposure = 1e-3;
  d.full_well = 10500.0;
  CHECK(SaturationElectrons(d) == doctest::Approx(10387.0 - 1.0 - 1.3).epsilon(1e-12));  // the ADC limits
  d.full_well = 8000.0;
  CHECK(SaturationElectrons(d) == doctest::Approx(8000.0 - 1.0 - 1.3).epsilon(1e-12));  // the well limits
}

TEST_CASE("an ROI is cut from a frame and pasted back at the same pixels, off-chip pixels 0 and dropped") {
  const RealArray<double> frame = test::RandomReal(10, 12, 3);  // 12 columns (x) by 10 rows (y)
  const Roi inside{4, 2, 5};
  const RealArray<double> roi = CutRoi(frame, inside);
  CHECK(roi(0, 0) == frame(2, 4));  // ROI (i, j) = detector row y + i, column x + j
  CHECK(roi(4, 3) == frame(6, 7));
  RealArray<double> back = RealArray<double>::Zero(10, 12);
  PasteRoi(roi, inside, &back);
  CHECK((back.block(2, 4, 5, 5) - frame.block(2, 4, 5, 5)).abs().maxCoeff() == 0.0);
  CHECK(back.sum() == doctest::Approx(roi.sum()).epsilon(1e-14));
  // Hanging over the top-right corner: 3 x 2 of its 4 x 4 pixels are on the chip.
  const Roi corner{9, 8, 4};
  const RealArray<double> cut = CutRoi(frame, corner);
  CHECK(cut(1, 2) == frame(9, 11));
  CHECK(cut(2, 0) == 0.0);  // row 10: off the chip
  CHECK(cut(0, 3) == 0.0);  // column 12: off the chip
  RealArray<double> pasted = RealArray<double>::Zero(10, 12);
  PasteRoi(RealArray<double>::Ones(4, 4), corner, &pasted);
  CHECK(pasted.sum() == 6.0);
  // The raw-buffer form (the dataset writer's) gives the same pixels.
  std::vector<std::uint16_t> adu(120);
  for (size_t k = 0; k < adu.size(); ++k) adu[k] = static_cast<std::uint16_t>(k);
  std::vector<float> out(16);
  CutRoi(adu.data(), 12, 10, corner, out.data());
  CHECK(out[1 * 4 + 2] == 9 * 12 + 11);
  CHECK(out[2 * 4 + 0] == 0.0f);
  CHECK_THROWS_AS(PasteRoi(RealArray<double>::Ones(3, 3), corner, &pasted), InvalidArgument);
}

TEST_CASE("the Fresnel transfer function is written once: the propagator's and the retrieval's hops agree") {
  const int n = 48;
  const double dx = 10e-6, wavelength = 633e-9, z = 0.05;
  const std::vector<std::complex<double>> h = FresnelTransferAxis(n, dx, wavelength, z, 0.5);
  for (int k = 0; k < n; ++k) {
    const double f = FftFrequency(k, n) / (n * dx);
    // The closed form exp(-i pi lambda z f^2), scaled; round-off of a ~1e2 rad phase.
    CHECK(std::abs(h[k] - 0.5 * std::polar(1.0, -std::numbers::pi * wavelength * z * f * f)) < 1e-13);
  }
  // The retrieval's separable hop is the same function, 1 / N carried on y.
  std::vector<std::complex<double>> hy, hx;
  internal::SeparableFresnelHop(n, n, dx, dx, wavelength, z, &hy, &hx);
  const std::vector<std::complex<double>> y = FresnelTransferAxis(n, dx, wavelength, z, 1.0 / (n * n));
  const std::vector<std::complex<double>> x = FresnelTransferAxis(n, dx, wavelength, z);
  for (int k = 0; k < n; ++k) {
    CHECK(hy[k] == y[k]);
    CHECK(hx[k] == x[k]);
  }
  // The propagator applies H = h_y h_x: a field's plane-wave component
  // exp(i 2 pi f x) picks up exactly H(f, 0) (a unit cosine is two such).
  const Grid grid = Grid::Square(n, dx);
  const FresnelTransferFunction<double> tf(grid, wavelength, z);
  Field in(grid, wavelength);
  const int m = 5;  // cycles across the grid
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) in.data(i, j) = std::polar(1.0, 2.0 * std::numbers::pi * m * j / n);
  const Field out = tf.Forward(in);
  const double f = m / (n * dx);
  const std::complex<double> expected = std::polar(1.0, -std::numbers::pi * wavelength * z * f * f);
  // FFT round-off on unit-amplitude samples.
  CHECK((out.data - in.data * expected).abs().maxCoeff() < 1e-12);
  CHECK_THROWS_AS(FresnelTransferAxis(0, dx, wavelength, z), InvalidArgument);
}
