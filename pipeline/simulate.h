// Simulating a scene into a run dataset (`nlcs simulate`, `nlcs run`).
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "core/progress.h"
#include "core/resources.h"
#include "io/dataset.h"
#include "scene/scene.h"

namespace nlcs {

struct SimulationReport {
  int frames = 0;
  int channels = 0;
  std::optional<double> dm_residual_waves;  // RMS of the DM fit to the requested shape
  int dm_clipped = 0;
};

// What SimulateToFile(scene, ..., frames, noiseless) takes: the simulator's
// memory (sim/estimate.h) and the run file's bytes on disk (per frame the
// detector frame in uint16, or float when noiseless, every channel's ROI
// image in float and the truth phase in double; the static truth once),
// uncompressed: deflate makes the file smaller, never larger.
ResourceEstimate EstimateSimulateToFile(const Scene& scene, int frames, bool noiseless);

// Writes `frames` frames of `scene` to `target` (an AtomicFile: temporary
// name, renamed when complete). `progress`, when given, hears stage
// "simulate: frames" after each frame.
SimulationReport SimulateToFile(const Scene& scene, const OutputTarget& target, int frames,
                                bool noiseless, Provenance provenance,
                                const ProgressSink& progress = {});

}  // namespace nlcs
