// `nlcs simulate scene.toml -o run.h5`: the full system, frame by frame, into an HDF5 dataset.
#include <boost/program_options.hpp>
#include <iostream>
#include <string>
#include <vector>

#include "core/files.h"
#include "core/resources.h"
#include "pipeline/simulate.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"
#include "tools/version.h"

namespace nlcs::cli {
namespace po = boost::program_options;

std::string CommandLine(const std::string& command, const std::vector<std::string>& args) {
  std::string line = "nlcs " + command;
  for (const std::string& a : args) {
    const bool quote = a.find_first_of(" \t\"'") != std::string::npos;
    line += quote ? " '" + a + "'" : " " + a;
  }
  return line;
}

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args) {
  return {kVersion, kGitCommit, CommandLine(command, args), UtcNow(), {}};
}

void PrintSimulationReport(const std::string& path, const Scene& scene, const SimulationReport& r) {
  std::cout << "wrote " << path << ": " << r.frames << " frame(s) of " << scene.detector.nx << "x"
            << scene.detector.ny << ", " << r.channels << " channels";
  if (r.dm_residual_waves) {
    std::cout << "; DM fit residual " << *r.dm_residual_waves << " waves RMS, " << r.dm_clipped
              << " actuator(s) at the stroke limit";
  }
  std::cout << "\n";
}

int RunSimulate(const std::vector<std::string>& args) {
  std::string scene_path, output_path;
  std::vector<std::string> overrides;
  int frames = 1;
  po::options_description options(
      "usage: nlcs simulate SCENE.toml -o RUN.h5 [options]\n\n"
      "Simulates the whole system of SCENE.toml: turbulence (frozen flow) and the DM\n"
      "make the pupil phase; each channel's detector image is computed by the exact\n"
      "paraxial (matrix Collins) route for its own ray matrix, integrated over pixels;\n"
      "the detector adds photon, dark and read noise. Frames, ROI images, truth, the\n"
      "resolved scene and provenance go to RUN.h5 (docs/hdf5-schema.md), written under\n"
      "a temporary name and renamed when complete. An existing RUN.h5 is replaced only\n"
      "with --force, never a file the scene is read from; a run whose memory or disk\n"
      "estimate exceeds the machine's is refused before it starts.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the dataset to write (required)")
      ("force", "replace an existing dataset, and simulate even where the memory or disk estimate "
                "exceeds what the machine has")
      ("frames", po::value(&frames)->default_value(1), "number of frames (frozen-flow time steps)")
      ("noiseless", "store the expected ADU (float) instead of noisy 16-bit frames")
      ("set", po::value(&overrides)->composing(),
       "override a scene key, e.g. --set turbulence.seed=7 (repeatable; last wins)");
  po::variables_map vm;
  if (!ParseArguments(args, options, "scene", &scene_path, &vm)) return kExitOk;
  if (scene_path.empty()) throw po::error("missing the scene file: nlcs simulate SCENE.toml -o RUN.h5");
  if (output_path.empty()) throw po::error("missing -o RUN.h5");
  if (frames < 1) throw po::error("--frames must be >= 1");

  const bool force = vm.count("force") > 0, noiseless = vm.count("noiseless") > 0;

  const Scene scene = LoadScene(scene_path, overrides);
  const OutputTarget target{output_path, force, SceneSourceFiles(scene_path), "dataset"};
  CheckOutput(target);
  CheckResources(EstimateSimulateToFile(scene, frames, noiseless), "the simulation", output_path, force);
  ProgressDisplay progress;
  const SimulationReport report =
      SimulateToFile(scene, target, frames, noiseless, MakeProvenance("simulate", args), progress.Sink());
  progress.Finish();
  PrintSimulationReport(output_path, scene, report);
  return kExitOk;
}

}  // namespace nlcs::cli
