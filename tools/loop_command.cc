// `nlcs loop scene.toml -o loop.h5`: the closed AO loop on a simulated system
// (control/loop.h), its telemetry to HDF5 (control/telemetry.h).
#include <algorithm>
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "control/loop.h"
#include "control/telemetry.h"
#include "io/png.h"
#include "optics/aperture.h"
#include "core/error.h"
#include "scene/parse.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

int RunLoop(const std::vector<std::string>& args) {
  std::vector<std::string> inputs, overrides;
  std::string output_path, png_dir;
  LoopOptions loop;
  RealtimeOptions realtime;
  std::uint64_t noise_seed = loop.noise_seed;
  po::options_description options(
      "usage: nlcs loop SCENE.toml -o LOOP.h5 [options]\n\n"
      "The closed AO loop on the scene's simulated system: frozen-flow turbulence\n"
      "([turbulence], at its frame_rate), the DM, the four channels with detector\n"
      "noise, the retrieval warm-started from the previous frame, the phase-space\n"
      "control matrix (from simulated push-pull pokes, as nlcs acquire + nlcs imat\n"
      "would measure it) and a leaky integrator with a frame delay. Telemetry per\n"
      "frame (residual RMS in rad, waves and nm; the open-loop RMS and the DM's\n"
      "fitting floor of the same frame; Strehl exp(-sigma^2); DM command; retrieval\n"
      "evaluations and seconds) to LOOP.h5 (schema nlcs.loop, control/telemetry.h).\n"
      "A diverging loop (residual > 3x open loop, or a quarter of the actuators at\n"
      "their stroke, for 3 frames; or no better than the open loop for 10) is\n"
      "stopped, written and reported: exit code 1.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the telemetry file to write (HDF5, required)")
      ("frames", po::value(&loop.num_frames)->default_value(loop.num_frames), "frames to run")
      ("gain", po::value(&loop.gain)->default_value(loop.gain), "integrator gain (stable below 2 at delay 1)")
      ("leak", po::value(&loop.leak)->default_value(loop.leak), "integrator leak per frame, [0, 1)")
      ("delay", po::value(&loop.delay)->default_value(loop.delay),
       "frames from a measurement to the command it makes (>= 1)")
      ("open-loop", "run with gain 0 (the DM stays at the scene's command)")
      ("warm-iterations", po::value(&loop.warm_iterations)->default_value(loop.warm_iterations),
       "retrieval evaluations (or, with --realtime, GS iterations; default 10 there) per warm-started frame")
      ("noise-seed", po::value(&noise_seed)->default_value(noise_seed), "detector noise seed")
      ("noiseless", "detector expectation instead of noisy frames")
      ("png", po::value(&png_dir),
       "also write DIR/residual.png (residual, open-loop and DM fitting-floor RMS in nm against "
       "time, log scale), DIR/strehl.png (Strehl against time) and DIR/mean_residual.png (the "
       "mean residual phase of the second half)")
      ("realtime", "sense with the real-time path (float GS on the scene's retrieval grid, buffers and plans "
       "made before the loop; retrieval/realtime.h) and its own push-pull interaction matrix")
      ("cold-iterations", po::value(&realtime.cold_iterations)->default_value(realtime.cold_iterations),
       "--realtime: GS iterations of the first frame (from flat)")
      ("set", po::value(&overrides)->composing(), "override a scene key (repeatable)");
  po::variables_map vm;
  if (!ParseArguments(args, options, 1, &inputs, &vm)) return kExitOk;
  if (inputs.size() != 1) throw po::error("needs SCENE.toml: nlcs loop SCENE.toml -o LOOP.h5");
  if (output_path.empty()) throw po::error("missing -o LOOP.h5");
  const bool open_loop = vm.count("open-loop") > 0;
  if (open_loop) loop.gain = 0.0;
  loop.noiseless = vm.count("noiseless") > 0;
  loop.noise_seed = noise_seed;
  const bool use_realtime = vm.count("realtime") > 0;
  // The real-time path's default: 10 GS iterations per frame (at 5 the lab-like
  // loop holds only gain ~0.3, tests/physics/loop_test.cc).
  if (use_realtime) realtime.iterations = vm["warm-iterations"].defaulted() ? 10 : loop.warm_iterations;
  CheckFlags([&] { loop.Validate(); });
  CheckFlags([&] { realtime.Validate(); });

  const Scene scene = LoadScene(inputs[0], overrides);
  if (!scene.dm.enabled) throw SceneError(Concat(inputs[0], ": the scene has no [dm]: a closed loop needs one"));
  if (!scene.turbulence.enabled) {
    throw SceneError(Concat(inputs[0], ": the scene has no [turbulence]: nothing for the loop to correct"));
  }
  const SystemSimulator sim(scene, loop.num_frames);
  std::fprintf(stderr, "interaction matrix: %d push-pull pokes ...\n", 2 * sim.dm()->num_actuators() + 1);
  ImatOptions phase_only;
  phase_only.intensity = false;  // the loop uses the phase-space matrix only
  std::unique_ptr<LoopSensor> sensor;
  std::optional<ImatRecord> imat;
  if (use_realtime) {
    phase_only.poke_iterations = 50;  // from the flat's solution: converged for a 25 nm poke
    sensor = RealtimeLoopSensor(sim, realtime, 25e-9, phase_only);
  } else {
    imat = SimulatedPushPullImat(sim, 25e-9, phase_only);
    sensor = RetrievalLoopSensor(scene, *imat, loop);
  }
  ProgressBar bar("frames", loop.num_frames);
  loop.progress = [&](int done, int) { bar.Update(done); };
  LoopRecord record;
  record.options = loop;
  record.open_loop = open_loop;
  record.sensor = use_realtime ? "realtime" : "retrieval";
  record.sensor_iterations = use_realtime ? realtime.iterations : loop.warm_iterations;
  record.frame_rate = scene.turbulence.frame_rate;
  record.pupil_pitch = sim.pupil_grid().dx;
  record.scene_toml = SceneToToml(scene);
  record.result = nlcs::RunLoop(sim, *sensor, loop);
  record.provenance = MakeProvenance("loop", args);
  record.provenance.seeds = {{"turbulence.seed", static_cast<std::int64_t>(scene.turbulence.seed)},
                             {"noise_seed", static_cast<std::int64_t>(noise_seed)}};
  WriteLoopTelemetry(OutputTarget{output_path, true, {}, "telemetry"}, record);
  const LoopResult& run = record.result;
  if (!png_dir.empty()) {
    std::filesystem::create_directories(png_dir);
    const auto png_path = [&](const char* name) {
      return (std::filesystem::path(png_dir) / name).string();
    };
    if (run.mean_residual.size() > 0) {
      const RealArray<double> inside = PupilMask(sim.pupil_amplitude());
      PictureOptions picture;
      picture.title = Concat("mean residual phase, frames ", run.mean_from, "..",
                             run.frames.size() - 1, " (gain ", loop.gain, ")");
      picture.units = "rad";
      picture.colormap = Colormap::kRedBlue;
      picture.mask = &inside;
      const std::string png = png_path("mean_residual.png");
      WritePicture(OutputTarget{png, true, {}, "picture"}, run.mean_residual, picture);
      std::printf("wrote %s\n", png.c_str());
    }
    if (!run.frames.empty()) {
      // Frame k is at time k / frame_rate (control/loop.h).
      const double nm_per_rad = run.wavelength / (2.0 * M_PI) * 1e9;
      const std::string this_run =
          open_loop ? std::string("open loop") : Concat("closed loop, gain ", loop.gain);
      LineSeries residual{this_run, {}, {}}, open{"open loop, same turbulence", {}, {}},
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
      for (LineSeries* s : {&residual, &open, &fitting, &strehl, &open_strehl}) s->x = time_ms;
      const std::string when = Concat(run.frames.size(), " frames at ", record.frame_rate, " Hz");
      LinePlotOptions plot;
      plot.title = Concat("residual wavefront RMS, ", when);
      plot.x_label = "time (ms)";
      plot.y_label = "RMS (nm)";
      plot.log_y = true;
      std::vector<LineSeries> curves = {residual};
      if (!open_loop) curves.push_back(open);  // an open-loop run's residual is that curve
      const bool any_fitting = std::any_of(fitting.y.begin(), fitting.y.end(),
                                           [](double v) { return std::isfinite(v) && v > 0.0; });
      if (any_fitting) curves.push_back(fitting);
      std::string png = png_path("residual.png");
      WriteLinePlot(OutputTarget{png, true, {}, "picture"}, curves, plot);
      std::printf("wrote %s\n", png.c_str());

      plot.title = Concat("Strehl exp(-sigma^2), ", when);
      plot.y_label = "Strehl";
      plot.log_y = false;
      curves = {strehl};
      if (!open_loop) curves.push_back(open_strehl);
      png = png_path("strehl.png");
      WriteLinePlot(OutputTarget{png, true, {}, "picture"}, curves, plot);
      std::printf("wrote %s\n", png.c_str());
    }
  }

  const LoopResult& r = record.result;
  const size_t n = r.frames.size();
  const size_t from = n / 2;  // the second half: past the loop's settling
  double closed = 0.0, open = 0.0, seconds = 0.0;
  for (size_t k = from; k < n; ++k) {
    closed += r.frames[k].residual_rms;
    open += r.frames[k].open_loop_rms;
  }
  for (const LoopFrame& t : r.frames) seconds += t.seconds;
  const double m = static_cast<double>(n - from);
  const double nm = r.wavelength / (2.0 * M_PI) * 1e9;
  std::printf("%zu frames (gain %g, leak %g, delay %d) in %.1f s, retrieval %.3f s per frame\n", n, loop.gain,
              loop.leak, loop.delay, r.seconds, seconds / static_cast<double>(n));
  std::printf("frames %zu..%zu: residual %.4g rad RMS (%.4g waves, %.4g nm), open loop %.4g rad RMS, "
              "ratio %.3g, Strehl %.3g\n", from, n - 1, closed / m, closed / m / (2.0 * M_PI), closed / m * nm,
              open / m, open / closed, std::exp(-(closed / m) * (closed / m)));
  std::printf("wrote %s\n", output_path.c_str());
  if (r.diverged) {
    std::cerr << "nlcs loop: error: " << r.divergence_reason << " (telemetry written to " << output_path << ")\n";
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace nlcs::cli
