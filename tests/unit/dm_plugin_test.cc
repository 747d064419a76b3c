// The DM plugin ABI (hw/dm_plugin_abi.h) through hw::PluginDm: nlcs's
// simulated DM built as a plugin reads back what the in-process simulated DM
// does, and an acquisition through it writes the same poke file; a plain-C
// plugin works the same way (issue 17, item 5).
#include <doctest/doctest.h>

#include <filesystem>
#include <map>
#include <random>

#include "hw/acquire.h"
#include "hw/dm_plugin.h"
#include "hw/simulated.h"
#include "io/pokes.h"
#include "scene/parse.h"
#include "sim/system.h"
#include "test_util.h"

namespace nlcs {
namespace {

const std::string kScene = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/acquire-small.toml";

// The small acquisition scene with two dead actuators, driven by `driver`.
Scene SceneWith(const std::string& driver, const std::string& plugin = "") {
  std::vector<std::string> overrides = {"dm.dead_actuators=[3, 17]", "dm.driver=\"" + driver + "\""};
  if (!plugin.empty()) overrides.push_back("dm.plugin=\"" + plugin + "\"");
  return LoadScene(kScene, overrides);
}

// Seeded commands within the stroke, with both signs and the stroke itself.
std::vector<Eigen::VectorXd> Commands(int n, double stroke) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-stroke, stroke);
  std::vector<Eigen::VectorXd> out;
  for (int i = 0; i < 6; ++i) {
    Eigen::VectorXd c(n);
    for (int k = 0; k < n; ++k) c[k] = u(rng);
    out.push_back(c);
  }
  out.push_back(Eigen::VectorXd::Constant(n, stroke));
  out.push_back(Eigen::VectorXd::Constant(n, -stroke));
  return out;
}

}  // namespace

TEST_CASE("the simulated DM plugin reads back what the in-process simulated DM does") {
  const Scene in_process = SceneWith("simulated");
  const SystemSimulator sim(in_process, 1);
  hw::SimulatedDm reference(sim, nullptr);
  hw::PluginDm plugin(hw::DmPluginSpecOf(SceneWith("plugin", NLCS_SIMULATED_DM_PLUGIN)));
  REQUIRE(plugin.num_actuators() == reference.num_actuators());
  CHECK(plugin.stroke() == reference.stroke());
  CHECK(plugin.dead_actuators() == reference.dead_actuators());
  CHECK(plugin.Describe() == "DM plugin libnlcs_simulated_dm.so (32 actuators)");
  CHECK(plugin.ReadBack() == reference.ReadBack());  // both start flat at 0
  for (const Eigen::VectorXd& c : Commands(reference.num_actuators(), reference.stroke())) {
    reference.Apply(c);
    plugin.Apply(c);
    // The same double copied, dead actuators set to 0: equal bit for bit.
    CHECK(plugin.ReadBack() == reference.ReadBack());
    CHECK(plugin.ReadBack()[3] == 0.0);
  }
  // A command beyond the stroke is refused before the plugin sees it; the mirror keeps its state.
  const Eigen::VectorXd held = plugin.ReadBack();
  Eigen::VectorXd beyond = held;
  beyond[5] = 1.5 * plugin.stroke();
  CHECK_THROWS_WITH_AS(plugin.Apply(beyond), doctest::Contains("actuator 5 asked for"), InvalidArgument);
  CHECK(plugin.ReadBack() == held);
}

TEST_CASE("an acquisition through the simulated DM plugin writes the poke file of the in-process DM") {
  const test::ScratchFolder dir("dm-plugin-acquire");
  hw::AcquireRequest request;
  request.settle_time = 0.0;
  request.frames_per_poke = 2;
  const hw::SimulatedBackEndOptions options;
  const hw::BackEndFactory simulate = [&](const Scene& s) { return hw::MakeSimulatedBackEnd(s, options); };
  request.output = dir / "in-process.h5";
  hw::Acquire(SceneWith("simulated"), request, simulate);
  request.output = dir / "plugin.h5";
  hw::Acquire(SceneWith("plugin", NLCS_SIMULATED_DM_PLUGIN), request, simulate);

  const PokeReader a(dir / "in-process.h5"), b(dir / "plugin.h5");
  REQUIRE(a.complete());
  REQUIRE(b.complete());
  REQUIRE(a.num_planned() == b.num_planned());
  CHECK(a.header().commands == b.header().commands);
  CHECK(a.header().source == b.header().source);
  for (int p = 0; p < a.num_planned(); ++p) {
    // The same noise seeds and the same read-back: the same frames, bit for bit.
    CHECK(a.AppliedCommand(p) == b.AppliedCommand(p));
    CHECK(a.MeanFrame(p) == b.MeanFrame(p));
  }
  // The journal's scene says which DM drove it.
  CHECK(b.header().scene_toml.find("driver = \"plugin\"") != std::string::npos);
  CHECK(b.header().scene_toml.find("libnlcs_simulated_dm.so") != std::string::npos);
}

TEST_CASE("a plugin written in plain C holds its commands, gets its settings and the nlcs.* keys") {
  const test::ScratchFolder dir("dm-plugin-c");
  Scene scene = SceneWith("plugin", NLCS_TEST_DM_PLUGIN);
  scene.dm.plugin_settings["log"] = dir / "log.txt";
  const hw::DmPluginSpec spec = hw::DmPluginSpecOf(scene);
  // The scene's settings first (sorted), then what nlcs adds.
  REQUIRE(spec.settings.size() == 4);
  CHECK(spec.settings[0].first == "log");
  CHECK(spec.settings[1] == std::pair<std::string, std::string>{"nlcs.actuators", "32"});
  CHECK(spec.settings[2].first == "nlcs.stroke_m");
  CHECK(std::stod(spec.settings[2].second) == doctest::Approx(3.5e-6).epsilon(1e-9));  // printed to 10 digits
  CHECK(ParseSceneText(spec.settings[3].second, "nlcs.scene").dm == scene.dm);
  {
    hw::PluginDm dm(spec);
    CHECK(test::ReadText(dir / "log.txt") == "open\n");  // opened, nothing applied
    const Eigen::VectorXd c = Commands(32, scene.dm.stroke)[0];
    dm.Apply(c);
    CHECK(dm.ReadBack() == c);  // this mirror has no dead actuators of its own
  }
  CHECK(test::ReadText(dir / "log.txt") == "open\napply\nclose\n");
}

TEST_CASE("the worked shim of docs/dm-plugin.md, as printed, drives its vendor's mirror") {
  Scene scene = SceneWith("plugin", NLCS_ACME_DM_PLUGIN);
  scene.dm.plugin_settings = {{"serial", "BAX123"}, {"volts_per_um", "12.5"}};
  hw::PluginDm dm(hw::DmPluginSpecOf(scene));
  const Eigen::VectorXd c = Commands(32, scene.dm.stroke)[1];
  dm.Apply(c);
  CHECK(dm.ReadBack() == c);
  scene.dm.plugin_settings["serial"] = "XYZ";
  CHECK(test::MessageOf<HardwareError>([&] { hw::PluginDm other(hw::DmPluginSpecOf(scene)); }) ==
        "DM plugin " + std::string(NLCS_ACME_DM_PLUGIN) + ": nlcs_dm_open failed: ACME XYZ: no mirror of that serial");
  // 3.5 um x 12.5 V/um = 43.75 V at full stroke: a gain of 50 V/um leaves the SDK's 100 V.
  scene.dm.plugin_settings = {{"serial", "BAX123"}, {"volts_per_um", "50"}};
  hw::PluginDm strong(hw::DmPluginSpecOf(scene));
  CHECK_THROWS_WITH_AS(strong.Apply(Eigen::VectorXd::Constant(32, scene.dm.stroke)),
                       doctest::Contains("nlcs_dm_apply failed: acme_set_voltages: a voltage beyond 100 V"),
                       hw::DeviceFault);
}

TEST_CASE("dm.plugin resolves like an include, the settings are text, the resolved scene reads back the same") {
  namespace fs = std::filesystem;
  const test::ScratchFolder dir("dm-plugin-scene");
  dir.Write("lab/dm.toml",
            "[dm]\ndriver = \"plugin\"\nplugin = \"../plugins/libacme.so\"\n"
            "plugin_settings = {serial = \"BAX123\", gain = 1.5, retries = 3, verbose = true}\n");
  dir.Write("scene.toml", "include = [\"" + kScene + "\", \"lab/dm.toml\"]\n");
  const Scene scene = LoadScene(dir / "scene.toml");
  // Relative to lab/, the folder of the file that sets it, whatever the working directory.
  CHECK(scene.dm.plugin == fs::absolute(dir.path / "plugins/libacme.so").lexically_normal().string());
  CHECK(scene.dm.plugin_settings == std::map<std::string, std::string>{
                                        {"gain", "1.5"}, {"retries", "3"}, {"serial", "BAX123"}, {"verbose", "true"}});
  const Scene again = ParseSceneText(SceneToToml(scene), "resolved");
  CHECK(again.dm == scene.dm);
  // From --set, relative to the working directory.
  const Scene set = LoadScene(kScene, {"dm.driver=\"plugin\"", "dm.plugin=\"x/lib.so\""});
  CHECK(set.dm.plugin == (fs::current_path() / "x/lib.so").lexically_normal().string());
  // A stored scene has no folder: a relative path there is refused.
  std::string stored = SceneToToml(scene);
  stored.replace(stored.find(scene.dm.plugin), scene.dm.plugin.size(), "lib.so");
  CHECK_THROWS_WITH_AS(ParseSceneText(stored, "stored"),
                       doctest::Contains("has no folder to resolve against; give an absolute path"), SceneError);
}

TEST_CASE("scene rules of dm.driver, dm.plugin and dm.plugin_settings") {
  const auto error = [](std::vector<std::string> overrides) {
    return test::MessageOf<SceneError>([&] { LoadScene(kScene, overrides); });
  };
  CHECK(error({"dm.driver=\"plugin\""}).find("dm.driver = \"plugin\" needs dm.plugin") != std::string::npos);
  CHECK(error({"dm.plugin=\"/x/lib.so\""}).find("dm.plugin is used only with dm.driver = \"plugin\"") !=
        std::string::npos);
  CHECK(error({"dm.plugin_settings.serial=7"}).find("dm.plugin_settings is used only with") != std::string::npos);
  CHECK(error({"dm.driver=\"vendor\""}).find("dm.driver") != std::string::npos);
  CHECK(error({"dm.driver=\"plugin\"", "dm.plugin=\"/x/lib.so\"", "dm.plugin_settings.list=[1, 2]"})
            .find("a plugin setting is a string, a number or a boolean") != std::string::npos);
  CHECK(error({"dm.driver=\"plugin\"", "dm.plugin=\"\""}).find("must name the plugin's shared library") !=
        std::string::npos);
}

}  // namespace nlcs
