// `nlcs acquire scene.toml -o pokes.h5`: a calibration acquisition (flat, then
// DM poke patterns) through the Camera / DM interfaces into a poke journal.
#include <boost/program_options.hpp>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "hw/replay.h"
#include "hw/sequencer.h"
#include "hw/simulated.h"
#include "io/pokes.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/units.h"
#include "sim/pupil.h"
#include "sim/system.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"
#include "tools/version.h"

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
      "the detector's noise seeded by simulation.noise_seed) or replayed from a\n"
      "recording. Every poke is written to POKES.h5 as soon as it is complete\n"
      "(docs/hdf5-schema.md, nlcs.pokes), so a killed run keeps every completed poke;\n"
      "--resume finishes it. Faults are retried --max-attempts times per poke, then\n"
      "reported with the poke index. An existing POKES.h5 is never overwritten.\n\n"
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
      ("resume", "finish an unfinished POKES.h5 (the same scene and plan)")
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
  const bool resume = vm.count("resume") > 0;
  if (!replay.empty() && !fault_texts.empty()) throw po::error("--inject-fault needs the simulated back end, not --replay");

  std::vector<hw::FaultSpec> faults;
  for (const std::string& t : fault_texts) faults.push_back(hw::ParseFaultSpec(t));

  // A resume finishes the file's plan: unless given, its settings are the file's.
  std::optional<PokeReader> previous;
  if (resume) {
    if (!std::filesystem::exists(output_path)) {
      throw IoError(Concat(output_path, ": does not exist, nothing to resume (drop --resume to start)"));
    }
    previous.emplace(output_path);
    const PokeHeader& h = previous->header();
    if (vm["pattern"].defaulted() && h.pattern != "replay") pattern_name = h.pattern;
    if (vm["amplitude"].defaulted()) amplitude_text = FormatQuantity(h.amplitude, Dimension::kLength);
    if (vm["frames"].defaulted()) frames = h.frames_per_poke;
    if (vm["settle"].defaulted()) settle_text = FormatQuantity(h.settle_time, Dimension::kTime);
  } else if (std::filesystem::exists(output_path)) {
    throw IoError(Concat(output_path, ": already exists; nlcs will not overwrite it (finish it with "
                         "--resume, or choose another name)"));
  }

  hw::PlanOptions plan_options;
  plan_options.amplitude = Quantity("amplitude", amplitude_text, Dimension::kLength);
  plan_options.num_modes = modes;
  hw::SequencerOptions seq;
  seq.frames_per_poke = frames;
  seq.settle_time = Quantity("settle", settle_text, Dimension::kTime);
  seq.frame_timeout = Quantity("timeout", timeout_text, Dimension::kTime);
  seq.max_attempts = max_attempts;
  CheckFlags([&] { seq.Validate(); });

  Scene scene = LoadScene(scene_path, overrides);
  scene.turbulence.enabled = false;  // calibration pokes are taken without turbulence

  PokeHeader header;
  header.scene_name = scene.name;
  header.scene_toml = SceneToToml(scene);
  header.provenance = MakeProvenance("acquire", args);
  header.settle_time = seq.settle_time;

  std::unique_ptr<SystemSimulator> sim;
  hw::SimulatedBench bench;
  std::shared_ptr<hw::Recording> recording;
  std::unique_ptr<hw::Camera> replay_camera;
  std::unique_ptr<hw::DmDevice> replay_dm;
  hw::Camera* camera = nullptr;
  hw::DmDevice* dm = nullptr;
  hw::AcquisitionPlan plan;
  if (!replay.empty()) {
    if (std::filesystem::is_directory(replay)) {
      recording = std::make_shared<hw::Recording>(hw::LoadFitsFolderRecording(replay, scene.detector));
    } else {
      recording = std::make_shared<hw::Recording>(hw::LoadPokeFileRecording(replay));
    }
    if (recording->nx != scene.detector.nx || recording->ny != scene.detector.ny) {
      throw IoError(Concat(replay, ": frames of ", recording->nx, "x", recording->ny,
                           " pixels, the scene's detector is ", scene.detector.nx, "x",
                           scene.detector.ny, "; replay with the scene the frames were taken with"));
    }
    if (!scene.dm.enabled) {
      throw IoError(Concat(scene_path, ": the scene has no [dm]; replay needs the DM the pokes were made with"));
    }
    const DeformableMirror scene_dm(scene.dm, PupilGrid(scene.relay.beam_diameter, scene.simulation.pupil_samples),
                                    scene.relay.beam_diameter);
    if (recording->commands.cols() != scene_dm.num_actuators()) {
      throw IoError(Concat(replay, ": commands for ", recording->commands.cols(), " actuators, the scene's DM has ",
                           scene_dm.num_actuators(), "; replay with the scene the pokes were made with"));
    }
    replay_camera = std::make_unique<hw::ReplayCamera>(recording);
    replay_dm = std::make_unique<hw::ReplayDm>(recording, scene.dm.stroke);
    camera = replay_camera.get();
    dm = replay_dm.get();
    plan.pattern = recording->pattern;
    plan.amplitude = recording->amplitude;
    plan.commands = recording->commands;
    plan.patterns = recording->patterns;
    header.frames_per_poke = recording->frames_per_poke;
    header.settle_time = recording->settle_time;
    header.source = recording->source;
    seq.frames_per_poke = 1;  // a recorded frame is already the mean of its frames
    seq.settle_time = 0.0;
  } else {
    sim = std::make_unique<SystemSimulator>(scene, 1);
    hw::SimulatedBenchOptions bench_options;
    bench_options.noise_seed = scene.simulation.noise_seed;
    bench_options.noiseless = vm.count("noiseless") > 0;
    bench_options.faults = faults;
    bench = hw::MakeSimulatedBench(*sim, bench_options);
    camera = bench.camera.get();
    dm = bench.dm.get();
    plan_options.pattern = hw::ParsePattern(pattern_name);
    plan = hw::MakePlan(*sim->dm(), sim->BaseCommand(), plan_options);
    header.frames_per_poke = seq.frames_per_poke;
    header.source = camera->Describe();
    header.provenance.seeds = {
        {"simulation.noise_seed", static_cast<std::int64_t>(scene.simulation.noise_seed)}};
  }
  header.channels = ChannelRecords(DeriveLayout(scene), scene.detector.pixel_pitch);
  header.detector_nx = camera->sensor_nx();
  header.detector_ny = camera->sensor_ny();
  header.pixel_pitch = camera->pixel_pitch();
  header.bias = camera->bias_adu();
  header.gain = camera->settings().gain;
  header.pattern = plan.pattern;
  header.amplitude = plan.amplitude;
  header.num_actuators = dm->num_actuators();
  header.commands = plan.commands;
  header.patterns = plan.patterns;

  std::optional<PokeWriter> writer;
  if (resume) {
    for (const auto& [name, seed] : previous->header().provenance.seeds) {
      for (const auto& [now_name, now_seed] : header.provenance.seeds) {
        if (name == now_name && seed != now_seed) {
          throw IoError(Concat(output_path, ": was acquired with ", name, " = ", seed, ", this run has ",
                               now_seed, "; resume with the same seed"));
        }
      }
    }
    // The rest of the file must come from the same system, or it would not be one acquisition.
    if (previous->header().scene_toml != header.scene_toml) {
      throw IoError(Concat(output_path, ": was acquired with another scene (or other --set values); "
                           "resume with the same scene and overrides"));
    }
    if (previous->header().source != header.source) {
      throw IoError(Concat(output_path, ": was acquired from '", previous->header().source,
                           "', this run from '", header.source, "'; resume with the same back end"));
    }
    if (previous->header().frames_per_poke != header.frames_per_poke) {
      throw IoError(Concat(output_path, ": averages ", previous->header().frames_per_poke,
                           " frames per poke, this run ", header.frames_per_poke,
                           "; resume with the same --frames"));
    }
    writer.emplace(PokeWriter::Resume(output_path, plan.commands));
  } else {
    writer.emplace(PokeWriter::Create(output_path, header));
  }

  ProgressBar progress("acquire", writer->num_planned());
  progress.Update(writer->num_completed());
  const hw::AcquisitionSummary summary = hw::RunAcquisition(
      *camera, *dm, *writer, plan, seq, [&](int done, int) { progress.Update(done); });
  std::cout << "wrote " << output_path << ": " << summary.completed << " pokes (" << plan.pattern
            << ", " << plan.amplitude * 1e9 << " nm, " << header.frames_per_poke << " frame(s) each)";
  if (summary.already_done > 0) std::cout << ", resumed after poke " << summary.already_done - 1;
  if (summary.faults > 0) std::cout << ", " << summary.faults << " fault(s) retried";
  std::cout << "\n";
  return kExitOk;
}

}  // namespace nlcs::cli
