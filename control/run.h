// `nlcs loop` as a library call: the scene's simulated system, its
// interaction matrix (simulated push-pull pokes, as nlcs acquire + nlcs imat
// would measure it), the closed loop (control/loop.h), the telemetry file
// (control/telemetry.h) and the pictures, every output checked before any
// work starts.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "control/loop.h"
#include "control/telemetry.h"
#include "core/resources.h"

namespace nlcs {

// The pictures RunClosedLoop writes into LoopRunRequest::png_dir.
// mean_residual.png is an image; residual.svg and strehl.svg are line plots
// (io/svg_plot.h).
inline constexpr const char* kLoopPictures[] = {"mean_residual.png", "residual.svg", "strehl.svg"};

struct LoopRunRequest {
  std::string scene_path;           // named in messages
  std::vector<std::string> inputs;  // files read (the scene, its includes): never written
  std::string output_path;          // the telemetry file (HDF5)
  std::string png_dir;              // empty = no pictures (kLoopPictures)
  // Replace existing outputs, and run even where the memory estimate exceeds the machine's.
  bool force = false;
  LoopOptions loop;
  bool open_loop = false;  // recorded; loop.gain is already 0
  bool realtime = false;   // sense with the real-time path (retrieval/realtime.h)
  RealtimeOptions realtime_options;
  Provenance provenance;
  // One-line notes on what is being done ("interaction matrix: 65 push-pull pokes ...").
  std::function<void(const std::string&)> status;
};

// The second half of a run (past the loop's settling), for the report.
struct LoopStatistics {
  size_t frames = 0, from = 0;     // frames run; the first one averaged
  double residual_rms = 0.0;       // rad, mean over frames from..frames - 1
  double open_loop_rms = 0.0;      // rad, the same frames' open loop
  double strehl = 0.0;             // exp(-residual_rms^2)
  double retrieval_seconds = 0.0;  // mean per frame, every frame
};
LoopStatistics SummarizeLoop(const LoopResult& result);

struct LoopRunOutcome {
  LoopRecord record;
  std::vector<std::string> pictures;  // written, in order
};

// Runs `scene` (which needs a [dm] and a [turbulence]) as request says:
// checks the telemetry and picture outputs (core/files.h CheckOutputs) and
// the memory estimate (EstimateClosedLoop) first, then builds the simulator
// and sensor, runs the loop, writes the telemetry (also for a diverged loop:
// outcome.record.result.diverged) and the pictures. Throws InputError
// subclasses with one line.
LoopRunOutcome RunClosedLoop(const Scene& scene, const LoopRunRequest& request);

// The simulator (sim/estimate.h), the sensor's retrieval (retrieval/estimate.h)
// and its phase-space interaction matrix (calib/estimate.h) held together.
ResourceEstimate EstimateClosedLoop(const Scene& scene, const LoopRunRequest& request);

}  // namespace nlcs
