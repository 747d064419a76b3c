// The sensor layer on the lab scene: a built sensor whose second channel is
// rotated and shifted is calibrated from its pokes (calib/fit.h), and the
// calibrated scene's sensor retrieves its wavefront as well as the
// unperturbed sensor does; the same without the rotation undone is shown
// beside it. And the float L-BFGS retrieval, which used to abort on
// noiseless data, finishes every time.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>

#include "calib/fit.h"
#include "calib/simulated_pokes.h"
#include "optics/resample.h"
#include "retrieval/metrics.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// The lab scene (2 waves PV of coma on the 140-actuator DM, f = 500 mm,
// planes at 200-350 mm) made small enough for a test: the camera binned 8 x 8
// (27.6 um pixels, 109-pixel ROIs at margin 2.5; every plane still sampled
// finer than lambda |B| / (2a) = 63 um), a 96-sample simulated pupil, a
// 160^2 retrieval grid at 64 um (10.2 mm, the lab scene's extent).
const std::vector<std::string> kSmall = {
    "detector.pixel_pitch = \"27.6 um\"", "detector.size = [306, 256]", "detector.read_noise = 19.2",
    "detector.full_well = 672000",        "detector.bit_depth = 16",    "detector.bias = 1600",
    "simulation.pupil_samples = 96",      "simulation.pixel_oversample = 1",
    "retrieval.grid = 160",               "retrieval.pitch = \"64 um\""};

Scene LabScene(std::vector<std::string> extra = {}) {
  std::vector<std::string> overrides = kSmall;
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return LoadScene(Source("scenes/lab-f500.toml"), overrides);
}

// Waves RMS of the retrieval of `truth_scene`'s noiseless frame 0 by the
// sensor of `sensor_scene`, against the truth inside the pupil.
double ResidualWaves(const Scene& truth_scene, const Scene& sensor_scene, RetrievalSummary* summary) {
  const SystemSimulator sim(truth_scene, 1);
  const RealArray<double> truth = sim.PupilPhase(0);
  PhaseSensorOptions options;
  options.cold.iterations = sensor_scene.retrieval.iterations;
  PhaseSensor sensor(sensor_scene, options);
  const SensorPhase p = sensor.Retrieve(sensor.Stretch(sim.ChannelElectrons(truth)));
  REQUIRE(p.finite);
  if (summary) *summary = p.summary;
  Image image(sim.pupil_grid());
  image.data = truth;
  const RealArray<double> on_grid = SampleScaled(image, sensor.grid(), 1.0);
  return ComparePhase(p.raw, on_grid, sensor.mask(), sensor.grid()).rms_rad / (2 * M_PI);
}

}  // namespace

TEST_CASE("a calibrated channel rotation and shift are undone: the lab case within 10 % of the unperturbed one") {
  const Scene nominal = LabScene();
  // The built sensor: channel 2 (z250) rotated by 1.5 degrees and its axis 3
  // pixels off the ROI centre (channel 1 is the fit's rotation reference).
  const double rotation = 1.5 * M_PI / 180;
  const Scene truth = LabScene({"calibration.rotation = [0, \"1.5 deg\", 0, 0]", "calibration.shift_x = [0, 3, 0, 0]",
                                "calibration.shift_y = [0, -3, 0, 0]"});
  REQUIRE(truth.calibration.rotation[1] == doctest::Approx(rotation));

  // Its pokes (means of 4 noisy frames, 6 actuators near the pupil centre
  // pushed and pulled by 50 nm) and the fit from the drawing's scene; the
  // plane distances, f and the DM registration are the drawing's, so the
  // global stage is skipped and f and the registration held.
  const SystemSimulator built(truth, 1);
  const std::vector<int> actuators = {52, 55, 64, 67, 76, 79};
  const PokeSet pokes = SimulatePokes(built, PushPullPatterns(built.dm()->num_actuators(), actuators), 50e-9,
                                      "pushpull", {4, 21});
  std::vector<Roi> rois;
  for (const ChannelLayout& ch : built.layout().channels) rois.push_back(ch.roi);
  CalibrationFitOptions fit;
  fit.max_pokes = 4;
  fit.frames_per_poke = 4;
  fit.global_evaluations = 0;
  fit.local_evaluations = 400;
  fit.fit_focal_length = false;
  fit.fit_registration = false;
  const CalibrationSummary s = FitCalibration(nominal, pokes, rois, fit);
  MESSAGE(CalibrationReport(s));
  // The fit's own accuracy (noise of 4 frames): the rotation to 0.05 deg and
  // the shift to 0.05 pixel are far finer than what the retrieval notices.
  CHECK(std::abs(s.Get("rotation[2]").value - rotation) < 0.05 * M_PI / 180);
  CHECK(std::abs(s.Get("shift_x[2]").value - 3.0) < 0.05);
  CHECK(std::abs(s.Get("shift_y[2]").value + 3.0) < 0.05);

  RetrievalSummary a, b, c;
  const double unperturbed = ResidualWaves(nominal, nominal, &a);
  const double calibrated = ResidualWaves(truth, s.calibrated, &b);
  Scene no_rotation = s.calibrated;
  no_rotation.calibration.rotation.assign(4, 0.0);
  const double rotation_ignored = ResidualWaves(truth, no_rotation, &c);
  MESSAGE("residual (waves RMS): unperturbed sensor ", unperturbed, " (cost ", a.final_cost,
          "); built sensor, calibrated scene ", calibrated, " (cost ", b.final_cost, ", ", b.iterations,
          " evaluations, ", b.termination, "); the same with the rotation ignored ", rotation_ignored, " (cost ",
          c.final_cost, "); fit ", s.seconds, " s");
  // The bound: within 10 % of the unperturbed sensor's residual
  // (measured: 2.4 % above it; L-BFGS's path differs between processes by
  // ~1 % through FFT round-off). The rotation ignored is reported beside it,
  // not bounded: 1.5 degrees in one plane of four moves the residual by a
  // few per cent only (docs/calibration.md), less than a bound could tell
  // from that round-off; the stretch's rotation itself is pinned by the
  // closed-form tests (tests/unit/stretch_test.cc).
  CHECK(calibrated <= 1.10 * unperturbed);
}

// Before the fix, NLopt's line search failed at the float cost's round-off
// (it was asked for a relative change of 1e-10, which float cannot resolve)
// and the retrieval aborted: on this small paper-like scene every one of
// these ten seeds did. Now the tolerance is one float resolves and a
// round-off stop keeps the best point; the float result is double's.
TEST_CASE("float L-BFGS on noiseless data finishes for every seed and matches double") {
  for (int seed = 1; seed <= 10; ++seed) {
    CAPTURE(seed);
    const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                  {"turbulence.seed=" + std::to_string(seed), "simulation.pupil_samples = 128",
                                   "retrieval.grid = 128", "retrieval.pitch = \"32 um\""});
    const SystemSimulator sim(scene, 1);
    const std::vector<RealArray<double>> images = sim.ChannelElectrons(sim.PupilPhase(0));
    Image truth(sim.pupil_grid());
    truth.data = sim.PupilPhase(0);
    double residual[2] = {0.0, 0.0};
    for (int k = 0; k < (seed <= 3 ? 2 : 1); ++k) {  // double beside float for three seeds
      PhaseSensorOptions options;
      options.precision = k == 0 ? "float" : "double";
      options.cold.iterations = scene.retrieval.iterations;
      PhaseSensor sensor(scene, options);
      SensorPhase p;
      REQUIRE_NOTHROW(p = sensor.Retrieve(sensor.Stretch(images)));
      REQUIRE(p.finite);
      const RealArray<double> on_grid = SampleScaled(truth, sensor.grid(), 1.0);
      residual[k] = ComparePhase(p.raw, on_grid, sensor.mask(), sensor.grid()).rms_rad / (2 * M_PI);
      MESSAGE("seed ", seed, " ", options.precision, ": ", p.summary.termination, ", ", p.summary.iterations,
              " evaluations, residual ", residual[k], " waves RMS");
    }
    // Float round-off (~1e-7 per transform) moves L-BFGS's stopping point by
    // ~1e-6 waves here; 1e-4 waves is 1 % of the residual.
    if (seed <= 3) CHECK(std::abs(residual[0] - residual[1]) < 1e-4);
  }
}
