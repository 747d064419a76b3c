// Scene files: units, includes, overrides, round trip, derived layouts, optimiser.
#include <doctest/doctest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <variant>

#include "design/optimize.h"
#include "design/report.h"
#include "core/error.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/schema.h"
#include "scene/units.h"
#include "sim/dm.h"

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

// ------------------------------------------------------------ the schema

namespace {

// The scenes shipped with nlcs and its tests (not the broken ones in bad/),
// each loaded as its command would: compact-poor.toml's ROIs leave the chip
// (the optimiser's starting point), so it loads as `nlcs design` loads it.
std::vector<fs::path> ShippedScenes() {
  std::vector<fs::path> out;
  for (const char* dir : {"scenes", "tests/scenes"}) {
    for (const auto& entry : fs::directory_iterator(Source(dir))) {
      if (entry.path().extension() == ".toml") out.push_back(entry.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Splits a markdown table row on unescaped '|', trimming each cell.
std::vector<std::string> Cells(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  for (size_t i = 1; i < line.size(); ++i) {  // past the leading '|'
    if (line[i] == '|' && line[i - 1] != '\\') {
      const size_t b = cell.find_first_not_of(' '), e = cell.find_last_not_of(' ');
      cells.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
      cell.clear();
    } else {
      cell += line[i];
    }
  }
  return cells;
}

}  // namespace

TEST_CASE("every shipped scene round-trips: parse(write(s)) == s") {
  int count = 0;
  for (const fs::path& path : ShippedScenes()) {
    CAPTURE(path.string());
    const RoiRule rule = path.filename() == "compact-poor.toml" ? RoiRule::kReport : RoiRule::kMustFit;
    const Scene scene = LoadScene(path.string(), {}, rule);
    const std::string text = SceneToToml(scene);
    Scene again = ParseSceneText(text, "resolved " + scene.name, {}, std::nullopt, rule);
    CAPTURE(text);
    CHECK(again.source_path == "resolved " + scene.name);
    again.source_path = scene.source_path;  // the one field that names where the text came from
    CHECK(again == scene);
    CHECK(SceneToToml(again) == text);
    ++count;
  }
  CHECK(count == 13);  // 5 in scenes/, 8 in tests/scenes/
}

TEST_CASE("a scene with every optional key set round-trips") {
  // Keys the shipped scenes leave at their defaults or unset, each given.
  const std::vector<std::string> sets = {
      "turbulence.outer_scale=\"25 m\"", "retrieval.pitch=\"16 um\"", "dm.dead_actuators=[3, 7]",
      "dm.registration.shift=[0.25, -0.5]", "dm.registration.rotation=\"1 deg\"",
      "dm.registration.magnification=1.01", "telescope.central_obstruction=0.3",
      "telescope.spiders=4", "telescope.spider_width=\"0.1 mm\"", "telescope.spider_angle=\"45 deg\"",
      "calibration.z_offset=[\"1 mm\", 0, 0, \"-2 mm\"]", "calibration.shift_x=[0.5, 0, 0, 0]",
      "calibration.shift_y=[0, -0.5, 0, 0]", "calibration.rotation=[0, \"1 deg\", 0, 0]",
      "calibration.pixel_scale=[1, 1.01, 1, 1]", "calibration.flux=[1, 1, 0.9, 1]",
      "design.target_z_eff=[\"0.3 m\", \"0.4 m\", \"0.6 m\", \"1 m\"]", "design.glass_choices=[1.5, 1.7]",
      "splitter.channel=[{name = \"a\", path = [{air = \"200 mm\"}], flux_fraction = 0.3}, "
      "{path = [{air = \"50 mm\"}, {glass = \"20 mm\", index = 1.5}, {air = \"180 mm\"}]}, "
      "{path = [{air = \"300 mm\"}, {mirror = 0}]}, {path = [{air = \"340 mm\"}]}]",
      "detector.roi=[{channel = 2, x = 10, y = 10, size = 100}]", "camera.driver=\"aravis\"",
      "camera.device=\"Aravis-Fake-GV01\"", "camera.pixel_format=\"Mono12\"",
      "camera.exposure=\"2 ms\"", "camera.gain=-1.5", "camera.offset_x=16", "camera.offset_y=8"};
  const Scene scene = LoadScene(Source("scenes/lab-f500.toml"), sets, RoiRule::kReport);
  REQUIRE(scene.turbulence.outer_scale.has_value());
  REQUIRE(scene.camera.gain == -1.5);
  CHECK(scene.camera.exposure == 2e-3);
  const std::string text = SceneToToml(scene);
  CAPTURE(text);
  Scene again = ParseSceneText(text, "resolved", {}, std::nullopt, RoiRule::kReport);
  again.source_path = scene.source_path;
  CHECK(again == scene);
  // A cascade with every optional key.
  Scene cascade = LoadScene(
      Source("scenes/compact-2in.toml"),
      {"splitter.split_ratios=[0.3, 0.4, 0.5]", "splitter.kinds=[\"fresnel\", \"fresnel\", \"fresnel\", \"fresnel\"]",
       "splitter.last_fold=\"prism\"", "design.min_cube_size=\"1 mm\""},
      RoiRule::kReport);
  REQUIRE(cascade.splitter.kinds.size() == 4);
  cascade.splitter.cube_sizes = {3e-3, 3.5e-3, 3e-3};  // unequal cubes
  // A relay of elements instead of the thin lens: the same lens as a segment.
  cascade.lens.focal_length.reset();
  cascade.lens.elements = {{PathSegment::Kind::kThinLens, 0.0, 1.0, 0.06, 0.0}};
  Scene cascade_again = ParseSceneText(SceneToToml(cascade), "resolved", {}, std::nullopt, RoiRule::kReport);
  cascade_again.source_path = cascade.source_path;
  CHECK(cascade_again == cascade);
}

TEST_CASE("the schema's rows are consistent with the Scene they describe") {
  const Scene defaults;
  for (const KeySpec& spec : SceneSchema()) {
    CAPTURE(spec.key);
    CHECK(&SchemaKey(spec.key) == &spec);  // keys are unique
    CHECK_FALSE(spec.doc.empty());
    if (spec.InArrayEntry()) {
      CHECK(std::holds_alternative<std::monostate>(spec.field));
      continue;
    }
    // A key is read and written by a field or by readers of its own, never neither.
    const bool has_field = !std::holds_alternative<std::monostate>(spec.field);
    CHECK((has_field || (spec.read != nullptr && spec.write != nullptr)));
    // The field's type is the row's type.
    Scene s = defaults;
    std::visit(
        [&](auto ref) {
          using Ref = decltype(ref);
          if constexpr (!std::is_same_v<Ref, std::monostate>) {
            const auto& value = ref(s);
            using T = std::decay_t<decltype(value)>;
            if constexpr (std::is_same_v<T, double> || std::is_same_v<T, std::optional<double>>) {
              CHECK(spec.type == ValueType::kQuantity);
            } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::uint64_t>) {
              CHECK(spec.type == ValueType::kInteger);
              // The range fits the field.
              CHECK(spec.int_range.min >= 0);
              if constexpr (std::is_same_v<T, int>) CHECK(spec.int_range.max <= INT32_MAX);
              if (spec.presence == Presence::kDefault) {
                CHECK(static_cast<long long>(value) >= spec.int_range.min);
                CHECK(static_cast<long long>(value) <= spec.int_range.max);
              }
            } else if constexpr (std::is_same_v<T, bool>) {
              CHECK(spec.type == ValueType::kBoolean);
            } else if constexpr (std::is_same_v<T, std::string>) {
              CHECK((spec.type == ValueType::kString || spec.type == ValueType::kChoice));
              if (spec.type == ValueType::kChoice) {
                CHECK(std::find(spec.choices.begin(), spec.choices.end(), value) != spec.choices.end());
              }
            } else if constexpr (std::is_same_v<T, std::vector<double>>) {
              CHECK(spec.type == ValueType::kQuantityList);
            } else if constexpr (std::is_same_v<T, std::vector<int>>) {
              CHECK(spec.type == ValueType::kIntegerList);
            }
            // Every default is a value the key accepts.
            if constexpr (std::is_same_v<T, double>) {
              if (spec.presence == Presence::kDefault) CHECK(spec.range.Contains(value));
            }
          }
        },
        spec.field);
  }
}

TEST_CASE("docs/scene-format.md lists every key as the schema does") {
  const std::string doc_path = Source("docs/scene-format.md");
  std::ifstream in(doc_path);
  REQUIRE(in);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  const std::vector<std::string_view> ids = SchemaDocTables();
  std::map<std::string, int> found;
  const std::string marker = "<!-- schema: ";
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].rfind(marker, 0) != 0) continue;
    const std::string id = lines[i].substr(marker.size(), lines[i].find(" -->") - marker.size());
    CAPTURE(doc_path + ":" + std::to_string(i + 1));
    CAPTURE(id);
    ++found[id];
    REQUIRE(std::find(ids.begin(), ids.end(), id) != ids.end());
    // The table follows the marker: header, separator, one row per key.
    std::vector<std::vector<std::string>> doc_rows;
    size_t j = i + 1;
    while (j < lines.size() && lines[j].empty()) ++j;
    for (; j < lines.size() && lines[j].rfind("|", 0) == 0; ++j) doc_rows.push_back(Cells(lines[j]));
    const auto expected = SchemaDocRows(id);
    // On a difference, the table as it should read (paste it over the old one).
    INFO("expected table:\n", SchemaDocMarkdown(id));
    REQUIRE(doc_rows.size() == expected.size() + 2);
    CHECK(doc_rows[0] == std::vector<std::string>(kDocColumns.begin(), kDocColumns.end()));
    for (size_t r = 0; r < expected.size(); ++r) {
      CAPTURE(r + 1);
      CHECK(doc_rows[r + 2] == std::vector<std::string>(expected[r].begin(), expected[r].end()));
    }
  }
  for (std::string_view id : ids) {
    CAPTURE(id);
    CHECK(found[std::string(id)] == 1);
  }
}

TEST_CASE("the scene's DM mask rule agrees with the DM model") {
  // DmActiveActuatorCount (scene/layout.h) bounds dm.dead_actuators at load;
  // the DM model must number the same actuators.
  for (const char* mask : {"square", "square-minus-corners", "circle"}) {
    for (int n : {2, 3, 4, 5, 6, 7, 11, 12, 13, 32, 33}) {
      DmConfig dm;
      dm.enabled = true;
      dm.actuators_across = n;
      dm.pitch = 1e-3;
      dm.mask = mask;
      CAPTURE(mask);
      CAPTURE(n);
      const DeformableMirror model(dm, Grid::Square(32, 1e-4), 3e-3);
      CHECK(DmActiveActuatorCount(dm) == model.num_actuators());
    }
  }
}

TEST_CASE("includes: a diamond composes the shared file once, a 64 x 64 x 64 tree is linear") {
  const fs::path dir = fs::temp_directory_path() / ("nlcs-scene-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  struct Cleanup {
    fs::path p;
    ~Cleanup() { fs::remove_all(p); }
  } cleanup{dir};
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
  };
  const std::string minimal = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/minimal.toml";
  // base sets the wavelength; left overrides it; right includes base again.
  // Composed once, base's value does not come back after left's.
  write("base.toml", "include = [\"" + minimal + "\"]\n[source]\nwavelength = \"500 nm\"\n");
  write("left.toml", "include = [\"base.toml\"]\n[source]\nwavelength = \"600 nm\"\n");
  write("right.toml", "include = [\"base.toml\"]\n");
  write("top.toml", "include = [\"left.toml\", \"right.toml\", \"left.toml\"]\n");
  CHECK(LoadScene((dir / "top.toml").string()).source.wavelength == doctest::Approx(600e-9));
  // 64 includes of 64 includes of 64 files: 262144 compositions if each were
  // composed every time, 193 files composed once.
  std::string level3 = "include = [";
  for (int k = 0; k < 64; ++k) {
    write("c" + std::to_string(k) + ".toml", "[source]\nphotons_per_frame = " + std::to_string(k + 1) + "\n");
    level3 += (k ? ", \"c" : "\"c") + std::to_string(k) + ".toml\"";
  }
  level3 += "]\n";
  std::string level2 = "include = [";
  for (int k = 0; k < 64; ++k) {
    write("b" + std::to_string(k) + ".toml", level3);
    level2 += (k ? ", \"b" : "\"b") + std::to_string(k) + ".toml\"";
  }
  std::string level1 = "include = [";
  for (int k = 0; k < 64; ++k) {
    write("a" + std::to_string(k) + ".toml", level2 + "]\n");
    level1 += (k ? ", \"a" : "\"a") + std::to_string(k) + ".toml\"";
  }
  // The tree's top is the minimal scene, with the includes composed first.
  std::ifstream in(minimal);
  const std::string scene((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  write("tree.toml", level1 + "]\n" + scene);
  CHECK(LoadScene((dir / "tree.toml").string()).source.photons_per_frame == 64);  // the last composed wins
}

TEST_CASE("scene text held in memory cannot include files unless asked to") {
  const std::string minimal = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/minimal.toml";
  const std::string text = "include = [\"" + minimal + "\"]\n";
  CHECK_THROWS_WITH_AS(ParseSceneText(text, "run.h5:/entry/scene"),
                       doctest::Contains("run.h5:/entry/scene:1:11: include = "), SceneError);
  CHECK_THROWS_WITH_AS(ParseSceneText(text, "run.h5:/entry/scene"),
                       doctest::Contains("cannot include files (a stored scene is self-contained)"),
                       SceneError);
  CHECK(ParseSceneText(text, "rewritten.toml", {}, std::string(NLCS_SOURCE_DIR)).source.wavelength ==
        doctest::Approx(633e-9));
}
