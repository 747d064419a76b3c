#include "hw/dm_plugin.h"

#include <dlfcn.h>

#include <filesystem>

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"
#include "hw/dm_plugin_abi.h"
#include "scene/layout.h"
#include "scene/parse.h"

namespace nlcs::hw {
namespace {

std::string FileName(const std::string& path) { return std::filesystem::path(path).filename().string(); }

// A plugin's message, on one line and of a bounded length.
std::string PluginLine(const char* text) {
  if (text == nullptr || *text == '\0') return "(the plugin gave no reason)";
  std::string line = OneLine(std::string_view(text).substr(0, 500));
  return line.empty() ? "(the plugin gave no reason)" : line;
}

}  // namespace

struct PluginDm::Library {
  void* dl = nullptr;
  nlcs_dm* dm = nullptr;
  decltype(&nlcs_dm_abi_version) abi_version = nullptr;
  decltype(&nlcs_dm_open) open = nullptr;
  decltype(&nlcs_dm_num_actuators) num_actuators = nullptr;
  decltype(&nlcs_dm_apply) apply = nullptr;
  decltype(&nlcs_dm_read_back) read_back = nullptr;
  decltype(&nlcs_dm_last_error) last_error = nullptr;
  decltype(&nlcs_dm_close) close = nullptr;

  ~Library() {
    if (dm != nullptr && close != nullptr) close(dm);
    if (dl != nullptr) ::dlclose(dl);
  }
};

DmPluginSpec DmPluginSpecOf(const Scene& scene) {
  if (!scene.dm.enabled) throw InvalidArgument("the scene has no [dm]: a DM plugin drives the scene's DM");
  if (scene.dm.driver != "plugin") {
    throw InvalidArgument(Concat("dm.driver = \"", scene.dm.driver, "\": a DM plugin needs dm.driver = \"plugin\""));
  }
  DmPluginSpec spec;
  spec.path = scene.dm.plugin;
  for (const auto& [key, value] : scene.dm.plugin_settings) spec.settings.emplace_back(key, value);
  spec.num_actuators = DmActiveActuatorCount(scene.dm);
  spec.stroke = scene.dm.stroke;
  spec.dead_actuators = scene.dm.dead_actuators;
  spec.settings.emplace_back("nlcs.actuators", Concat(spec.num_actuators));
  spec.settings.emplace_back("nlcs.stroke_m", Concat(spec.stroke));
  spec.settings.emplace_back("nlcs.scene", SceneToToml(scene));
  return spec;
}

PluginDm::PluginDm(const DmPluginSpec& spec) : spec_(spec), library_(std::make_unique<Library>()) {
  const std::string& path = spec_.path;
  const std::string name = Concat("DM plugin ", path);
  RequireRegularFile(path, "DM plugin");
  // RTLD_NOW: a library with unresolved dependencies fails here, not at its first call.
  ::dlerror();
  library_->dl = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (library_->dl == nullptr) {
    const char* why = ::dlerror();
    throw IoError(Concat(name, ": cannot be loaded as a shared library (", PluginLine(why),
                         "); dm.plugin must name a plugin built as docs/dm-plugin.md shows"));
  }
  const auto symbol = [&](const char* symbol_name, auto& fn) {
    ::dlerror();
    void* address = ::dlsym(library_->dl, symbol_name);
    if (address == nullptr) {
      throw HardwareError(Concat(name, ": lacks the symbol ", symbol_name,
                                 " of the DM plugin ABI (hw/dm_plugin_abi.h); export it with C linkage"));
    }
    fn = reinterpret_cast<std::remove_reference_t<decltype(fn)>>(address);
  };
  // The version first: another ABI's other symbols mean other things.
  symbol("nlcs_dm_abi_version", library_->abi_version);
  const int version = library_->abi_version();
  if (version != NLCS_DM_ABI_VERSION) {
    throw HardwareError(Concat(name, ": implements DM plugin ABI version ", version, ", this nlcs needs version ",
                               NLCS_DM_ABI_VERSION, "; rebuild the plugin against this nlcs's hw/dm_plugin_abi.h"));
  }
  symbol("nlcs_dm_open", library_->open);
  symbol("nlcs_dm_num_actuators", library_->num_actuators);
  symbol("nlcs_dm_apply", library_->apply);
  symbol("nlcs_dm_read_back", library_->read_back);
  symbol("nlcs_dm_last_error", library_->last_error);
  symbol("nlcs_dm_close", library_->close);

  std::vector<nlcs_dm_setting> settings;
  for (const auto& [key, value] : spec_.settings) settings.push_back({key.c_str(), value.c_str()});
  std::string error(1024, '\0');
  library_->dm = library_->open(settings.data(), static_cast<int>(settings.size()), error.data(), error.size());
  if (library_->dm == nullptr) {
    error.back() = '\0';  // a plugin that filled the buffer without its NUL
    throw HardwareError(Concat(name, ": nlcs_dm_open failed: ", PluginLine(error.c_str())));
  }
  const int count = library_->num_actuators(library_->dm);
  if (count < 0) throw HardwareError(Failure("nlcs_dm_num_actuators"));
  if (count != spec_.num_actuators) {
    throw HardwareError(Concat(name, ": the mirror has ", count, " actuators, the scene's DM model ",
                               spec_.num_actuators, "; make dm.actuators and dm.mask describe this mirror "
                               "(or fix the plugin's settings)"));
  }
}

PluginDm::~PluginDm() = default;

std::string PluginDm::Failure(const char* call) const {
  return Concat("DM plugin ", FileName(spec_.path), ": ", call, " failed: ",
                PluginLine(library_->last_error(library_->dm)));
}

std::string PluginDm::Describe() const {
  return Concat("DM plugin ", FileName(spec_.path), " (", spec_.num_actuators, " actuators)");
}

void PluginDm::Apply(const Eigen::VectorXd& command) {
  CheckCommand(*this, command, Concat("DM command for poke ", tag_.poke));
  if (library_->apply(library_->dm, command.data(), static_cast<int>(command.size())) != NLCS_DM_OK) {
    throw DeviceFault("dm-refused", Failure("nlcs_dm_apply"));
  }
}

Eigen::VectorXd PluginDm::ReadBack() const {
  Eigen::VectorXd read(spec_.num_actuators);
  if (library_->read_back(library_->dm, read.data(), static_cast<int>(read.size())) != NLCS_DM_OK) {
    throw DeviceFault("dm-readback", Failure("nlcs_dm_read_back"));
  }
  return read;
}

std::unique_ptr<DmDevice> OpenPluginDm(const Scene& scene) {
  return std::make_unique<PluginDm>(DmPluginSpecOf(scene));
}

}  // namespace nlcs::hw
