// `nlcs acquire scene.toml -o pokes.h5`: a calibration acquisition (flat, then
// DM poke patterns) through the Camera / DM interfaces into a poke journal
// (hw/acquire.h).
#include <boost/program_options.hpp>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "core/resources.h"
#include "hw/acquire.h"
#include "hw/aravis_camera.h"
#include "hw/replay.h"
#include "hw/simulated.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "scene/units.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

namespace {

double Quantity(const std::string& option, const std::string& text, Dimension dimension) {
  try {
    return ParseQuantity(text, dimension);
  } catch (const InvalidArgument& e) {
    throw UsageError(Concat("--", option, " ", text, ": ", e.what()));
  }
}

}  // namespace

int RunAcquire(const std::vector<std::string>& args) {
  std::string scene_path, output_path, pattern_name = "pushpull", amplitude_text = "50 nm",
                                       settle_text = "1 ms", timeout_text = "1 s", replay;
  std::vector<std::string> overrides, fault_texts;
  int frames = 1, modes = 0, max_attempts = 3;
  po::options_description options(
      "usage: nlcs acquire SCENE.toml -o POKES.h5 [options]\n\n"
      "Acquires a calibration set: the flat (the scene's DM shape), then each poke\n"
      "pattern pushed and pulled by the amplitude, each the mean of --frames frames\n"
      "taken --settle after the DM command. Simulated from SCENE.toml (turbulence off,\n"
      "the detector's noise seeded by simulation.noise_seed), taken by a real camera\n"
      "(the scene's [camera] driver = \"aravis\"), or replayed from a recording. The\n"
      "DM is the scene's dm.driver: the simulated DM, or a DM plugin (dm.plugin,\n"
      "docs/dm-plugin.md), loaded and checked before anything is written.\n"
      "Every poke is written to POKES.h5 as soon as it is complete (docs/hdf5-schema.md,\n"
      "nlcs.pokes), so a killed run keeps every completed poke;\n"
      "--resume finishes it. Once complete, the file is rewritten compressed (under a\n"
      "temporary name, checked, then renamed). Faults are retried --max-attempts times per poke, then\n"
      "reported with the poke index. An existing POKES.h5 is replaced only with\n"
      "--force; the poke file is locked while it is written, so a second acquire on it\n"
      "is refused.\n\n"
      "options");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the poke file to write (required)")
      ("pattern", po::value(&pattern_name)->default_value(pattern_name),
       "pushpull (one actuator at a time), hadamard, or zernike (DM fits of Noll 2..)")
      ("amplitude", po::value(&amplitude_text)->default_value(amplitude_text),
       "DM surface per unit pattern value, with a unit (e.g. 50nm)")
      ("modes", po::value(&modes)->default_value(0),
       "zernike: number of modes from Noll 2 (0 = min(actuators - 1, 35))")
      ("frames", po::value(&frames)->default_value(1), "frames averaged per poke")
      ("settle", po::value(&settle_text)->default_value(settle_text),
       "wait after each DM command, with a unit (e.g. 1ms)")
      ("timeout", po::value(&timeout_text)->default_value(timeout_text), "wait for one frame at most")
      ("max-attempts", po::value(&max_attempts)->default_value(3), "attempts per poke before giving up")
      ("full-frames", "store whole detector frames beside the channel ROIs (larger; for a lab "
                      "that wants the raw chip, e.g. to redo the ROI cuts)")
      ("no-compress", "keep the journal's uncompressed layout when the set is complete (by "
                      "default it is rewritten shuffled + deflated, about a quarter of the size)")
      ("resume", "finish an unfinished POKES.h5 (the same scene and plan), or compress a "
                 "complete one that is not yet")
      ("force", "replace an existing POKES.h5, and acquire even where the estimates of its size "
                "or of the simulator's memory exceed what the machine has")
      ("replay", po::value(&replay),
       "play back a recording instead of simulating: a complete nlcs poke file, or a "
       "folder of FITS frames (docs/hardware.md)")
      ("noiseless", "simulated camera without noise (expected ADU)")
      ("inject-fault", po::value(&fault_texts)->composing(),
       "simulated fault KIND@POKE[xCOUNT], KIND one of timeout, dropped, corrupted, dm-refused, "
       "stuck-actuator (repeatable; for tests)")
      ("set", po::value(&overrides)->composing(),
       "override a scene key, e.g. --set simulation.noise_seed=7 (repeatable; last wins)");
  po::variables_map vm;
  if (!ParseArguments(args, options, "scene", &scene_path, &vm)) return kExitOk;
  if (scene_path.empty()) throw po::error("missing the scene file: nlcs acquire SCENE.toml -o POKES.h5");
  if (output_path.empty()) throw po::error("missing -o POKES.h5");
  if (!replay.empty() && !fault_texts.empty()) throw po::error("--inject-fault needs the simulated back end, not --replay");

  hw::AcquireRequest request;
  request.output = output_path;
  request.resume = vm.count("resume") > 0;
  request.force = vm.count("force") > 0;
  request.full_frames = vm.count("full-frames") > 0;
  request.compress = vm.count("no-compress") == 0;
  // Unset settings are the defaults, or on --resume the journal's own.
  if (!vm["pattern"].defaulted()) request.pattern = pattern_name;
  if (!vm["amplitude"].defaulted()) request.amplitude = Quantity("amplitude", amplitude_text, Dimension::kLength);
  if (!vm["frames"].defaulted()) request.frames_per_poke = frames;
  if (!vm["settle"].defaulted()) request.settle_time = Quantity("settle", settle_text, Dimension::kTime);
  request.num_modes = modes;
  request.frame_timeout = Quantity("timeout", timeout_text, Dimension::kTime);
  request.max_attempts = max_attempts;
  hw::SimulatedBackEndOptions simulated;
  simulated.noiseless = vm.count("noiseless") > 0;
  simulated.force = request.force;
  CheckFlags([&] {
    request.Validate();
    for (const std::string& t : fault_texts) simulated.faults.push_back(hw::ParseFaultSpec(t));
  });

  const Scene scene = LoadScene(scene_path, overrides);
  if (!replay.empty() && scene.camera.driver != "simulated") {
    throw po::error(Concat("--replay plays a recording, not the scene's camera.driver = \"",
                           scene.camera.driver, "\": drop one of them"));
  }
  if (!replay.empty() && scene.dm.driver == "plugin") {
    throw InvalidArgument(Concat("--replay plays a recording's DM commands, but dm.driver = \"plugin\" would "
                                 "command the mirror of ", scene.dm.plugin,
                                 ": drop --replay, or replay with --set dm.driver=simulated"));
  }
  request.inputs = SceneSourceFiles(scene_path);
  if (!replay.empty()) request.inputs.push_back(replay);
  request.provenance = MakeProvenance("acquire", args);
  ProgressDisplay progress;
  request.progress = progress.Sink();
  const hw::BackEndFactory back_end = [&](const Scene& s) -> std::unique_ptr<hw::BackEnd> {
    if (replay.empty() && s.camera.driver == "aravis") {
      // The camera opens first: a missing one costs no simulator.
      std::unique_ptr<hw::Camera> camera = hw::MakeAravisCamera(s);
      return hw::WithCamera(hw::MakeSimulatedBackEnd(s, simulated), std::move(camera));
    }
    if (replay.empty()) return hw::MakeSimulatedBackEnd(s, simulated);
    return hw::MakeReplayBackEnd(s, replay, hw::SceneDmActuators(s));
  };
  const hw::AcquireOutcome outcome = hw::Acquire(scene, request, back_end);
  progress.Finish();
  const hw::AcquisitionSummary& summary = outcome.summary;
  std::cout << "wrote " << output_path << ": " << summary.completed << " pokes (" << outcome.pattern << ", "
            << outcome.amplitude * 1e9 << " nm, " << outcome.frames_per_poke << " frame(s) each)";
  if (summary.already_done == summary.planned) {
    std::cout << ", all acquired before";
  } else if (summary.already_done > 0) {
    std::cout << ", resumed after poke " << summary.already_done - 1;
  }
  if (summary.faults > 0) std::cout << ", " << summary.faults << " fault(s) retried";
  if (outcome.compression && outcome.compression->compressed) {
    std::cout << "; compressed " << FormatBytes(outcome.compression->bytes_before) << " -> "
              << FormatBytes(outcome.compression->bytes_after) << " in "
              << FormatSeconds(outcome.compression->seconds);
  }
  std::cout << "\n";
  return kExitOk;
}

}  // namespace nlcs::cli
