// Bad DM plugins (hw/dm_plugin.h): a file that is not a shared library, a
// missing symbol, another ABI version, an open or an apply that fails, an
// actuator count off the scene's model. Each is one line naming the file and
// what to do; none moves the mirror, and an acquisition writes no journal
// (issue 17, item 5).
#include <doctest/doctest.h>

#include <filesystem>

#include "hw/acquire.h"
#include "hw/dm_plugin.h"
#include "hw/simulated.h"
#include "scene/parse.h"
#include "test_util.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;
const std::string kScene = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/acquire-small.toml";

Scene PluginScene(const std::string& plugin, std::vector<std::string> overrides = {}) {
  overrides.push_back("dm.driver=\"plugin\"");
  overrides.push_back("dm.plugin=\"" + plugin + "\"");
  return LoadScene(kScene, overrides);
}

// The one-line message of what opening `scene`'s plugin throws, after
// checking that an acquisition with it fails the same way and leaves no file.
std::string Refusal(const Scene& scene, const test::ScratchFolder& dir) {
  const std::string message = test::MessageOf<InputError>([&] { hw::PluginDm dm(hw::DmPluginSpecOf(scene)); });
  CHECK(message.find('\n') == std::string::npos);
  hw::AcquireRequest request;
  request.output = dir / "pokes.h5";
  request.settle_time = 0.0;
  const hw::SimulatedBackEndOptions options;
  const std::string acquired = test::MessageOf<InputError>([&] {
    hw::Acquire(scene, request, [&](const Scene& s) { return hw::MakeSimulatedBackEnd(s, options); });
  });
  CHECK(acquired.find('\n') == std::string::npos);
  CHECK(acquired != "(no error)");
  CHECK_FALSE(fs::exists(request.output));  // no journal written
  return message;
}

}  // namespace

TEST_CASE("a DM plugin that is missing or not a shared library") {
  const test::ScratchFolder dir("dm-plugin-files");
  const std::string fake = dir.Write("libfake.so", "this is a text file, not an ELF object\n");
  const std::string not_so = Refusal(PluginScene(fake), dir);
  CHECK(not_so.find("DM plugin " + fake + ": cannot be loaded as a shared library (") == 0);
  CHECK(not_so.find("docs/dm-plugin.md") != std::string::npos);
  const std::string missing = Refusal(PluginScene(dir / "libabsent.so"), dir);
  CHECK(missing.find(dir / "libabsent.so") != std::string::npos);
  CHECK(missing.find("does not exist") != std::string::npos);
}

TEST_CASE("a DM plugin that lacks a symbol names it and the file") {
  const test::ScratchFolder dir("dm-plugin-symbol");
  const std::string message = Refusal(PluginScene(NLCS_TEST_DM_MISSING), dir);
  CHECK(message == "DM plugin " + std::string(NLCS_TEST_DM_MISSING) +
                       ": lacks the symbol nlcs_dm_read_back of the DM plugin ABI (hw/dm_plugin_abi.h); "
                       "export it with C linkage");
}

TEST_CASE("a DM plugin of another ABI version gives both numbers and is never opened") {
  const test::ScratchFolder dir("dm-plugin-version");
  const std::string log = dir / "log.txt";
  const std::string message =
      Refusal(PluginScene(NLCS_TEST_DM_VERSION, {"dm.plugin_settings.log=\"" + log + "\""}), dir);
  CHECK(message == "DM plugin " + std::string(NLCS_TEST_DM_VERSION) +
                       ": implements DM plugin ABI version 2, this nlcs needs version 1; rebuild the "
                       "plugin against this nlcs's hw/dm_plugin_abi.h");
  CHECK_FALSE(fs::exists(log));  // nlcs_dm_open was never called
}

TEST_CASE("a DM plugin whose open fails, or whose mirror has another actuator count") {
  const test::ScratchFolder dir("dm-plugin-open");
  const std::string log = dir / "log.txt";
  const std::string open = Refusal(PluginScene(NLCS_TEST_DM_PLUGIN, {"dm.plugin_settings.fail_open=\"no USB\""}), dir);
  CHECK(open == "DM plugin " + std::string(NLCS_TEST_DM_PLUGIN) +
                    ": nlcs_dm_open failed: cannot reach the mirror: no USB");
  const std::string unknown = Refusal(PluginScene(NLCS_TEST_DM_PLUGIN, {"dm.plugin_settings.serial=7"}), dir);
  CHECK(unknown.find("nlcs_dm_open failed: unknown setting 'serial'") != std::string::npos);
  // Opened, counted, refused: the mirror was never commanded.
  const std::string count = Refusal(
      PluginScene(NLCS_TEST_DM_PLUGIN, {"dm.plugin_settings.actuators=97", "dm.plugin_settings.log=\"" + log + "\""}),
      dir);
  CHECK(count.find("the mirror has 97 actuators, the scene's DM model 32; make dm.actuators and dm.mask") !=
        std::string::npos);
  CHECK(test::ReadText(log).find("apply") == std::string::npos);
}

TEST_CASE("a DM plugin whose apply fails: the plugin's error on one line, retried, and no journal") {
  const test::ScratchFolder dir("dm-plugin-apply");
  const Scene scene = PluginScene(NLCS_TEST_DM_APPLY);
  hw::PluginDm dm(hw::DmPluginSpecOf(scene));
  try {
    dm.Apply(Eigen::VectorXd::Zero(32));
    FAIL("the apply did not fail");
  } catch (const hw::DeviceFault& e) {
    CHECK(e.kind() == "dm-refused");  // a fault the sequencer retries
    CHECK(std::string(e.what()) ==
          "DM plugin libnlcs_test_dm_apply.so: nlcs_dm_apply failed: amplifier 2 reports an over-current (test "
          "plugin) second line");
  }
  hw::AcquireRequest request;
  request.output = dir / "pokes.h5";
  const hw::SimulatedBackEndOptions options;
  const std::string message = test::MessageOf<HardwareError>([&] {
    hw::Acquire(scene, request, [&](const Scene& s) { return hw::MakeSimulatedBackEnd(s, options); });
  });
  CHECK(message ==
        "DM plugin libnlcs_test_dm_apply.so (32 actuators) failed the flat command before the acquisition began "
        "(dm-refused: DM plugin libnlcs_test_dm_apply.so: nlcs_dm_apply failed: amplifier 2 reports an "
        "over-current (test plugin) second line); no poke file was written or changed: fix the DM and rerun");
  CHECK_FALSE(fs::exists(request.output));
}

TEST_CASE("DM faults are injected into the in-process simulated DM only") {
  hw::SimulatedBackEndOptions options;
  options.faults = {{"dm-refused", 3, 1}};
  CHECK_THROWS_WITH_AS(hw::MakeSimulatedBackEnd(PluginScene(NLCS_SIMULATED_DM_PLUGIN), options),
                       doctest::Contains("--inject-fault dm-refused@3: DM faults are injected into dm.driver = "
                                         "\"simulated\""),
                       InvalidArgument);
}

}  // namespace nlcs
