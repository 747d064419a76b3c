// Study files and their points (sweep/study.h, issue 20): values, ranges,
// log ranges, cross and zip, seeds, and the overrides each point gets.
#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <string>

#include "sweep/study.h"
#include "test_util.h"

namespace nlcs {
namespace {

const std::string kScenes = std::string(NLCS_SOURCE_DIR) + "/tests/scenes";

// A study in a scratch folder whose scene is tests/scenes/minimal.toml.
std::string StudyFile(const test::ScratchFolder& dir, const std::string& body) {
  return dir.Write("study.toml", "[study]\nscene = \"" + kScenes + "/minimal.toml\"\n" + body);
}

TEST_CASE("a study crosses its axes, the last fastest, with the seeds fastest of all") {
  test::ScratchFolder dir("sweep-cross");
  const Study s = LoadStudy(StudyFile(
      dir,
      "seeds = [7, 9]\n"
      "[[axis]]\nkey = \"lens.focal_length\"\nvalues = [\"300 mm\", \"350 mm\"]\n"
      "[[axis]]\nkey = \"retrieval.iterations\"\nrange = {from = 10, to = 30, count = 3}\n"
      "[set]\n\"retrieval.algorithm\" = \"gs\"\n"));
  CHECK(s.command == "run");
  REQUIRE(s.axes.size() == 2);
  CHECK(s.axes[0].unit == "m");
  REQUIRE(s.axes[0].values[1].number);
  CHECK(*s.axes[0].values[1].number == doctest::Approx(0.35));  // parsed with the key's unit
  CHECK(s.axes[1].values[1].toml == "20");                      // an integer key stays an integer
  const std::vector<StudyPoint> p = ExpandPoints(s);
  REQUIRE(p.size() == 2 * 3 * 2);
  for (size_t i = 0; i < p.size(); ++i) CHECK(p[i].index == int(i));
  CHECK(p[0].seed == 7);
  CHECK(p[1].seed == 9);
  CHECK(p[1].value_index == std::vector<size_t>{0, 0});
  CHECK(p[2].value_index == std::vector<size_t>{0, 1});
  CHECK(p[6].value_index == std::vector<size_t>{1, 0});
  // [set] first, then the axes, then the seed keys.
  std::string joined;
  for (const std::string& o : p[3].overrides) joined += o + ";";
  CAPTURE(joined);
  CHECK(p[3].overrides == std::vector<std::string>{"retrieval.algorithm='gs'",
                                                   "lens.focal_length='300 mm'",
                                                   "retrieval.iterations=20", "turbulence.seed=9",
                                                   "simulation.noise_seed=9"});
}

TEST_CASE("zip takes the i-th values together, and a log range keeps powers of ten exact") {
  test::ScratchFolder dir("sweep-zip");
  const Study s = LoadStudy(StudyFile(
      dir,
      "combine = \"zip\"\nseeds = {from = 3, count = 2}\n"
      "[[axis]]\nkey = \"source.photons_per_frame\"\nlog = {from = 1e5, to = 1e9, count = 5}\n"
      "[[axis]]\nkey = \"retrieval.iterations\"\nvalues = [1, 2, 3, 4, 5]\n"));
  CHECK(s.axes[0].log);
  for (int i = 0; i < 5; ++i) CHECK(*s.axes[0].values[i].number == std::pow(10.0, 5 + i));
  CHECK(s.axes[0].values[1].toml == "1e+06");
  const auto p = ExpandPoints(s);
  REQUIRE(p.size() == 10);
  CHECK(p[4].value_index == std::vector<size_t>{2, 2});
  CHECK(p[4].seed == 3);
  CHECK(p[5].seed == 4);
}

TEST_CASE("the study hash follows what decides the results, and only that") {
  test::ScratchFolder dir("sweep-hash");
  const std::string body = "[[axis]]\nkey = \"retrieval.iterations\"\nvalues = [10, 20]\n";
  const Study a = LoadStudy(StudyFile(dir, body));
  const Study b = LoadStudy(StudyFile(dir, "# a comment changes nothing\n" + body));
  CHECK(HashText(a.canonical) == HashText(b.canonical));
  const Study c = LoadStudy(StudyFile(dir, body), {"lens.focal_length=\"310 mm\""});
  CHECK(HashText(a.canonical) != HashText(c.canonical));
  CHECK(ExpandPoints(a).size() == 2);  // no seeds: one point per value, the scene's own seeds
  CHECK(!ExpandPoints(a)[0].seed);
  CHECK(HashText("") == "cbf29ce484222325");  // FNV-1a's offset basis: the published constant
}

// Each bad study gives one line starting with the study file's file:line:column.
TEST_CASE("bad studies name file:line:column") {
  test::ScratchFolder dir("sweep-bad");
  struct Case {
    const char* body;
    const char* where;
    const char* says;
  };
  const Case cases[] = {
      {"[[axis]]\nkey = \"source.photons\"\nvalues = [1e5]\n", ":4:7",
       "axis[1]: unknown key source.photons"},
      // The scene's own suggestion.
      {"[[axis]]\nkey = \"lens.focal_lenght\"\nvalues = [1]\n", ":4:7",
       "(did you mean lens.focal_length?)"},
      {"[[axis]]\nkey = \"lens.focal_length\"\nlog = {from = 0, to = 1, count = 3}\n", ":5:7",
       "must be > 0"},
      {"[[axis]]\nkey = \"lens.focal_length\"\nvalues = []\n", ":5:10", "non-empty"},
      {"[[axis]]\nkey = \"lens.focal_length\"\nvalues = [1]\nrange = {from = 1, to = 2, count = "
       "2}\n",
       ":4:7", "exactly one of"},
      {"[[axis]]\nkey = \"lens.focal_length\"\nrange = {from = \"1 parsec\", to = 2, count = 2}\n",
       ":5:17", "unknown length unit"},
      {"command = \"fly\"\n", ":3:11", "must be \"run\", \"design\", \"loop\" or \"calibrate\""},
      {"seeds = [1, 1]\n", ":3:13", "given twice"},
      {"frames = 0\n", ":3:10", "must be >= 1"},
      {"colour = 1\n", ":3:10", "unknown key study.colour"},
      {"[set]\n\"lens.focal_lenght\" = \"1 m\"\n", ":4:", "unknown key lens.focal_lenght"},
      {"combine = \"zip\"\n[[axis]]\nkey = \"retrieval.iterations\"\nvalues = [1, 2]\n"
       "[[axis]]\nkey = \"retrieval.grid\"\nvalues = [64]\n",
       ":8:7", "zipped axes need as many"},
      {"[[axis]]\nkey = \"turbulence.seed\"\nvalues = [1]\n", ":4:7", "is a seed key"},
      {"seed_keys = [\"lens.focal_length\"]\n", ":3:14", "not an integer key"},
      // [calibrate] belongs to calibrate studies, and a calibrate study needs a DM to poke.
      {"[calibrate]\nmax_pokes = 2\n", ":3:1", "only for command = \"calibrate\""},
      {"command = \"calibrate\"\n", ":3:11", "has no [dm] to poke"},
      {"[[axis]]\nkey = \"retrieval.iterations\"\nvalues = [1\n",
       ":5:", ""},  // a TOML syntax error
  };
  for (const Case& c : cases) {
    CAPTURE(c.body);
    const std::string path = StudyFile(dir, c.body);
    const std::string m = test::MessageOf<SceneError>([&] { LoadStudy(path); });
    CAPTURE(m);
    CHECK(m.find('\n') == std::string::npos);
    CHECK(m.rfind(path + c.where, 0) == 0);
    CHECK(m.find(c.says) != std::string::npos);
  }
  // A missing study file names the file.
  const std::string missing = dir / "none.toml";
  CHECK(test::MessageOf<IoError>([&] { LoadStudy(missing); }).find(missing) != std::string::npos);
}

TEST_CASE("a calibrate study reads its [calibrate] keys and names a bad one's file:line:column") {
  test::ScratchFolder dir("sweep-calibrate");
  const std::string head =
      "[study]\nscene = \"" + kScenes + "/calib-small.toml\"\ncommand = \"calibrate\"\n";
  {
    const std::string path = dir.Write(
        "good.toml", head +
                         "frames = 4\n[calibrate]\namplitude = \"100 nm\"\nmax_pokes = 6\n"
                         "global_evaluations = 0\nlocal_evaluations = 50\n[calibrate.nominal]\n"
                         "\"lens.focal_length\" = \"500 mm\"\n");
    const Study s = LoadStudy(path);
    CHECK(s.command == "calibrate");
    CHECK(s.frames == 4);
    CHECK(s.calibration.amplitude == doctest::Approx(100e-9).epsilon(1e-12));
    CHECK(s.calibration.max_pokes == 6);
    CHECK(s.calibration.global_evaluations == 0);
    CHECK(s.calibration.local_evaluations == 50);
    CHECK(s.calibration.nominal == std::vector<std::string>{"lens.focal_length='500 mm'"});
    // The calibration's settings decide the results: another budget, another study.
    const std::string other = dir.Write(
        "other.toml", head +
                          "frames = 4\n[calibrate]\namplitude = \"100 nm\"\nmax_pokes = 6\n"
                          "global_evaluations = 0\nlocal_evaluations = 51\n[calibrate.nominal]\n"
                          "\"lens.focal_length\" = \"500 mm\"\n");
    CHECK(HashText(LoadStudy(other).canonical) != HashText(s.canonical));
    // The defaults: nlcs acquire's amplitude, nlcs calibrate's budgets, no nominal.
    const Study d = LoadStudy(dir.Write("default.toml", head));
    CHECK(d.calibration.amplitude == doctest::Approx(50e-9).epsilon(1e-12));
    CHECK(d.calibration.max_pokes == 4);
    CHECK(d.calibration.global_evaluations == 300);
    CHECK(d.calibration.local_evaluations == 2000);
    CHECK(d.calibration.nominal.empty());
  }
  struct Case {
    const char* body;
    const char* where;
    const char* says;
  };
  const Case cases[] = {
      {"[calibrate]\ncolour = 1\n", ":5:10", "unknown key calibrate.colour"},
      {"[calibrate]\namplitude = \"-5 nm\"\n", ":5:13", "calibrate.amplitude"},
      {"[calibrate]\namplitude = \"5 parsec\"\n", ":5:13", "unknown length unit"},
      {"[calibrate]\namplitude = true\n", ":5:13", "expected a number or a quantity"},
      {"[calibrate]\nmax_pokes = 0\n", ":5:13", "calibrate.max_pokes = 0: must be >= 1"},
      {"[calibrate]\nmax_pokes = 1.5\n", ":5:13", "expected an integer"},
      {"[calibrate]\nglobal_evaluations = -1\n", ":5:22", "must be >= 0"},
      {"[calibrate]\nlocal_evaluations = 0\n", ":5:21", "must be >= 1"},
      {"[calibrate]\nlocal_evaluations = 99999999\n", ":5:21", "at most 1000000"},
      {"[calibrate.nominal]\n\"lens.focal_lenght\" = \"500 mm\"\n",
       ":5:", "calibrate.nominal: unknown key lens.focal_lenght"},
      {"[calibrate.nominal]\n\"lens.focal_length\" = \"-1 mm\"\n", ":5:23", "calibrate.nominal: "},
      {"[calibrate.nominal]\nlens = {focal_length = 1}\n", ":5:8", "write the full key"},
      {"[calibrate]\nnominal = 3\n", ":5:11", "calibrate.nominal: expected a table"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.body);
    const std::string path = dir.Write("study.toml", head + c.body);
    const std::string m = test::MessageOf<SceneError>([&] { LoadStudy(path); });
    CAPTURE(m);
    CHECK(m.find('\n') == std::string::npos);
    CHECK(m.rfind(path + c.where, 0) == 0);
    CHECK(m.find(c.says) != std::string::npos);
  }
}

}  // namespace
}  // namespace nlcs
