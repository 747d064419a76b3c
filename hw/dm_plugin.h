// A deformable mirror driven through a plugin: a shared library implementing
// the C ABI of hw/dm_plugin_abi.h (a lab's shim over its vendor's SDK, or
// nlcs's own simulated DM, hw/plugins/simulated_dm.cc), loaded at run time
// with dlopen. Chosen in the scene: dm.driver = "plugin", dm.plugin = the
// library, dm.plugin_settings = what its open call receives
// (docs/dm-plugin.md).
//
// Every failure is one line naming the library: a file that is not a shared
// library (the loader's reason), a missing symbol (which one), another ABI
// version (both numbers, and what to do), an open or a call that fails (the
// plugin's last error), an actuator count that differs from the scene's DM
// model. Nothing is applied until the library is loaded, its version and
// symbols checked, the mirror opened and its actuator count checked.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "hw/device.h"
#include "scene/scene.h"

namespace nlcs::hw {

struct DmPluginSpec {
  std::string path;  // the shared library
  // Passed to nlcs_dm_open in this order (key, value).
  std::vector<std::pair<std::string, std::string>> settings;
  int num_actuators = 0;  // what the mirror must report: the scene's DM model's
  double stroke = 0.0;    // m of surface each way: commands beyond it are refused here
  std::vector<int> dead_actuators;  // read-back not checked (the scene's dm.dead_actuators)
};

// The spec of the scene's [dm] (dm.driver = "plugin"): dm.plugin, the
// entries of dm.plugin_settings sorted by key, then nlcs.actuators,
// nlcs.stroke_m and nlcs.scene (the effective scene as TOML). Throws
// InvalidArgument if the scene has no DM or another driver.
DmPluginSpec DmPluginSpecOf(const Scene& scene);

class PluginDm : public DmDevice {
 public:
  // Loads spec.path, checks nlcs_dm_abi_version() against
  // NLCS_DM_ABI_VERSION, resolves every symbol, opens the mirror with
  // spec.settings and checks its actuator count. Throws HardwareError (IoError
  // for a file that is missing or not a shared library), one line each.
  explicit PluginDm(const DmPluginSpec& spec);
  ~PluginDm() override;
  PluginDm(const PluginDm&) = delete;
  PluginDm& operator=(const PluginDm&) = delete;

  // "DM plugin libfoo.so (32 actuators)"
  std::string Describe() const override;
  int num_actuators() const override { return spec_.num_actuators; }
  double stroke() const override { return spec_.stroke; }
  std::vector<int> dead_actuators() const override { return spec_.dead_actuators; }
  void SetTag(const AcquisitionTag& tag) override { tag_ = tag; }
  // CheckCommand first (InvalidArgument, nothing sent); a failing
  // nlcs_dm_apply throws DeviceFault("dm-refused") with the plugin's error.
  void Apply(const Eigen::VectorXd& command) override;
  // A failing nlcs_dm_read_back throws DeviceFault("dm-readback").
  Eigen::VectorXd ReadBack() const override;

 private:
  struct Library;
  std::string Failure(const char* call) const;  // "<file>: <call> failed: <last error>"

  DmPluginSpec spec_;
  std::unique_ptr<Library> library_;
  AcquisitionTag tag_;
};

// The scene's DM as a plugin: PluginDm(DmPluginSpecOf(scene)).
std::unique_ptr<DmDevice> OpenPluginDm(const Scene& scene);

}  // namespace nlcs::hw
