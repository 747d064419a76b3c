// `nlcs loop scene.toml -o loop.h5`: the closed AO loop on a simulated system
// (control/loop.h), its telemetry to HDF5 (control/telemetry.h).
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "control/run.h"
#include "core/error.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

int RunLoop(const std::vector<std::string>& args) {
  std::vector<std::string> inputs, overrides;
  LoopRunRequest request;
  LoopOptions& loop = request.loop;
  RealtimeOptions& realtime = request.realtime_options;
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
      "stopped, written and reported: exit code 1. Existing outputs are replaced only\n"
      "with --force.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&request.output_path), "the telemetry file to write (HDF5, required)")
      ("force", "replace existing outputs, and run even where the memory estimate exceeds what the "
                "machine has")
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
      ("png", po::value(&request.png_dir),
       "also write DIR/residual.svg (residual, open-loop and DM fitting-floor RMS in nm against "
       "time, log scale), DIR/strehl.svg (Strehl against time) and DIR/mean_residual.png (the "
       "mean residual phase of the second half)")
      ("realtime", "sense with the real-time path (float GS on the scene's retrieval grid, buffers and plans "
       "made before the loop; retrieval/realtime.h) and its own push-pull interaction matrix")
      ("cold-iterations", po::value(&realtime.cold_iterations)->default_value(realtime.cold_iterations),
       "--realtime: GS iterations of the first frame (from flat)")
      ("set", po::value(&overrides)->composing(), "override a scene key (repeatable)");
  po::variables_map vm;
  if (!ParseArguments(args, options, 1, &inputs, &vm)) return kExitOk;
  if (inputs.size() != 1) throw po::error("needs SCENE.toml: nlcs loop SCENE.toml -o LOOP.h5");
  if (request.output_path.empty()) throw po::error("missing -o LOOP.h5");
  request.open_loop = vm.count("open-loop") > 0;
  if (request.open_loop) loop.gain = 0.0;
  loop.noiseless = vm.count("noiseless") > 0;
  loop.noise_seed = noise_seed;
  request.realtime = vm.count("realtime") > 0;
  // The real-time path's default: 10 GS iterations per frame (at 5 the lab-like
  // loop holds only gain ~0.3, tests/physics/loop_test.cc).
  if (request.realtime) realtime.iterations = vm["warm-iterations"].defaulted() ? 10 : loop.warm_iterations;
  CheckFlags([&] { loop.Validate(); });
  CheckFlags([&] { realtime.Validate(); });
  request.force = vm.count("force") > 0;

  const Scene scene = LoadScene(inputs[0], overrides);
  request.scene_path = inputs[0];
  request.inputs = SceneSourceFiles(inputs[0]);
  request.provenance = MakeProvenance("loop", args);
  ProgressDisplay progress;
  request.status = [&](const std::string& line) { progress.Message(line); };
  loop.progress = progress.Sink();
  const LoopRunOutcome outcome = RunClosedLoop(scene, request);
  progress.Finish();
  for (const std::string& png : outcome.pictures) std::printf("wrote %s\n", png.c_str());

  const LoopResult& r = outcome.record.result;
  const LoopStatistics s = SummarizeLoop(r);
  const double nm = r.wavelength / (2.0 * M_PI) * 1e9;
  std::printf("%zu frames (gain %g, leak %g, delay %d) in %.1f s, retrieval %.3f s per frame\n", s.frames,
              loop.gain, loop.leak, loop.delay, r.seconds, s.retrieval_seconds);
  std::printf("frames %zu..%zu: residual %.4g rad RMS (%.4g waves, %.4g nm), open loop %.4g rad RMS, "
              "ratio %.3g, Strehl %.3g\n", s.from, s.frames - 1, s.residual_rms, s.residual_rms / (2.0 * M_PI),
              s.residual_rms * nm, s.open_loop_rms, s.open_loop_rms / s.residual_rms, s.strehl);
  std::printf("wrote %s\n", request.output_path.c_str());
  if (r.diverged) {
    std::cerr << "nlcs loop: error: " << r.divergence_reason << " (telemetry written to " << request.output_path
              << ")\n";
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace nlcs::cli
