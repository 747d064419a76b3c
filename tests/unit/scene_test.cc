// Scene files: units, includes, overrides, round trip, derived layouts, optimiser.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "design/optimize.h"
#include "design/report.h"
#include "core/error.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/units.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {
std::string Source(const std::string& relative) {
  return (fs::path(NLCS_SOURCE_DIR) / relative).string();
}
}  // namespace

TEST_CASE("quantities with units come back in SI") {
  CHECK(ParseQuantity("300 mm", Dimension::kLength) == doctest::Approx(0.3));
  CHECK(ParseQuantity("633 nm", Dimension::kLength) == doctest::Approx(633e-9));
  CHECK(ParseQuantity("3.45 um", Dimension::kLength) == doctest::Approx(3.45e-6));
  CHECK(ParseQuantity("3.45µm", Dimension::kLength) == doctest::Approx(3.45e-6));
  CHECK(ParseQuantity("15 cm", Dimension::kLength) == doctest::Approx(0.15));
  CHECK(ParseQuantity(" 0.5 m ", Dimension::kLength) == doctest::Approx(0.5));
  CHECK(ParseQuantity("2 deg", Dimension::kAngle) == doctest::Approx(2 * M_PI / 180));
  CHECK(ParseQuantity("10 m/s", Dimension::kSpeed) == doctest::Approx(10));
  CHECK(ParseQuantity("1 kHz", Dimension::kFrequency) == doctest::Approx(1000));
  CHECK(ParseQuantity("1 ms", Dimension::kTime) == doctest::Approx(1e-3));
  CHECK(ParseQuantity("0.3", Dimension::kLength) == doctest::Approx(0.3));
  CHECK(ParseQuantity("-2e-3", Dimension::kLength) == doctest::Approx(-2e-3));
  CHECK_THROWS_WITH_AS(ParseQuantity("300 mmm", Dimension::kLength),
                       "'300 mmm': unknown length unit 'mmm' (use m, cm, mm, um, nm, km, in)",
                       InvalidArgument);
  CHECK_THROWS_AS(ParseQuantity("mm", Dimension::kLength), InvalidArgument);
  CHECK_THROWS_AS(ParseQuantity("inf m", Dimension::kLength), InvalidArgument);
  CHECK_THROWS_AS(ParseQuantity("2 mm", Dimension::kDimensionless), InvalidArgument);
}

TEST_CASE("formatted quantities parse back to the same double") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-12, 2);
  for (int i = 0; i < 1000; ++i) {
    const double v = std::pow(10.0, u(rng)) * (i % 2 ? 1 : -1);
    CHECK(ParseQuantity(FormatQuantity(v, Dimension::kLength), Dimension::kLength) == v);
  }
  CHECK(FormatQuantity(0.3, Dimension::kLength) == "0.3 m");
}

TEST_CASE("every shipped scene loads, and its resolved text parses back to the same scene") {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(Source("scenes"))) {
    if (entry.path().extension() != ".toml") continue;
    CAPTURE(entry.path().string());
    const Scene scene = LoadScene(entry.path().string());
    const std::string text = SceneToToml(scene);
    const Scene again = ParseSceneText(text, "resolved " + scene.name);
    // Only the header comment (which names the source) may differ.
    const auto body = [](const std::string& t) { return t.substr(t.find('\n')); };
    CHECK(body(SceneToToml(again)) == body(text));
    ++count;
  }
  CHECK(count == 5);
}

TEST_CASE("the paper's channels through the splitter-path derivation") {
  const SensorLayout layout = DeriveLayout(LoadScene(Source("scenes/paper-sim-f300.toml")));
  const double z_eff[] = {0.150, 0.2625, 0.450, 0.825};
  const double scale[] = {1.5, 1.875, 2.5, 3.75};
  REQUIRE(layout.channels.size() == 4);
  for (int i = 0; i < 4; ++i) {
    CHECK(*layout.channels[i].optics.z_eff == doctest::Approx(z_eff[i]).epsilon(1e-12));
    CHECK(*layout.channels[i].optics.scale == doctest::Approx(scale[i]).epsilon(1e-12));
    CHECK(layout.channels[i].flux_fraction == doctest::Approx(0.25));
  }
}

TEST_CASE("a cube cascade: reduced lengths, fold points, equal flux, prism fold") {
  const Scene scene = LoadScene(Source("scenes/compact-2in.toml"));
  const SensorLayout layout = DeriveLayout(scene);
  const double z[] = {0.024, 0.030, 0.036, 0.042};
  for (int i = 0; i < 4; ++i) {
    // The gaps are written to 1 nm, so z is exact to ~1e-9 m.
    CHECK(layout.channels[i].reduced_length == doctest::Approx(z[i]).epsilon(1e-7));
    CHECK(layout.channels[i].flux_fraction == doctest::Approx(0.25).epsilon(1e-12));
  }
  // Cube centres 3 mm + 4.022 mm apart; the fold 1.5 + 3 + 1.5 mm after the last cube's centre.
  CHECK(layout.channels[1].fold_x - layout.channels[0].fold_x == doctest::Approx(7.022152e-3));
  CHECK(layout.channels[3].fold_x - layout.channels[2].fold_x == doctest::Approx(6e-3));
  CHECK(layout.roi_problems.empty());
  // A prism fold puts glass (s) instead of air (s) before the detector: z4 shrinks by s (1 - 1/n).
  const Scene prism = LoadScene(Source("scenes/compact-2in.toml"), {"splitter.last_fold=\"prism\""});
  const double shrink = 3e-3 * (1 - 1 / 1.5168);
  CHECK(DeriveLayout(prism).channels[3].reduced_length == doctest::Approx(0.042 - shrink).epsilon(1e-7));
  // Unequal split ratios follow through.
  const Scene ratios = LoadScene(Source("scenes/compact-2in.toml"), {"splitter.split_ratios=[0.5, 0.5, 0.5]"});
  const SensorLayout r = DeriveLayout(ratios);
  CHECK(r.channels[0].flux_fraction == doctest::Approx(0.5));
  CHECK(r.channels[3].flux_fraction == doctest::Approx(0.125));
}

TEST_CASE("includes compose (later wins) and --set overrides win last") {
  const Scene divergent = LoadScene(Source("scenes/divergent.toml"));
  CHECK(divergent.source.wavelength == doctest::Approx(633e-9));  // from the include chain
  CHECK(*divergent.lens.focal_length == doctest::Approx(0.3));
  CHECK(divergent.splitter.channels.size() == 4);
  CHECK(divergent.splitter.channels[0].name == "z380");  // replaced the included array
  const Scene twice = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                {"lens.focal_length=\"500 mm\"", "lens.focal_length=0.4"});
  CHECK(*twice.lens.focal_length == doctest::Approx(0.4));
  const Scene bare = LoadScene(Source("scenes/paper-sim-f300.toml"), {"source.wavelength=532 nm"});
  CHECK(bare.source.wavelength == doctest::Approx(532e-9));  // unquoted text is taken as a string
}

TEST_CASE("design warnings carry numbers") {
  const DesignReport lab = MakeDesignReport(LoadScene(Source("scenes/lab-f500.toml")));
  REQUIRE(lab.warnings.size() == 3);  // 50 mm steps inside a 79 mm depth of focus
  CHECK(lab.warnings[0].find("50 mm apart, closer than the depth of focus") != std::string::npos);
  CHECK(lab.depth_of_focus == doctest::Approx(2 * 633e-9 * 250 * 250));
  const DesignReport tight = MakeDesignReport(
      LoadScene(Source("scenes/paper-sim-f300.toml"), {"design.max_scale=3"}));
  CHECK(tight.warnings.size() == 1);
  CHECK(tight.warnings[0] == "z220: |S| = 3.75 exceeds design.max_scale = 3: the image is small "
                             "and coarsely sampled");
  const DesignReport coarse = MakeDesignReport(
      LoadScene(Source("scenes/paper-sim-f300.toml"), {"detector.pixel_pitch=\"40 um\"",
                                                       "detector.size=[100, 100]"},
                RoiRule::kReport));
  // The commands that image onto the chip refuse that scene, at detector.size.
  CHECK_THROWS_WITH_AS(LoadScene(Source("scenes/paper-sim-f300.toml"),
                                 {"detector.pixel_pitch=\"40 um\"", "detector.size=[100, 100]"}),
                       doctest::Contains("--set detector.size=[100, 100]: channel 1 ROI"), SceneError);
  bool saw_coarse = false, saw_chip = false;
  for (const std::string& w : coarse.warnings) {
    saw_coarse |= w.find("coarser than the sampling limit") != std::string::npos;
    saw_chip |= w.find("leaves the 100x100 detector") != std::string::npos;
  }
  CHECK(saw_coarse);
  CHECK(saw_chip);
}

TEST_CASE("optimiser: a poor compact layout becomes feasible and smaller, impossible targets fail") {
  // Its ROIs leave the chip: design reports that rather than refusing the scene.
  const Scene poor = LoadScene(Source("tests/scenes/compact-poor.toml"), {}, RoiRule::kReport);
  const OptimizeSummary result = OptimizeSplitter(poor);
  CHECK(result.feasible);
  CHECK(result.volume_after < result.volume_before);
  for (const ConstraintMargin& m : result.margins) {
    CAPTURE(m.name);
    CHECK(m.margin >= -1e-6);
  }
  // The result really meets the targets when derived afresh.
  const SensorLayout after = DeriveLayout(result.scene);
  for (int i = 0; i < 4; ++i) {
    CHECK(*after.channels[i].optics.z_eff ==
          doctest::Approx(poor.design.target_z_eff[i]).epsilon(poor.design.target_tolerance + 1e-9));
  }
  const OptimizeSummary impossible = OptimizeSplitter(LoadScene(Source("tests/scenes/compact-impossible.toml")));
  CHECK_FALSE(impossible.feasible);
  CHECK(impossible.message.rfind("no feasible layout", 0) == 0);
  CHECK_THROWS_AS(OptimizeSplitter(LoadScene(Source("scenes/paper-sim-f300.toml"))), InvalidArgument);
}

TEST_CASE("explicit-path ROIs: one row when they fit, rows stacked when they do not") {
  // The paper's four 542-pixel ROIs fit side by side on the 2448-pixel chip.
  const SensorLayout paper = DeriveLayout(LoadScene(Source("scenes/paper-sim-f300.toml")));
  for (int i = 0; i < 4; ++i) CHECK(paper.channels[i].roi.y == paper.channels[0].roi.y);
  CHECK(paper.roi_problems.empty());
  // The lab's 870-pixel ROIs (1.1 x 870 = 957 pixels apart) fit two to a row:
  // 2 x 2, centred on the 2448 x 2048 chip, channel 1 at the lower left.
  const SensorLayout lab = DeriveLayout(LoadScene(Source("scenes/lab-f500.toml")));
  REQUIRE(lab.channels[0].roi.size == 870);
  const int x[] = {311, 1268, 311, 1268}, y[] = {111, 111, 1068, 1068};
  for (int i = 0; i < 4; ++i) {
    CHECK(lab.channels[i].roi.x == x[i]);
    CHECK(lab.channels[i].roi.y == y[i]);
  }
  CHECK(lab.roi_problems.empty());
  // On a chip 1000 pixels wide only one fits across: four rows, which leave
  // the 2048-pixel height, and design reports it.
  const SensorLayout narrow = DeriveLayout(
      LoadScene(Source("scenes/lab-f500.toml"), {"detector.size=[1000, 2048]"}, RoiRule::kReport));
  for (int i = 1; i < 4; ++i) {
    CHECK(narrow.channels[i].roi.x == narrow.channels[0].roi.x);
    CHECK(std::abs(narrow.channels[i].roi.y - narrow.channels[i - 1].roi.y - 957) <= 1);  // rounded to pixels
  }
  CHECK(!narrow.roi_problems.empty());
}
