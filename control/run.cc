#include "control/run.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>

#include "calib/estimate.h"
#include "core/error.h"
#include "core/files.h"
#include "io/png.h"
#include "io/svg_plot.h"
#include "optics/aperture.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/estimate.h"

namespace nlcs {
namespace {

constexpr double kPokeAmplitude = 25e-9;  // m of surface per push-pull poke

std::string PicturePath(const std::string& dir, const char* name) {
  return (std::filesystem::path(dir) / name).string();
}

// The loop's pictures: the mean residual phase (PNG), and residual and Strehl
// against time (SVG line plots).
std::vector<std::string> WritePictures(const LoopRecord& record, const SystemSimulator& sim,
                                       const LoopRunRequest& request) {
  std::vector<std::string> written;
  const LoopResult& run = record.result;
  const auto target = [&](const char* name) {
    return OutputTarget{PicturePath(request.png_dir, name), request.force, request.inputs,
                        "picture"};
  };
  CreateOutputFolder(request.png_dir, "picture folder");
  if (run.mean_residual.size() > 0) {
    const RealArray<double> inside = PupilMask(sim.pupil_amplitude());
    PictureOptions picture;
    picture.title = Concat("mean residual phase, frames ", run.mean_from, "..",
                           run.frames.size() - 1, " (gain ", request.loop.gain, ")");
    picture.units = "rad";
    picture.colormap = Colormap::kRedBlue;
    picture.mask = &inside;
    const OutputTarget png = target("mean_residual.png");
    WritePicture(png, run.mean_residual, picture);
    written.push_back(png.path);
  }
  if (run.frames.empty()) return written;
  // Frame k is at time k / frame_rate (control/loop.h).
  const double nm_per_rad = run.wavelength / (2.0 * M_PI) * 1e9;
  const std::string this_run = request.open_loop ? std::string("open loop")
                                                 : Concat("closed loop, gain ", request.loop.gain);
  PlotSeries residual{this_run, {}, {}}, open{"open loop, same turbulence", {}, {}},
      fitting{"DM fitting floor", {}, {}}, strehl{this_run, {}, {}},
      open_strehl{"open loop, same turbulence", {}, {}};
  std::vector<double> time_ms;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    const LoopFrame& f = run.frames[k];
    time_ms.push_back(1e3 * static_cast<double>(k) / record.frame_rate);
    residual.y.push_back(f.residual_rms * nm_per_rad);
    open.y.push_back(f.open_loop_rms * nm_per_rad);
    // -1 = not computed: NaN leaves it out of the plot.
    fitting.y.push_back(f.fitting_rms >= 0.0 ? f.fitting_rms * nm_per_rad : std::nan(""));
    strehl.y.push_back(f.strehl);
    // The Marechal estimate of LoopFrame::strehl, of the open-loop residual.
    open_strehl.y.push_back(std::exp(-f.open_loop_rms * f.open_loop_rms));
  }
  for (PlotSeries* s : {&residual, &open, &fitting, &strehl, &open_strehl}) s->x = time_ms;
  const std::string when = Concat(run.frames.size(), " frames at ", record.frame_rate, " Hz");
  SvgPlotOptions plot;
  plot.title = Concat("residual wavefront RMS, ", when);
  plot.x = {"time", "ms"};
  plot.y = {"residual wavefront RMS", "nm"};
  plot.y.log = true;
  std::vector<PlotSeries> curves = {residual};
  if (!request.open_loop) curves.push_back(open);  // an open-loop run's residual is that curve
  const bool any_fitting = std::any_of(fitting.y.begin(), fitting.y.end(),
                                       [](double v) { return std::isfinite(v) && v > 0.0; });
  if (any_fitting) curves.push_back(fitting);
  OutputTarget svg = target("residual.svg");
  WriteSvgPlot(svg, curves, plot);
  written.push_back(svg.path);

  plot.title = Concat("Strehl ratio, exp(-sigma^2) of the residual, ", when);
  plot.y = {"Strehl ratio", ""};
  curves = {strehl};
  if (!request.open_loop) curves.push_back(open_strehl);
  svg = target("strehl.svg");
  WriteSvgPlot(svg, curves, plot);
  written.push_back(svg.path);
  return written;
}

}  // namespace

LoopStatistics SummarizeLoop(const LoopResult& result) {
  LoopStatistics s;
  s.frames = result.frames.size();
  if (s.frames == 0) return s;
  s.from = s.frames / 2;  // the second half: past the loop's settling
  double seconds = 0.0;
  for (size_t k = s.from; k < s.frames; ++k) {
    s.residual_rms += result.frames[k].residual_rms;
    s.open_loop_rms += result.frames[k].open_loop_rms;
  }
  for (const LoopFrame& f : result.frames) seconds += f.seconds;
  const double m = static_cast<double>(s.frames - s.from);
  s.residual_rms /= m;
  s.open_loop_rms /= m;
  s.strehl = std::exp(-s.residual_rms * s.residual_rms);
  s.retrieval_seconds = seconds / static_cast<double>(s.frames);
  return s;
}

ResourceEstimate EstimateClosedLoop(const Scene& scene, const LoopRunRequest& request) {
  const SensorLayout layout = DeriveLayout(scene);
  ResourceEstimate e = EstimateSimulation(scene, layout);
  const int k = scene.dm.enabled ? scene.dm.actuators_across * scene.dm.actuators_across : 0;
  ImatOptions phase_only;
  phase_only.intensity = false;
  // The sensor's retrieval and its phase-space matrix (the real-time path's
  // float retrieval on the same grid takes less).
  e.With(EstimateInteractionMatrices(scene, 2 * k + 1, k, phase_only));
  // Telemetry: the DM command of every frame.
  e.memory_bytes += static_cast<double>(request.loop.num_frames) * k * 8.0;
  e.drivers.push_back(Concat("--frames ", request.loop.num_frames));
  return e;
}

LoopRunOutcome RunClosedLoop(const Scene& scene, const LoopRunRequest& request) {
  request.loop.Validate();
  if (request.realtime) request.realtime_options.Validate();
  if (!scene.dm.enabled) {
    throw SceneError(
        Concat(request.scene_path, ": the scene has no [dm]: a closed loop needs one"));
  }
  if (!scene.turbulence.enabled) {
    throw SceneError(Concat(request.scene_path,
                            ": the scene has no [turbulence]: nothing for the loop to correct"));
  }
  std::vector<OutputTarget> outputs = {
      {request.output_path, request.force, request.inputs, "telemetry"}};
  if (!request.png_dir.empty() && CheckOutputFolder(request.png_dir, "picture folder")) {
    for (const char* name : kLoopPictures) {
      outputs.push_back(
          {PicturePath(request.png_dir, name), request.force, request.inputs, "picture"});
    }
  }
  CheckOutputs(outputs);
  CheckResources(EstimateClosedLoop(scene, request), "the closed loop", "", request.force);

  const SystemSimulator sim(scene, request.loop.num_frames);
  if (request.status) {
    request.status(
        Concat("interaction matrix: ", 2 * sim.dm()->num_actuators() + 1, " push-pull pokes ..."));
  }
  ImatOptions phase_only;
  phase_only.intensity = false;  // the loop uses the phase-space matrix only
  std::unique_ptr<LoopSensor> sensor;
  std::optional<ImatRecord> imat;
  if (request.realtime) {
    phase_only.poke_iterations = 50;  // from the flat's solution: converged for a 25 nm poke
    sensor = RealtimeLoopSensor(sim, request.realtime_options, kPokeAmplitude, phase_only);
  } else {
    imat = SimulatedPushPullImat(sim, kPokeAmplitude, phase_only);
    sensor = RetrievalLoopSensor(scene, *imat, request.loop);
  }
  LoopRunOutcome outcome;
  LoopRecord& record = outcome.record;
  record.options = request.loop;
  record.open_loop = request.open_loop;
  record.sensor = request.realtime ? "realtime" : "retrieval";
  record.sensor_iterations =
      request.realtime ? request.realtime_options.iterations : request.loop.warm_iterations;
  record.frame_rate = scene.turbulence.frame_rate;
  record.pupil_pitch = sim.pupil_grid().dx;
  record.scene_toml = SceneToToml(scene);
  record.result = RunLoop(sim, *sensor, request.loop);
  record.provenance = request.provenance;
  record.provenance.seeds = {{"turbulence.seed", static_cast<std::int64_t>(scene.turbulence.seed)},
                             {"noise_seed", static_cast<std::int64_t>(request.loop.noise_seed)}};
  WriteLoopTelemetry(outputs.front(), record);
  if (!request.png_dir.empty()) outcome.pictures = WritePictures(record, sim, request);
  return outcome;
}

}  // namespace nlcs
