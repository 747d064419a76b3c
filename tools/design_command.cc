// `nlcs design scene.toml`: channels, detector layout, footprint, warnings;
// JSON, SVG and the splitter optimiser.
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "design/optimize.h"
#include "design/report.h"
#include "core/error.h"
#include "core/files.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

int RunDesign(const std::vector<std::string>& args) {
  std::string scene_path, svg_path, output_path;
  std::vector<std::string> overrides;
  po::options_description options(
      "usage: nlcs design SCENE.toml [options]\n\n"
      "Derives every channel of the sensor described by SCENE.toml through the ABCD\n"
      "engine (path, physical and reduced length, A B C D, z_eff, S, regime, N_F,\n"
      "sampling limit, beam on the detector, ROI, flux), the splitter footprint beside\n"
      "a lens-less free-space sensor reaching the same z_eff, and warnings. An existing\n"
      "--svg or -o file is replaced only with --force, never the scene itself.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("json", "print the report as JSON on stdout instead of the table")
      ("svg", po::value(&svg_path), "write a to-scale SVG drawing of the layout to this file")
      ("optimize", "search the cascade geometry (NLopt COBYLA) for the smallest splitter meeting "
                   "design.target_z_eff and every constraint; needs -o")
      ("output,o", po::value(&output_path), "with --optimize: write the optimised scene (TOML) here")
      ("force", "replace existing --svg / -o files")
      ("set", po::value(&overrides)->composing(),
       "override a scene key, e.g. --set lens.focal_length=\"500 mm\" (repeatable; last wins)");
  po::variables_map vm;
  if (!ParseArguments(args, options, "scene", &scene_path, &vm)) return kExitOk;
  if (scene_path.empty()) throw po::error("missing the scene file: nlcs design SCENE.toml");
  if (vm.count("optimize") && output_path.empty()) {
    throw po::error("--optimize needs -o OUT.toml for the optimised scene");
  }
  if (!vm.count("optimize") && !output_path.empty()) {
    throw po::error("-o is the output of --optimize; add --optimize or drop -o");
  }

  // Design reports ROIs that leave the chip or overlap instead of refusing the scene.
  const Scene scene = LoadScene(scene_path, overrides, RoiRule::kReport);
  const bool force = vm.count("force") > 0;
  const std::vector<std::string> inputs = SceneSourceFiles(scene_path);
  const OutputTarget optimised{output_path, force, inputs, "optimised scene"};
  const OutputTarget drawing{svg_path, force, inputs, "drawing"};
  if (vm.count("optimize")) {
    CheckOutput(optimised);
    const OptimizeSummary result = OptimizeSplitter(scene);
    std::printf("%s\n", result.message.c_str());
    std::printf("evaluations %d, stopped: %s\n", result.evaluations, result.termination.c_str());
    std::printf("constraint margins at the result (>= 0 is met; within %g of 0 counts as met):\n", kMarginTolerance);
    for (const ConstraintMargin& m : result.margins) {
      // A met margin within the optimiser's tolerance of 0 is 0 (met), not -1e-16.
      const double shown = m.met() && std::abs(m.margin) <= kMarginTolerance ? 0.0 : m.margin;
      std::printf("  %-60s %12.5g %-8s %s\n", m.name.c_str(), shown, m.unit.c_str(),
                  m.met() ? "met" : "VIOLATED");
    }
    std::printf("splitter volume before: %.5g cm^3, after: %.5g cm^3\n", result.volume_before * 1e6,
                result.volume_after * 1e6);
    if (!result.feasible) {
      throw InvalidArgument(Concat(result.message, "; ", output_path, " not written (the margins above "
                                   "show what fails: relax design.target_z_eff or the constraints)"));
    }
    // The user's file with only the optimised keys (and --set) changed: comments and includes stay.
    auto folder = [](const std::string& file) {
      const std::string d = std::filesystem::path(file).parent_path().string();
      return d.empty() ? std::string(".") : d;
    };
    const std::string original = ReadRegularFile(scene_path, "scene file", 16u << 20);  // scene/parse.h's cap
    WriteFileAtomically(optimised, OptimizedSceneText(original, scene_path, folder(scene_path),
                                                      folder(output_path), overrides, result.scene));
    std::printf("wrote %s\n", output_path.c_str());
    return kExitOk;
  }
  if (!svg_path.empty()) CheckOutput(drawing);
  const DesignReport report = MakeDesignReport(scene);
  if (!svg_path.empty()) WriteFileAtomically(drawing, DesignSvg(scene, report));
  if (vm.count("json")) {
    std::cout << DesignJson(scene, report);
  } else {
    std::cout << DesignTable(scene, report);
    if (!svg_path.empty()) std::cout << "wrote " << svg_path << "\n";
  }
  return kExitOk;
}

}  // namespace nlcs::cli
