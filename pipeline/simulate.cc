#include "pipeline/simulate.h"

#include <random>
#include <utility>

#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/estimate.h"
#include "sim/system.h"

namespace nlcs {
namespace {

// The dataset's record of a simulated frame.
RunFrame ToRunFrame(SimulatedFrame frame) {
  RunFrame record;
  record.adu = std::move(frame.adu);
  record.adu_noiseless = std::move(frame.adu_noiseless);
  record.pupil_phase = std::move(frame.pupil_phase);
  return record;
}

}  // namespace

ResourceEstimate EstimateSimulateToFile(const Scene& scene, int frames, bool noiseless) {
  const SensorLayout layout = DeriveLayout(scene);
  ResourceEstimate e = EstimateSimulation(scene, layout);
  const double pupil = static_cast<double>(scene.simulation.pupil_samples) * scene.simulation.pupil_samples;
  double per_frame = static_cast<double>(scene.detector.nx) * scene.detector.ny * (noiseless ? 4.0 : 2.0) +
                     pupil * 8.0;
  for (const ChannelLayout& ch : layout.channels) per_frame += static_cast<double>(ch.roi.size) * ch.roi.size * 4.0;
  // Amplitude and DM surface once; the scene text, attributes and HDF5's own structures.
  e.disk_bytes = frames * per_frame + 2.0 * pupil * 8.0 + 1e6;
  e.disk_drivers = {Concat("--frames ", frames),
                    Concat("detector.size = [", scene.detector.nx, ", ", scene.detector.ny, "]"),
                    Concat("simulation.pupil_samples = ", scene.simulation.pupil_samples)};
  return e;
}

SimulationReport SimulateToFile(const Scene& scene, const OutputTarget& target, int frames,
                                bool noiseless, Provenance provenance,
                                const ProgressSink& progress) {
  const SystemSimulator sim(scene, frames);
  RunHeader header;
  header.scene_name = scene.name;
  header.scene_toml = SceneToToml(scene);
  header.channels = ChannelRecords(sim.layout(), scene.detector.pixel_pitch);
  header.detector_nx = scene.detector.nx;
  header.detector_ny = scene.detector.ny;
  header.pixel_pitch = scene.detector.pixel_pitch;
  header.pupil_grid = sim.pupil_grid();
  header.noiseless = noiseless;
  header.bias = scene.detector.bias;
  header.gain = scene.detector.gain;
  provenance.seeds = {{"turbulence.seed", static_cast<std::int64_t>(scene.turbulence.seed)},
                      {"simulation.noise_seed", static_cast<std::int64_t>(scene.simulation.noise_seed)}};
  header.provenance = std::move(provenance);

  RunWriter writer(target, header);
  std::vector<double> command;
  RealArray<double> surface = RealArray<double>::Zero(sim.pupil_grid().ny, sim.pupil_grid().nx);
  SimulationReport report;
  if (const DeformableMirror* dm = sim.dm()) {
    command.assign(dm->command().data(), dm->command().data() + dm->command().size());
    surface = dm->Surface();
  }
  if (sim.dm_fit()) {
    report.dm_residual_waves = sim.dm_fit()->residual_rms / scene.source.wavelength;
    report.dm_clipped = sim.dm_fit()->clipped;
  }
  writer.WriteTruth(sim.pupil_amplitude(), command, surface);
  std::mt19937_64 noise(scene.simulation.noise_seed);
  for (int k = 0; k < frames; ++k) {
    writer.Append(ToRunFrame(sim.Frame(k, noiseless, noise)));
    if (progress) progress({"simulate: frames", k + 1, frames, ""});
  }
  writer.Commit();
  report.frames = frames;
  report.channels = static_cast<int>(header.channels.size());
  return report;
}

}  // namespace nlcs
