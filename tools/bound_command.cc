// `nlcs bound SCENE.toml`: the Cramer-Rao bound on the retrieved wavefront's
// leading Zernike modes at the scene's photon budget (pipeline/bound.h).
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <numbers>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/json.h"
#include "pipeline/bound.h"
#include "scene/parse.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

namespace {

constexpr double kWave = 2.0 * std::numbers::pi;  // rad per wave

void PrintBound(const Scene& scene, const SceneBound& b) {
  const ModalBound& m = b.bound;
  std::printf("Cramer-Rao bound, scene %s at %.4g photons per frame, Noll modes 2..%d (truth %.4f waves RMS):\n",
              scene.name.c_str(), b.photons_per_frame, m.noll.back(), b.truth_rms_rad / kWave);
  std::printf("residual >= %.3g waves RMS over the pupil (%.3g without tip/tilt)\n", m.rms_rad / kWave,
              m.rms_rad_no_tilt / kWave);
  std::printf("per mode (waves RMS):");
  for (size_t j = 0; j < m.noll.size(); ++j) {
    std::printf("%s Z%d %.3g", j % 6 == 0 ? "\n " : "", m.noll[j], m.sigma_rad[j] / kWave);
  }
  std::printf("\nelectrons on the retrieval grid per plane:");
  for (double c : m.plane_electrons) std::printf(" %.4g", c);
  std::printf("\n");
}

nlohmann::json BoundJson(const Scene& scene, const SceneBound& b) {
  const ModalBound& m = b.bound;
  std::vector<double> sigma;
  for (double s : m.sigma_rad) sigma.push_back(s / kWave);
  return {{"scene", scene.name},
          {"photons_per_frame", b.photons_per_frame},
          {"modes", m.noll.back()},
          {"noll", m.noll},
          {"sigma_waves", sigma},
          {"rms_waves", m.rms_rad / kWave},
          {"rms_waves_no_tilt", m.rms_rad_no_tilt / kWave},
          {"truth_rms_waves", b.truth_rms_rad / kWave},
          {"plane_electrons", m.plane_electrons},
          {"warnings", b.warnings}};
}

}  // namespace

int RunBound(const std::vector<std::string>& args) {
  std::string scene_path;
  std::vector<std::string> overrides;
  int modes = 36;
  po::options_description options(
      "usage: nlcs bound SCENE.toml [--set k=v] [--modes J] [--json]\n\n"
      "The Cramer-Rao bound on the retrieved wavefront's Noll Zernike modes 2..J:\n"
      "the least standard deviation any unbiased retrieval can reach for each mode,\n"
      "and the least residual RMS over the pupil (with and without tip/tilt), from\n"
      "the Fisher information of the likelihood misfit's forward model (the stretched\n"
      "planes, photon shot noise plus read, quantisation and dark noise) at the\n"
      "scene's true wavefront and photons_per_frame. It leaves out the modes above J,\n"
      "the stretch's correlation of neighbouring cells' noise and the estimator's bias\n"
      "(retrieval/bound.h). Flux curve: --set source.photons_per_frame=1e6.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("set", po::value(&overrides)->composing(), "override a scene key (repeatable)")
      ("modes", po::value(&modes)->default_value(modes), "the highest Noll index J (>= 2; piston is left out)")
      ("json", "print the bound as JSON on stdout");
  po::variables_map vm;
  if (!ParseArguments(args, options, "scene", &scene_path, &vm)) return kExitOk;
  if (scene_path.empty()) throw po::error("missing the scene file: nlcs bound SCENE.toml");
  if (modes < 2) {
    throw UsageError(Concat("--modes ", modes, ": must be >= 2 (Noll 2..J; piston, mode 1, moves no count)"));
  }
  const Scene scene = LoadScene(scene_path, overrides);
  const SceneBound bound = SceneZernikeBound(scene, modes);
  for (const std::string& w : bound.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (vm.count("json")) {
    std::cout << DumpJson(BoundJson(scene, bound));
  } else {
    PrintBound(scene, bound);
  }
  return kExitOk;
}

}  // namespace nlcs::cli
