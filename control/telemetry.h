// Closed-loop telemetry files (HDF5, schema nlcs.loop v1): one row per frame
// run of the residual RMS (rad, waves, nm), the open-loop RMS and the DM's
// fitting floor of the same frame, the Strehl estimate, the measurement RMS,
// the retrieval's evaluations and seconds, the clipped actuators, and the DM
// command; the loop's settings and outcome (diverged, where, why) as
// attributes; the scene and provenance. Written under a temporary name, then
// renamed into place.
//
//   /                      nlcs_schema = "nlcs.loop", nlcs_schema_version = 1
//   /entry                 gain, leak, delay_frames, open_loop, noiseless, noise_seed,
//                          frames_requested, frames_run, frame_rate_hz, wavelength_m,
//                          diverged (0/1), diverged_at (-1 = no), divergence_reason, seconds,
//                          sensor ("retrieval" | "realtime"), sensor_iterations
//   /entry/telemetry/<name>  (frames_run,) float64 or int64, attribute units:
//     residual_rms_rad, residual_rms_waves, residual_rms_nm, open_loop_rms_rad,
//     open_loop_rms_nm, fitting_rms_rad, strehl, measured_rms_rad,
//     iterations, retrieval_seconds, saturated_actuators
//   /entry/dm_command      (frames_run, actuators) float64, units m (surface)
//   /entry/mean_residual_phase (ny, nx) float64 on the pupil grid, units rad, pitch_m,
//                          plane "pupil", z_m 0, mean_from (first frame averaged); absent
//                          if the loop stopped before frames_requested / 2
//   /entry/scene           the fully resolved scene (TOML)
//   /entry/provenance      WriteProvenance (io/dataset.h)
#pragma once

#include <string>
#include <vector>

#include "control/loop.h"
#include "core/files.h"
#include "io/dataset.h"

namespace nlcs {

inline constexpr const char* kLoopSchema = "nlcs.loop";
inline constexpr int kLoopSchemaVersion = 1;

struct LoopRecord {
  LoopOptions options;
  bool open_loop = false;
  // "retrieval" (the scene's retrieval, RetrievalLoopSensor) or "realtime"
  // (RealtimeLoopSensor); its per-frame iterations (warm-started frames).
  std::string sensor = "retrieval";
  int sensor_iterations = 0;
  double frame_rate = 0.0;  // Hz
  double pupil_pitch = 0.0; // m, the simulator's pupil grid (for mean_residual)
  std::string scene_toml;   // fully resolved
  LoopResult result;
  Provenance provenance;
};

// Throws IoError naming the path on failure; never leaves a partial `path`.
void WriteLoopTelemetry(const OutputTarget& target, const LoopRecord& record);

// A telemetry file's figures (nlcs info): the settings and outcome, and the
// per-frame residual and Strehl series. Checks the schema and version;
// IoError naming the HDF5 path of whatever is missing or not of frames_run rows.
struct LoopSummary {
  std::string scene_name;  // from the stored scene's [meta] name, "" if it has none
  double gain = 0.0, leak = 0.0;
  int delay_frames = 0;
  bool open_loop = false, noiseless = false;
  int frames_requested = 0, frames_run = 0;
  double frame_rate = 0.0, wavelength = 0.0, seconds = 0.0;
  bool diverged = false;
  int diverged_at = -1;
  std::string divergence_reason, sensor;
  int sensor_iterations = 0, num_actuators = 0;
  std::vector<double> residual_rms_nm, open_loop_rms_nm, strehl;  // per frame
  Provenance provenance;
};
LoopSummary ReadLoopSummary(const std::string& path);

}  // namespace nlcs
