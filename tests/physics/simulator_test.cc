// The full-system simulator against independent routes: the explicit lens
// field propagated by the angular spectrum (issue 2's route A), flux
// bookkeeping, and the detector's photon statistics.
#include <doctest/doctest.h>

#include <filesystem>
#include <numbers>
#include <utility>
#include <vector>

#include "optics/propagator.h"
#include "optics/resample.h"
#include "scene/parse.h"
#include "sim/detector.h"
#include "sim/system.h"

using namespace nlcs;

namespace {
std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// The photon-statistics tests' camera: 512 x 512 pixels of 3.45 um, 16 bits,
// a 1e5 e- full well.
DetectorConfig FlatFieldCamera(double read_noise, double gain, double bias) {
  DetectorConfig config;
  config.pixel_pitch = 3.45e-6;
  config.nx = config.ny = 512;
  config.read_noise = read_noise;
  config.gain = gain;
  config.bias = bias;
  config.full_well = 1e5;
  config.bit_depth = 16;
  return config;
}

// The mean and the variance of a frame's ADU.
std::pair<double, double> MeanAndVariance(const std::vector<std::uint16_t>& frame) {
  double sum = 0, sum2 = 0;
  for (std::uint16_t v : frame) {
    sum += v;
    sum2 += double(v) * v;
  }
  const double m = sum / frame.size();
  return {m, sum2 / frame.size() - m * m};
}
}  // namespace

TEST_CASE("noiseless channel images match the explicit-lens route within 2 %") {
  // The lab case: 2 waves PV coma from the DM, f = 500 mm, no turbulence.
  const Scene scene = LoadScene(Source("scenes/lab-f500.toml"));
  const SystemSimulator sim(scene, 1);
  const RealArray<double> phase = sim.PupilPhase(0);
  const std::vector<RealArray<double>> images = sim.ChannelElectrons(phase);

  // Route A: the same pupil samples times the explicit lens phase, zero-padded
  // 2x, angular spectrum over each channel's z, cubic-sampled at pixel centres.
  const Grid& pupil = sim.pupil_grid();
  const double lambda = scene.source.wavelength, f = *scene.lens.focal_length;
  Field field(pupil, lambda);
  for (int i = 0; i < pupil.ny; ++i)
    for (int j = 0; j < pupil.nx; ++j) {
      const double r2 = pupil.X(j) * pupil.X(j) + pupil.Y(i) * pupil.Y(i);
      field.data(i, j) = std::polar(sim.pupil_amplitude()(i, j),
                                    phase(i, j) - std::numbers::pi * r2 / (lambda * f));
    }
  const Field padded = Resize(field, 2 * pupil.nx, 2 * pupil.ny);
  for (size_t c = 0; c < images.size(); ++c) {
    const ChannelLayout& ch = sim.layout().channels[c];
    const Image explicit_lens =
        Intensity(AngularSpectrum<double>(padded.grid, lambda, ch.reduced_length).Forward(padded));
    const Grid detector = Grid::Square(ch.roi.size, scene.detector.pixel_pitch);
    RealArray<double> reference = SampleScaled(explicit_lens, detector, 1.0);
    reference *= images[c].sum() / reference.sum();  // compare shapes; flux is checked below
    const double mismatch =
        std::sqrt((images[c] - reference).square().sum() / reference.square().sum());
    MESSAGE(ch.name, ": simulator vs explicit lens, relative RMS ", mismatch);
    // Issue 4 item 3: 2 %. Differences: pixel integration (2x2 sub-samples) vs
    // point samples, and cubic interpolation of route A's 7.9 um samples.
    CHECK(mismatch <= 0.02);
  }
}

TEST_CASE("flux per channel follows the split ratios and the photon budget") {
  const Scene scene = LoadScene(Source("scenes/compact-2in.toml"),
                                {"splitter.split_ratios=[0.5, 0.5, 0.5]", "turbulence.enabled=false",
                                 "simulation.pupil_samples=128"});
  const SystemSimulator sim(scene, 1);
  const std::vector<RealArray<double>> images = sim.ChannelElectrons(sim.PupilPhase(0));
  const double expected[] = {0.5, 0.25, 0.125, 0.125};
  const double budget = scene.source.photons_per_frame * scene.detector.qe;
  for (int c = 0; c < 4; ++c) {
    MESSAGE("channel ", c + 1, ": ", images[c].sum() / budget, " of the photo-electrons (split ",
            expected[c], ")");
    // The ROI is 1.5x the geometric beam: diffraction outside it is < 1 % of the light.
    CHECK(images[c].sum() / budget == doctest::Approx(expected[c]).epsilon(0.01));
  }
}

TEST_CASE("photon noise: variance equals the mean on a flat field within 3 %") {
  DetectorConfig config = FlatFieldCamera(0.0, 1.0, 0.0);
  const Detector detector(config);
  std::mt19937_64 rng(11);
  for (double mean : {20.0, 1000.0}) {
    const RealArray<double> flat = RealArray<double>::Constant(512, 512, mean);
    const std::vector<std::uint16_t> frame = detector.Expose(flat, rng);
    const auto [m, var] = MeanAndVariance(frame);
    MESSAGE("flat field ", mean, " e-: mean ", m, ", variance ", var);
    // 262144 pixels: the variance estimate's own scatter is sqrt(2/N) = 0.3 %.
    CHECK(var == doctest::Approx(m).epsilon(0.03));
    CHECK(m == doctest::Approx(mean).epsilon(0.01));
  }
  // Read noise adds in quadrature; gain scales ADU; saturation clips at the full well.
  config.read_noise = 5.0;
  config.gain = 2.0;
  config.full_well = 800.0;
  const Detector noisy(config);
  const std::vector<std::uint16_t> frame = noisy.Expose(RealArray<double>::Constant(512, 512, 400.0), rng);
  const auto [m, var] = MeanAndVariance(frame);
  CHECK(m == doctest::Approx(200.0).epsilon(0.01));
  CHECK(var == doctest::Approx((400.0 + 25.0) / 4.0).epsilon(0.03));
  const std::vector<float> saturated = noisy.ExposeNoiseless(RealArray<double>::Constant(512, 512, 5000.0));
  CHECK(saturated[0] == doctest::Approx(400.0f));
}

// The camera's window readout (per-pixel noise streams, Detector::ExposeWindow)
// has the same noise model as Expose: Poisson + read noise, gain, bias.
TEST_CASE("window readout noise: Poisson plus read noise, and any window is the frame's pixels") {
  const DetectorConfig config = FlatFieldCamera(5.0, 2.0, 100.0);
  const Detector detector(config);
  const RealArray<double> flat = RealArray<double>::Constant(512, 512, 400.0);
  const std::vector<std::uint16_t> frame = detector.ExposeWindow(flat, 0, 0, 17);
  const auto [m, var] = MeanAndVariance(frame);
  // 262144 pixels: the mean's scatter is 1e-4 of it, the variance's sqrt(2/N) = 0.3 %.
  CHECK(m == doctest::Approx(100.0 + 200.0).epsilon(0.001));
  CHECK(var == doctest::Approx((400.0 + 25.0) / 4.0).epsilon(0.03));
  // Neighbouring pixels are independent: their correlation is within 4 / sqrt(N) of 0.
  double cross = 0;
  for (size_t k = 0; k + 1 < frame.size(); ++k) cross += (frame[k] - m) * (frame[k + 1] - m);
  CHECK(std::abs(cross / (frame.size() - 1) / var) < 4.0 / std::sqrt(double(frame.size())));
  // Another key, other noise; a window, the same pixels.
  CHECK(detector.ExposeWindow(flat, 0, 0, 18) != frame);
  const std::vector<std::uint16_t> window = detector.ExposeWindow(flat.block(100, 37, 50, 70), 37, 100, 17);
  bool same = true;
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 70; ++j) same = same && window[i * 70 + j] == frame[(100 + i) * 512 + 37 + j];
  CHECK(same);
  CHECK_THROWS_AS(detector.ExposeWindow(flat.block(0, 0, 10, 10), 505, 0, 17), InvalidArgument);
}

// A run's turbulence depends on the scene and its seed, not on how many
// frames the run takes: frame 5 of a 6-frame run is frame 5 of a 400-frame
// run (which crosses the screen's period: 1.2 pupil samples a frame), and the
// phase moves downwind between frames.
TEST_CASE("frozen-flow frames do not depend on the run's length") {
  const Scene scene = LoadScene(Source("tests/scenes/loop-small.toml"));
  const SystemSimulator short_run(scene, 6), long_run(scene, 400);
  CHECK((short_run.PupilPhase(5) == long_run.PupilPhase(5)).all());
  CHECK((short_run.PupilPhase(0) == long_run.PupilPhase(0)).all());
  CHECK(!(long_run.PupilPhase(5) == long_run.PupilPhase(0)).all());
  CHECK(long_run.PupilPhase(399).allFinite());
}
