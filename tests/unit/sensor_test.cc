// The sensor layer (sensor/sensor.h) on a small lab-like scene: what it
// derives once from the scene, how it turns channel images into planes, and
// what it refuses instead of retrieving a wrong answer from noise or NaN.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <random>

#include "core/error.h"
#include "optics/aperture.h"
#include "scene/detector.h"
#include "scene/parse.h"
#include "scene/pupil.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// tests/scenes/calib-small.toml: 4 channels of 20 um pixels, a 64^2 grid at 64 um.
Scene Small(const std::vector<std::string>& overrides = {}) {
  return LoadScene(Source("tests/scenes/calib-small.toml"), overrides);
}

}  // namespace

TEST_CASE("the sensor derives its channels' calibrated geometry, grid and pupil once from the scene") {
  const Scene scene = Small({"calibration.shift_x = [0.5, 0, 0, -1]", "calibration.shift_y = [0, 2, 0, 0]",
                             "calibration.rotation = [0, 0, \"1 deg\", 0]", "calibration.pixel_scale = [1, 1.01, 1, 1]",
                             "calibration.flux = [1, 1, 0.5, 1]"});
  const Sensor sensor(scene);
  REQUIRE(sensor.channels().size() == 4);
  const std::vector<SensorChannel>& c = sensor.channels();
  CHECK(c[0].axis_x == 0.5);
  CHECK(c[3].axis_x == -1.0);
  CHECK(c[1].axis_y == 2.0);
  CHECK(c[2].rotation == doctest::Approx(M_PI / 180).epsilon(1e-12));
  CHECK(c[1].pixel_pitch == doctest::Approx(20e-6 / 1.01).epsilon(1e-12));
  CHECK(c[2].expected_share == doctest::Approx(0.25 * 0.5).epsilon(1e-12));
  CHECK(sensor.layout().channels[1].optics.z_eff == c[1].z_eff);
  CHECK(sensor.grid().nx == 64);
  CHECK(sensor.grid().dx == doctest::Approx(64e-6));
  CHECK((sensor.pupil() - TelescopePupil(scene.telescope, scene.relay.beam_diameter, sensor.grid())).abs().maxCoeff() == 0.0);
  CHECK((sensor.mask() - PupilMask(sensor.pupil())).abs().maxCoeff() == 0.0);
  CHECK(sensor.saturation() == SaturationElectrons(scene.detector));
  const std::vector<RealtimeChannel> rt = sensor.RealtimeChannels();
  CHECK(rt[2].rotation == c[2].rotation);
  CHECK(rt[1].pixel_pitch == c[1].pixel_pitch);
}

TEST_CASE("a channel the scene sends no light is refused with one line naming it") {
  Scene scene = Small();
  scene.splitter.channels[0].flux_fraction = 1.0;  // the other three get the rest: nothing
  try {
    Sensor{scene};
    FAIL("a channel without light was accepted");
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    CHECK(m.find("channel z250: the scene sends it no light") == 0);
    CHECK(m.find('\n') == std::string::npos);
  }
}

TEST_CASE("images of noise, NaN or the wrong size are refused, naming the channel, and NaN never reaches the real-time path") {
  const Scene scene = Small();
  const SystemSimulator sim(scene, 1);
  const Sensor sensor(scene);
  const std::vector<RealArray<double>> lit = sim.ChannelElectrons(sim.PupilPhase(0));
  REQUIRE_NOTHROW(sensor.Stretch(lit));
  // Channel z300 dark: read noise (2.4 e-, seeded) about the bias only.
  std::vector<RealArray<double>> dark = lit;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> read(0.0, scene.detector.read_noise);
  for (Eigen::Index k = 0; k < dark[2].size(); ++k) dark[2].data()[k] = read(rng);
  CHECK_THROWS_WITH_AS(sensor.Stretch(dark), doctest::Contains("channel z300: the image holds no light above the "
                                                               "detector noise"),
                       InvalidArgument);
  std::vector<RealArray<double>> nan = lit;
  nan[1](3, 4) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH_AS(sensor.Stretch(nan), "channel z250: image holds NaN or infinite pixels", InvalidArgument);
  std::vector<RealArray<double>> small = lit;
  small[3] = RealArray<double>::Ones(10, 10);
  CHECK_THROWS_WITH_AS(sensor.Stretch(small), doctest::Contains("channel z350: image is 10x10 pixels"), InvalidArgument);
  CHECK_THROWS_AS(sensor.Stretch({lit[0]}), InvalidArgument);

  RealtimeInput input(sensor);
  const float* const* images = input.Convert(lit);
  REQUIRE(images != nullptr);
  CHECK(images[1][7] == static_cast<float>(lit[1].data()[7] - sensor.dark_electrons()));
  CHECK(input.Convert(nan) == nullptr);
}

TEST_CASE("a channel holding far less of the light than the scene expects draws a warning") {
  const Scene scene = Small();
  const SystemSimulator sim(scene, 1);
  const Sensor sensor(scene);
  std::vector<RealArray<double>> images = sim.ChannelElectrons(sim.PupilPhase(0));
  // (This small scene also loses 1.6 % of z350's light off its 4.1 mm grid: PlaneWarnings says so.)
  std::vector<std::string> base;
  sensor.Stretch(images, &base);
  for (const std::string& w : base) CHECK(w.find("of the measured light") == std::string::npos);
  images[1] *= 0.2;  // z250 holds a fifth of its share: 1/16 of the light, not 1/4
  std::vector<std::string> warnings;
  sensor.Stretch(images, &warnings);
  REQUIRE(warnings.size() == base.size() + 1);
  // 0.25 x 0.2 / (0.75 + 0.05) = 6.25 % (to the ROIs' slightly different losses).
  CHECK(warnings.back().find("channel z250: holds 6.") == 0);
  CHECK(warnings.back().find(" % of the measured light where the scene expects 25.0 % (flux_fraction x "
                         "calibration.flux)") != std::string::npos);
}

TEST_CASE("dark frames and bias: the sensor removes the mean dark signal unless a dark frame already has") {
  const Scene scene = Small({"detector.dark_current = 5000", "detector.exposure = \"2 ms\""});  // 10 e- of dark
  const SystemSimulator sim(scene, 1);
  const Sensor sensor(scene);
  CHECK(sensor.dark_electrons() == doctest::Approx(10.0));
  const std::vector<RealArray<double>> signal = sim.ChannelElectrons(sim.PupilPhase(0));
  std::vector<RealArray<double>> above_bias = signal;
  for (RealArray<double>& image : above_bias) image += 10.0;
  const std::vector<MeasuredChannel> a = sensor.Measure(above_bias);
  const std::vector<MeasuredChannel> b = sensor.Measure(signal, DarkSignal::kRemoved);
  CHECK((a[2].electrons - b[2].electrons).abs().maxCoeff() < 1e-9);
  // A whole frame in ADU, cut at the ROIs, is the same after ADU -> electrons.
  RealArray<double> frame = sim.DetectorElectrons(above_bias);
  const RealArray<double> adu = frame.unaryExpr([&](double e) { return ElectronsToAdu(e, scene.detector); });
  const std::vector<RealArray<double>> cut = sensor.CutChannels(sensor.Electrons(adu));
  CHECK((cut[3] - above_bias[3]).abs().maxCoeff() < 1e-9);
  CHECK_THROWS_AS(sensor.CutChannels(RealArray<double>::Zero(3, 3)), InvalidArgument);
}

TEST_CASE("the phase sensor's options are validated with the field named") {
  PhaseSensorOptions o;
  o.precision = "half";
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieve precision = \"half\": must be \"double\" or \"float\"", InvalidArgument);
  o = PhaseSensorOptions{};
  o.unwrap = "magic";
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieve unwrap = \"magic\": must be \"reliability\" or \"least-squares\"",
                       InvalidArgument);
}
