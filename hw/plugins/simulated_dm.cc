// nlcs's simulated deformable mirror as a DM plugin (hw/dm_plugin_abi.h):
// the DM model of sim/dm.h built from the scene nlcs passes (nlcs.scene),
// holding each command as the in-process simulated DM does (hw/simulated.h:
// dead actuators held at 0). It is the ABI's reference implementation and
// its test: `dm.driver = "plugin"` with this library must give the same
// read-back and the same poke files as `dm.driver = "simulated"`.
//
// It takes no dm.plugin_settings of its own: an unknown key is refused, as
// a lab's shim should refuse one.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <optional>
#include <string>

#include "core/format.h"
#include "hw/dm_plugin_abi.h"
#include "scene/parse.h"
#include "sim/dm.h"
#include "sim/pupil.h"

struct nlcs_dm {
  std::optional<nlcs::DeformableMirror> model;
  std::string error;
};

namespace {

void Write(char* buffer, size_t size, const std::string& text) {
  if (buffer == nullptr || size == 0) return;
  std::snprintf(buffer, size, "%s", text.c_str());
}

}  // namespace

extern "C" {

NLCS_DM_EXPORT int nlcs_dm_abi_version(void) { return NLCS_DM_ABI_VERSION; }

NLCS_DM_EXPORT nlcs_dm* nlcs_dm_open(const nlcs_dm_setting* settings, int num_settings, char* error,
                                     size_t error_size) {
  try {
    const char* scene_text = nullptr;
    for (int i = 0; i < num_settings; ++i) {
      const std::string key = settings[i].key;
      if (key == "nlcs.scene") {
        scene_text = settings[i].value;
      } else if (key.rfind("nlcs.", 0) != 0) {
        Write(error, error_size,
              nlcs::Concat("dm.plugin_settings.", key, ": the simulated DM plugin takes no settings; remove it"));
        return nullptr;
      }
    }
    if (scene_text == nullptr) {
      Write(error, error_size, "no nlcs.scene setting: the simulated DM builds its model from the scene");
      return nullptr;
    }
    const nlcs::Scene scene =
        nlcs::ParseSceneText(scene_text, "nlcs.scene", {}, std::nullopt, nlcs::RoiRule::kReport);
    if (!scene.dm.enabled) {
      Write(error, error_size, "the scene has no [dm]");
      return nullptr;
    }
    auto* dm = new nlcs_dm;
    dm->model.emplace(scene.dm, nlcs::PupilGrid(scene.relay.beam_diameter, scene.simulation.pupil_samples),
                      scene.relay.beam_diameter);
    return dm;
  } catch (const std::exception& e) {
    Write(error, error_size, e.what());
  } catch (...) {
    Write(error, error_size, "unknown failure while opening the simulated DM");
  }
  return nullptr;
}

NLCS_DM_EXPORT int nlcs_dm_num_actuators(nlcs_dm* dm) { return dm->model->num_actuators(); }

NLCS_DM_EXPORT int nlcs_dm_apply(nlcs_dm* dm, const double* command, int num_actuators) {
  try {
    const int n = dm->model->num_actuators();
    if (num_actuators != n) {
      dm->error = nlcs::Concat("a command of ", num_actuators, " values for ", n, " actuators");
      return NLCS_DM_ERROR;
    }
    const double stroke = dm->model->config().stroke;
    for (int k = 0; k < n; ++k) {
      if (!(std::abs(command[k]) <= stroke)) {
        dm->error = nlcs::Concat("actuator ", k, ": ", command[k], " m is not within the stroke of +-",
                                 stroke, " m; nothing applied");
        return NLCS_DM_ERROR;
      }
    }
    dm->model->SetCommand(Eigen::Map<const Eigen::VectorXd>(command, n));
    dm->error.clear();
    return NLCS_DM_OK;
  } catch (const std::exception& e) {
    dm->error = e.what();
  }
  return NLCS_DM_ERROR;
}

NLCS_DM_EXPORT int nlcs_dm_read_back(nlcs_dm* dm, double* command, int num_actuators) {
  const Eigen::VectorXd& held = dm->model->command();
  if (num_actuators != held.size()) {
    dm->error = nlcs::Concat("a read-back of ", num_actuators, " values for ", held.size(), " actuators");
    return NLCS_DM_ERROR;
  }
  std::copy(held.data(), held.data() + held.size(), command);
  return NLCS_DM_OK;
}

NLCS_DM_EXPORT const char* nlcs_dm_last_error(nlcs_dm* dm) { return dm->error.c_str(); }

NLCS_DM_EXPORT void nlcs_dm_close(nlcs_dm* dm) { delete dm; }

}  // extern "C"
