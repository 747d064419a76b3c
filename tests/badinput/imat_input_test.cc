// Interaction matrices refuse bad input with a clear message before any
// (slow) retrieval: mismatched actuator or channel counts, incomplete or
// dependent pattern sets, singular matrices, bad options, bad files.
#include <doctest/doctest.h>

#include <filesystem>
#include <string>

#include "calib/imat.h"
#include "calib/simulated_pokes.h"
#include "io/h5.h"
#include "io/imat.h"
#include "core/error.h"
#include "scene/layout.h"
#include "scene/parse.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

const Scene& SmallScene() {
  static const Scene scene = LoadScene(Source("tests/scenes/imat-small.toml"));
  return scene;
}

constexpr int kActuators = 32;  // 6 x 6 minus the corners

// Push-pull patterns with blank images of the right sizes: valid in shape.
PokeSet Blank(int actuators = kActuators) {
  const SensorLayout layout = DeriveLayout(SmallScene());
  PokeSet s;
  s.pattern = "pushpull";
  s.amplitude = 25e-9;
  s.patterns = PushPullPatterns(actuators);
  s.commands = s.amplitude * s.patterns;
  for (Eigen::Index p = 0; p < s.patterns.rows(); ++p) {
    std::vector<RealArray<double>> images;
    for (const ChannelLayout& ch : layout.channels) {
      images.push_back(RealArray<double>::Zero(ch.roi.size, ch.roi.size));
    }
    s.images.push_back(images);
  }
  return s;
}

void RemoveRows(PokeSet* s, Eigen::Index first, Eigen::Index count) {
  const Eigen::Index n = s->patterns.rows() - first - count;
  s->patterns.middleRows(first, n) = s->patterns.bottomRows(n).eval();
  s->patterns.conservativeResize(s->patterns.rows() - count, Eigen::NoChange);
  s->commands.middleRows(first, n) = s->commands.bottomRows(n).eval();
  s->commands.conservativeResize(s->commands.rows() - count, Eigen::NoChange);
  s->images.erase(s->images.begin() + first, s->images.begin() + first + count);
}

}  // namespace

TEST_CASE("imat refuses pokes for another actuator count") {
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(Blank(30), SmallScene()),
                       doctest::Contains("but the scene's DM has 32 active actuators"), InvalidArgument);
}

TEST_CASE("imat refuses an incomplete set and names the actuator left out") {
  PokeSet s = Blank();
  RemoveRows(&s, 1 + 2 * 5, 2);  // actuator 5 never poked
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("leave actuator 5 undetermined"), InvalidArgument);
  PokeSet few = Blank();
  RemoveRows(&few, 20, few.patterns.rows() - 20);
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(few, SmallScene()),
                       doctest::Contains("20 pokes cannot determine 32 actuators"), InvalidArgument);
}

TEST_CASE("imat refuses linearly dependent patterns") {
  PokeSet s = Blank();
  // Actuators 3 and 4 always poked together: only their sum is measured.
  for (Eigen::Index p = 0; p < s.patterns.rows(); ++p) {
    if (s.patterns(p, 3) != 0.0) s.patterns(p, 4) = s.patterns(p, 3);
    else if (s.patterns(p, 4) != 0.0) s.patterns(p, 3) = s.patterns(p, 4);
  }
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("leave actuators 3, 4 undetermined"), InvalidArgument);
}

TEST_CASE("imat refuses mismatched images, a missing flat, a bad amplitude, a scene without DM") {
  PokeSet s = Blank();
  s.images[7].pop_back();
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("poke 7 has 3 channel images, the scene 4 channels"), InvalidArgument);
  s = Blank();
  s.images[3][1] = RealArray<double>::Zero(10, 10);
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("poke 3, channel z250: image is 10x10 pixels"), InvalidArgument);
  s = Blank();
  s.patterns.row(0).setConstant(1.0);
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("poke 0 must be the flat"), InvalidArgument);
  s = Blank();
  s.amplitude = 0.0;
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("amplitude = 0 m: must be finite and > 0"), InvalidArgument);
  s = Blank();
  s.images.pop_back();
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(s, SmallScene()),
                       doctest::Contains("64 images but 65 commands"), InvalidArgument);
  Scene no_dm = SmallScene();
  no_dm.dm.enabled = false;
  CHECK_THROWS_WITH_AS(MeasureInteractionMatrices(Blank(), no_dm), doctest::Contains("has no [dm]"),
                       InvalidArgument);
}

TEST_CASE("singular interaction matrices and bad regularisations are refused") {
  InteractionMatrix zero;
  zero.matrix = Eigen::MatrixXd::Zero(50, 4);
  CHECK_THROWS_WITH_AS(InvertInteraction(&zero, {}), doctest::Contains("all zero"), InvalidArgument);

  // Rank 3 of 4: inverting all 4 modes would divide by a zero singular value.
  InteractionMatrix singular;
  singular.matrix = Eigen::MatrixXd::Random(50, 4);
  singular.matrix.col(3) = singular.matrix.col(0) + singular.matrix.col(1);
  ControlRegularization all;
  all.kind = ControlRegularization::Kind::kModes;
  all.modes = 4;
  CHECK_THROWS_WITH_AS(InvertInteraction(&singular, all),
                       doctest::Contains("mode 4 has singular value"), InvalidArgument);
  CHECK_THROWS_WITH_AS(InvertInteraction(&singular, all), doctest::Contains("the matrix is singular, rank 3"),
                       InvalidArgument);
  all.modes = 5;
  CHECK_THROWS_WITH_AS(InvertInteraction(&singular, all),
                       doctest::Contains("imat.modes = 5: the matrix has only 4 modes"), InvalidArgument);
  // Truncation and Tikhonov never invert the null mode.
  InvertInteraction(&singular, ControlRegularization{});
  CHECK(singular.modes_kept == 3);
  CHECK(singular.mode_gains(3) == 0.0);
  CHECK(std::isinf(singular.condition_number));
  ControlRegularization tikhonov;
  tikhonov.kind = ControlRegularization::Kind::kTikhonov;
  tikhonov.tikhonov = 1e-3;
  InvertInteraction(&singular, tikhonov);
  CHECK(singular.modes_kept == 3);
  CHECK(singular.control.allFinite());
  InteractionMatrix with_nan;
  with_nan.matrix = Eigen::MatrixXd::Ones(5, 2);
  with_nan.matrix(2, 1) = std::nan("");
  CHECK_THROWS_WITH_AS(InvertInteraction(&with_nan, {}), doctest::Contains("NaN"), InvalidArgument);

  ControlRegularization r;
  r.threshold = 1.5;
  CHECK_THROWS_WITH_AS(r.Validate(), "imat.threshold = 1.5: must be in (0, 1)", InvalidArgument);
  r = {};
  r.kind = ControlRegularization::Kind::kTikhonov;
  CHECK_THROWS_WITH_AS(r.Validate(), "imat.tikhonov = 0: must be finite and > 0", InvalidArgument);
  r.kind = ControlRegularization::Kind::kModes;
  CHECK_THROWS_WITH_AS(r.Validate(), "imat.modes = 0: must be >= 1", InvalidArgument);
  ImatOptions o;
  o.phase = o.intensity = false;
  CHECK_THROWS_WITH_AS(o.Validate(), doctest::Contains("neither phase nor intensity"), InvalidArgument);
  o = {};
  o.poke_algorithm = "newton";
  CHECK_THROWS_WITH_AS(o.Validate(), doctest::Contains("retrieval.algorithm = \"newton\""), InvalidArgument);
  o.poke_algorithm = "gs";
  CHECK_NOTHROW(o.Validate());
}

TEST_CASE("imat files round-trip, and a file of another schema or without its groups is refused") {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "nlcs-imat-badinput";
  std::filesystem::create_directories(dir);
  ImatRecord r;
  r.scene_name = "t";
  r.scene_toml = "name = \"t\"\n";
  r.pattern = "pushpull";
  r.amplitude = 25e-9;
  r.num_pokes = 7;
  r.num_actuators = 3;
  r.actuator_positions = {{0, 0}, {1e-3, 0}, {0, 1e-3}};
  r.grid = Grid::Square(8, 1e-4);
  r.wavelength = 633e-9;
  r.pupil_mask = RealArray<double>::Zero(8, 8);
  r.pupil_mask.block(2, 2, 4, 4) = 1.0;
  r.plane_names = {"a", "b"};
  r.plane_z_eff = {0.3, 0.5};
  r.plane_support = {r.pupil_mask, r.pupil_mask};
  InteractionMatrix m;
  m.space = "phase";
  m.measurement_units = "rad";
  m.matrix = Eigen::MatrixXd::Random(16, 3);
  m.reference = Eigen::VectorXd::Random(16);
  InvertInteraction(&m, {});
  r.phase = m;
  m.space = "intensity";
  m.measurement_units = "1";
  m.matrix = Eigen::MatrixXd::Random(32, 3);
  m.reference = Eigen::VectorXd::Random(32);
  InvertInteraction(&m, {});
  r.intensity = m;
  const std::string path = (dir / "imat.h5").string();
  WriteImat(OutputTarget{path, true}, r);
  const ImatRecord back = ReadImat(path);
  CHECK(back.phase->matrix == r.phase->matrix);  // bit-exact: stored as float64
  CHECK(back.intensity->control == r.intensity->control);
  CHECK(back.phase->singular_values == r.phase->singular_values);
  CHECK(back.plane_support[1](3, 3) == 1.0);
  CHECK(back.actuator_positions[2].second == 1e-3);
  CHECK(back.grid.dx == 1e-4);

  {
    const h5::File f = h5::File::Create((dir / "other.h5").string());
    f.SetAttribute("nlcs_schema", "nlcs.run");
  }
  CHECK_THROWS_WITH_AS(ReadImat((dir / "other.h5").string()),
                       doctest::Contains("not an nlcs interaction-matrix file"), IoError);
  {
    const h5::File f = h5::File::Create((dir / "empty.h5").string());
    f.SetAttribute("nlcs_schema", "nlcs.imat");
    f.SetAttribute("nlcs_schema_version", std::int64_t{1});
  }
  CHECK_THROWS_WITH_AS(ReadImat((dir / "empty.h5").string()), doctest::Contains("empty.h5:/entry"), IoError);
}

TEST_CASE("push-pull patterns and simulated pokes refuse actuators the DM does not have") {
  const Eigen::MatrixXd p = PushPullPatterns(4, {2});
  REQUIRE(p.rows() == 3);
  CHECK(p.row(0).cwiseAbs().sum() == 0.0);  // the flat
  CHECK(p(1, 2) == 1.0);
  CHECK(p(2, 2) == -1.0);
  CHECK(p.cwiseAbs().sum() == 2.0);
  CHECK_THROWS_WITH_AS(PushPullPatterns(4, {4}), "push-pull patterns: actuator 4 is not in [0, 4)", InvalidArgument);
  const SystemSimulator sim(SmallScene(), 1);
  CHECK_THROWS_WITH_AS(SimulatePokes(sim, PushPullPatterns(31), 25e-9, "pushpull"),
                       "simulated pokes: patterns for 31 actuators, the DM has 32", InvalidArgument);
}
