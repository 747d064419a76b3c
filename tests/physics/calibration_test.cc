// Calibration fit (calib/fit.h): simulated pokes from a perturbed "built"
// sensor, fitted from the drawing's scene.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "calib/fit.h"
#include "calib/simulated_pokes.h"
#include "calib/scene_update.h"
#include "sensor/sensor.h"
#include "retrieval/stretch.h"
#include "scene/parse.h"
#include "sim/system.h"

namespace nlcs {
namespace {

const std::string kScene = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/calib-small.toml";

// Push-pull pokes of `actuators` at `amplitude` (m of surface) on a flat DM,
// each the mean of `frames` noisy frames from the truth scene's simulator;
// images in electrons above bias, as LoadPokeSet gives them.
PokeSet NoisyPushPull(const Scene& truth, const std::vector<int>& actuators, double amplitude,
                      int frames, std::uint64_t seed, std::vector<Roi>* rois) {
  const SystemSimulator sim(truth, 1);
  const PokeSet set = SimulatePokes(sim, PushPullPatterns(sim.dm()->num_actuators(), actuators), amplitude,
                                    "pushpull", {frames, seed});
  rois->clear();
  for (const ChannelLayout& ch : sim.layout().channels) rois->push_back(ch.roi);
  return set;
}

}  // namespace

// One built sensor (seeded): perturb the drawing, simulate noisy pokes, fit.
static void CheckCalibrationRecovers(std::uint64_t seed) {
  const Scene nominal = LoadScene(kScene);
  const double f0 = *nominal.lens.focal_length;
  {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Scene truth = nominal;
    truth.lens.focal_length = f0 * (1.0 + 0.03 * u(rng));  // f within +-3 %
    truth.calibration.z_offset.clear();
    for (int c = 0; c < 4; ++c) truth.calibration.z_offset.push_back(5e-3 * u(rng));  // +-5 mm
    for (int c = 0; c < 4; ++c) {
      truth.calibration.shift_x.push_back(1.5 * u(rng));  // pixels
      truth.calibration.shift_y.push_back(1.5 * u(rng));
    }
    truth.dm.registration.shift_x = 0.3 * u(rng);  // actuator pitches
    truth.dm.registration.shift_y = 0.3 * u(rng);
    truth.dm.registration.rotation = 1.0 * M_PI / 180 * u(rng);
    truth.dm.registration.magnification = 1.0 + 0.02 * u(rng);
    truth.detector.rois.clear();  // the ROIs follow the built sensor's layout

    std::vector<Roi> rois;
    // Pokes at 100 nm of surface (0.3 rad of phase): well inside the linear
    // regime, yet each poke changes its pixels by many noise sigmas.
    const PokeSet pokes = NoisyPushPull(truth, {7, 10, 14, 17, 21, 24}, 100e-9, 4, seed, &rois);

    CalibrationFitOptions options;
    options.max_pokes = 8;
    options.frames_per_poke = 4;
    options.seed = seed;
    options.fit_rotation = false;  // the simulator's truth has no channel rotation
    const CalibrationSummary s = FitCalibration(nominal, pokes, rois, options);
    MESSAGE(CalibrationReport(s));

    const double f_fit = s.Get("focal_length").value;
    CHECK(std::abs(f_fit / *truth.lens.focal_length - 1.0) < 0.002);  // issue 6: f within 0.2 %
    CHECK(std::abs(f_fit - *truth.lens.focal_length) < 3 * s.Get("focal_length").sigma);
    for (int c = 0; c < 4; ++c) {
      const FitParameter& z = s.Get("z_offset[" + std::to_string(c + 1) + "]");
      const double err = z.value - truth.calibration.z_offset[c];
      CAPTURE(c);
      CHECK(std::abs(err) < 0.1e-3);           // issue 6: every z_i within 0.1 mm
      CHECK(std::abs(err) < 3 * z.sigma);      // the 3-sigma interval covers the truth
    }
    // Issue 6 item 2: registration within 0.05 actuator pitch and 0.2 degree.
    CHECK(std::abs(s.Get("dm.shift_x").value - truth.dm.registration.shift_x) < 0.05);
    CHECK(std::abs(s.Get("dm.shift_y").value - truth.dm.registration.shift_y) < 0.05);
    CHECK(std::abs(s.Get("dm.rotation").value - truth.dm.registration.rotation) < 0.2 * M_PI / 180);
    CHECK(std::abs(s.Get("dm.magnification").value - truth.dm.registration.magnification) < 0.005);
    double worst_z = 0.0, worst_sigma = 0.0;
    for (int c = 0; c < 4; ++c) {
      const FitParameter& z = s.Get("z_offset[" + std::to_string(c + 1) + "]");
      worst_z = std::max(worst_z, std::abs(z.value - truth.calibration.z_offset[c]));
      worst_sigma = std::max(worst_sigma, z.sigma);
    }
    MESSAGE("summary seed ", seed, ": f error ", (f_fit / *truth.lens.focal_length - 1.0) * 100,
            " %, worst z error ", worst_z * 1e6, " um, z sigma <= ", worst_sigma * 1e6,
            " um, dm shift error ",
            std::hypot(s.Get("dm.shift_x").value - truth.dm.registration.shift_x,
                       s.Get("dm.shift_y").value - truth.dm.registration.shift_y),
            " pitch, dm rotation error ",
            (s.Get("dm.rotation").value - truth.dm.registration.rotation) * 180 / M_PI,
            " deg, reduced chi2 ", s.reduced_chi2, ", ", s.seconds, " s");
    // Noise-limited: the model matches the data to the noise.
    CHECK(s.reduced_chi2 < 1.2);
    // The nominal and fitted chi^2 are the same quantity (same weights,
    // pixels, pokes): the fit is better than the drawing by far.
    CHECK(s.initial_chi2 > s.final_chi2);
    CHECK(s.initial_reduced_chi2 == doctest::Approx(s.initial_chi2 / s.degrees_of_freedom));
    REQUIRE(s.channels.size() == 4);
    double pixels = 0.0, channel_sum = 0.0;
    for (const ChannelMisfit& m : s.channels) {
      pixels += m.pixels;
      channel_sum += m.final_chi2;
      CHECK(m.final_chi2 < m.initial_chi2);
      CHECK(m.residual_rms < m.signal_rms);
    }
    CHECK(channel_sum == doctest::Approx(s.final_chi2).epsilon(1e-9));
    long long fitted = 0;  // parameters and fluxes
    for (const FitParameter& p : s.parameters) fitted += p.fitted ? 1 : 0;
    CHECK(pixels == s.degrees_of_freedom + fitted);
    // The registration's 3-sigma intervals cover the truth too.
    CHECK(std::abs(s.Get("dm.shift_x").value - truth.dm.registration.shift_x) < 3 * s.Get("dm.shift_x").sigma);
    CHECK(std::abs(s.Get("dm.shift_y").value - truth.dm.registration.shift_y) < 3 * s.Get("dm.shift_y").sigma);
    CHECK(std::abs(s.Get("dm.rotation").value - truth.dm.registration.rotation) < 3 * s.Get("dm.rotation").sigma);
    CHECK(std::abs(s.Get("dm.magnification").value - truth.dm.registration.magnification) <
          3 * s.Get("dm.magnification").sigma);
  }
}

// A short local fit started near a built sensor (f 0.5 % long, planes a
// few tenths of a mm off, the DM shifted by 0.05 pitch), for the
// uncertainties' scaling and the progress reports.
static CalibrationSummary NearFit(int frames, int pokes, std::vector<Progress>* reports = nullptr,
                                  int model_binning = 0, int model_oversample = 0,
                                  const ProgressSink& sink = {}) {
  const Scene nominal = LoadScene(kScene);
  Scene truth = nominal;
  truth.lens.focal_length = *nominal.lens.focal_length * 1.005;
  truth.calibration.z_offset = {0.3e-3, -0.2e-3, 0.4e-3, -0.1e-3};
  truth.dm.registration.shift_x = 0.05;
  truth.detector.rois.clear();
  std::vector<Roi> rois;
  const PokeSet set = NoisyPushPull(truth, {7, 10, 14, 17}, 100e-9, frames, 5, &rois);
  CalibrationFitOptions options;
  options.max_pokes = pokes;
  options.frames_per_poke = frames;
  options.global_evaluations = 0;
  options.local_evaluations = 150;
  options.fit_rotation = false;
  options.fit_shift = false;
  options.model_binning = model_binning;
  options.model_oversample = model_oversample;
  if (reports) options.progress = [reports](const Progress& p) { reports->push_back(p); };
  if (sink) options.progress = sink;
  return FitCalibration(nominal, set, rois, options);
}

TEST_CASE("calibration uncertainties shrink as 1/sqrt(frames) and with more pokes") {
  const CalibrationSummary one = NearFit(1, 4), sixteen = NearFit(16, 4), two_pokes = NearFit(16, 2);
  MESSAGE(CalibrationReport(sixteen));
  // Noise variance of a mean of N frames falls as 1/N, so each sigma as
  // 1/sqrt(N): 4x from 1 to 16 frames; 3.2-5 allows for the chi^2/dof
  // scaling (within a few % of 1) and the optimum moving with the noise.
  for (const char* name : {"focal_length", "z_offset[1]", "z_offset[4]", "dm.shift_x", "dm.magnification"}) {
    CAPTURE(name);
    const double ratio = one.Get(name).sigma / sixteen.Get(name).sigma;
    CHECK(ratio > 3.2);
    CHECK(ratio < 5.0);
  }
  // Twice the pokes, twice the information on the registration (the flat
  // says nothing about it): its sigmas fall by about sqrt(2); > 1.2 is well
  // clear of "no change".
  for (const char* name : {"dm.shift_x", "dm.shift_y", "dm.rotation"}) {
    CAPTURE(name);
    CHECK(two_pokes.Get(name).sigma / sixteen.Get(name).sigma > 1.2);
  }
}

TEST_CASE("calibration reports progress once per model evaluation with honest totals") {
  std::vector<Progress> reports;
  const CalibrationSummary s = NearFit(4, 2, &reports);
  REQUIRE(!reports.empty());
  int local_reports = 0;
  std::string stage;
  long last = -1;
  for (const Progress& p : reports) {
    if (p.stage != stage) {
      stage = p.stage;
      last = -1;
      CHECK(p.done == 0);
    }
    CAPTURE(p.stage);
    CHECK(p.done >= last);            // a count never runs back
    CHECK(p.done <= p.total);         // and never past its total
    last = p.done;
    if (p.stage == "calibrate: local" && p.done > 0) ++local_reports;
  }
  CHECK(local_reports >= s.local_evaluations);  // at least once per evaluation
  // Every stage ends at its total (a stage that converges early says so).
  CHECK(reports.back().stage == "calibrate: uncertainties");
  CHECK(reports.back().done == reports.back().total);
  CHECK(reports.back().detail.find("best chi2/dof") != std::string::npos);
}

// What Ctrl-C from Python does (its progress sink throws): the fit stops
// within the evaluation whose report threw, NLopt force-stopped, and the
// exception leaves FitCalibration as thrown.
TEST_CASE("a progress sink that throws stops the fit within that evaluation") {
  struct Stop {};
  std::vector<Progress> after;  // reports once the sink has thrown
  bool thrown = false;
  const ProgressSink sink = [&](const Progress& p) {
    if (thrown) after.push_back(p);
    if (p.stage == "calibrate: local" && p.done == 5 && !thrown) {
      thrown = true;
      throw Stop{};
    }
  };
  CHECK_THROWS_AS(NearFit(4, 2, nullptr, 0, 0, sink), Stop);
  CHECK(thrown);
  CHECK(after.empty());  // no further model evaluation reported (each reports once)
}

TEST_CASE("a binned model fits binned data: 2 x 2 camera pixels per model pixel") {
  // The small scene's 20 um pixels binned to 40 um, each integrated by 2 x 2
  // model sub-samples of 20 um (one sample per camera pixel, as the truth
  // was simulated; a single 40 um sample would alias the 32 um Nyquist
  // pitch of the intensity): the fit must land as well as unbinned (issue
  // targets: z within 0.1 mm, f within 0.2 %) and fit to the noise. This
  // checks the binned geometry (the axis kept in place) and noise model.
  const CalibrationSummary s = NearFit(4, 4, nullptr, 2, 2);
  MESSAGE(CalibrationReport(s));
  CHECK(s.binning == 2);
  CHECK(std::abs(s.Get("focal_length").value / (0.5 * 1.005) - 1.0) < 0.002);
  const double truth_z[4] = {0.3e-3, -0.2e-3, 0.4e-3, -0.1e-3};
  for (int c = 0; c < 4; ++c) {
    CAPTURE(c);
    CHECK(std::abs(s.Get("z_offset[" + std::to_string(c + 1) + "]").value - truth_z[c]) < 0.1e-3);
  }
  CHECK(s.reduced_chi2 < 1.2);
  CHECK(s.channels[0].pixels == 5 * 46 * 46);  // the flat and 4 pokes of 46^2 model pixels (92-pixel ROIs)
}

// Three seeds, each a different built sensor and noise draw (separate cases
// so CTest runs them in parallel). Under the sanitizers one seed checks the
// code paths; the statistics need all three.
TEST_CASE("calibration recovers plane distances, focal length and DM registration, seed 11") {
  CheckCalibrationRecovers(11);
}
#ifndef NLCS_SANITIZED
TEST_CASE("calibration recovers plane distances, focal length and DM registration, seed 12") {
  CheckCalibrationRecovers(12);
}
TEST_CASE("calibration recovers plane distances, focal length and DM registration, seed 13") {
  CheckCalibrationRecovers(13);
}
#endif

TEST_CASE("calibrated scene text keeps comments and reads back the fitted values") {
  const std::string text =
      "# my lab sensor\nname = \"t\"\n[source]\nwavelength = \"633 nm\"  # HeNe\n"
      "[telescope]\ndiameter = \"2 mm\"\n[relay]\nbeam_diameter = \"2 mm\"\n"
      "[lens]\nfocal_length = \"500 mm\"   # as drawn\n[splitter]\nlayout = \"explicit\"\n"
      "[[splitter.channel]]\npath = [{air = \"200 mm\"}]\n[[splitter.channel]]\npath = [{air = \"250 mm\"}]\n"
      "[detector]\npixel_pitch = \"20 um\"\nsize = [480, 120]\n[calibration]\nflux = [1, 1]\n";
  Scene s = ParseSceneText(text, "t.toml");
  s.lens.focal_length = 0.4987;
  s.calibration.z_offset = {1e-3, -2e-3};
  s.calibration.shift_x = {0.5, -0.25};
  s.calibration.flux = {0.98, 1.01};
  s.detector.rois = {{1, 10, 10, 100}, {2, 200, 10, 100}};
  const std::string out = UpdateSceneText(text, "t.toml", ".", s, "calibrated in a test",
                                          {{"focal_length", 2.5e-6}, {"z_offset[1]", 3.1e-6},
                                           {"z_offset[2]", 4.2e-6}, {"shift_x[2]", 0.012}});
  CHECK(out.find("# my lab sensor") != std::string::npos);
  CHECK(out.find("# as drawn") != std::string::npos);
  CHECK(out.find("# HeNe") != std::string::npos);
  // Each fitted value's 1-sigma as a comment on its line; unfitted ones "held".
  CHECK(out.find("# as drawn  (calibrated, 1-sigma 2.5 um)") != std::string::npos);
  CHECK(out.find("1-sigma [3.1 um, 4.2 um]") != std::string::npos);
  CHECK(out.find("1-sigma [held, 0.012]") != std::string::npos);
  const Scene back = ParseSceneText(out, "t.toml");
  CHECK(*back.lens.focal_length == doctest::Approx(0.4987).epsilon(1e-12));
  REQUIRE(back.calibration.z_offset.size() == 2);
  CHECK(back.calibration.z_offset[1] == doctest::Approx(-2e-3).epsilon(1e-12));
  CHECK(back.calibration.flux[0] == doctest::Approx(0.98));
  REQUIRE(back.detector.rois.size() == 2);
  CHECK(back.detector.rois[1].x == 200);
}

TEST_CASE("DM registration moves the actuators: shift, rotation and magnification") {
  Scene s = LoadScene(kScene);
  const SystemSimulator plain(s, 1);
  s.dm.registration = {0.5, 0.0, M_PI / 2, 1.0};
  const SystemSimulator moved(s, 1);
  const auto& p0 = plain.dm()->actuator_positions();
  const auto& p1 = moved.dm()->actuator_positions();
  const double pitch = p0[1].first - p0[0].first;  // neighbours along x
  // Rotated by 90 degrees then shifted by half a pitch along x.
  for (size_t k = 0; k < p0.size(); ++k) {
    CHECK(p1[k].first == doctest::Approx(-p0[k].second + 0.5 * pitch).epsilon(1e-12));
    CHECK(p1[k].second == doctest::Approx(p0[k].first).epsilon(1e-12));
  }
  // The rotated (non-separable) surface equals the sum of single influences.
  Eigen::VectorXd c = Eigen::VectorXd::Zero(moved.dm()->num_actuators());
  c(3) = 1e-7;
  c(20) = -2e-7;
  const RealArray<double> surface = moved.dm()->SurfaceOf(c);
  const Eigen::MatrixXd a = moved.dm()->InfluenceMatrix();
  const Eigen::VectorXd expect = a * c;
  int row = 0;
  double worst = 0.0;
  const RealArray<double>& mask = moved.dm()->pupil_mask();
  for (Eigen::Index i = 0; i < mask.rows(); ++i) {
    for (Eigen::Index j = 0; j < mask.cols(); ++j) {
      if (mask(i, j) == 0.0) continue;
      worst = std::max(worst, std::abs(surface(i, j) - expect(row++)));
    }
  }
  CHECK(worst < 1e-20);  // the same sums in another order: round-off of 1e-7 m values
}

TEST_CASE("the stretch puts a calibrated axis shift and pixel scale back on the axis") {
  // A Gaussian spot (sigma 2 px) whose axis sits 3 px right of and 2 px below
  // the ROI centre; pitch 10 um, the calibration says pixel_scale 1.25.
  const int n = 64;
  const double pitch = 10e-6;
  RealArray<double> image(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      image(i, j) = std::exp(-(std::pow(j - n / 2 - 3.0, 2) + std::pow(i - n / 2 + 2.0, 2)) / 8.0);
    }
  }
  // The scene's sensor (its pixels halved, the chip doubled to hold the ROIs) gives the geometry.
  const Scene scene = LoadScene(kScene, {"detector.pixel_pitch = \"10 um\"", "detector.size = [960, 240]",
                                         "calibration.shift_x = [3, 0, 0, 0]",
                                         "calibration.shift_y = [-2, 0, 0, 0]",
                                         "calibration.pixel_scale = [1.25, 1, 1, 1]"});
  const Sensor sensor(scene);
  const SensorChannel& ch = sensor.channels()[0];
  CHECK(ch.pixel_pitch == doctest::Approx(pitch / 1.25));
  const Grid grid = Grid::Square(128, 4e-6);
  const RealArray<double> out = ResampleFlux(image, ch.pixel_pitch, grid, 1.0, ch.axis_x, ch.axis_y);
  double sum = 0, sx = 0, sy = 0;
  for (int i = 0; i < grid.ny; ++i) {
    for (int j = 0; j < grid.nx; ++j) {
      sum += out(i, j);
      sx += out(i, j) * grid.X(j);
      sy += out(i, j) * grid.Y(i);
    }
  }
  // Box-overlap resampling keeps the centroid exactly; 1 nm is round-off.
  CHECK(std::abs(sx / sum) < 1e-9);
  CHECK(std::abs(sy / sum) < 1e-9);
  // Flux is conserved: the cells' electrons add up to the image's.
  CHECK(sum * grid.CellArea() == doctest::Approx(image.sum()).epsilon(1e-9));
}

}  // namespace nlcs
