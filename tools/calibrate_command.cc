// `nlcs calibrate scene.toml pokes.h5 -o calibrated.toml`: fit plane
// distances, focal length, per-channel nuisances and DM registration to a
// poke acquisition; write the scene back with only the fitted values changed.
#include <boost/program_options.hpp>
#include <iostream>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "core/error.h"
#include "scene/units.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

int RunCalibrate(const std::vector<std::string>& args) {
  std::vector<std::string> inputs;
  CalibrateRequest request;
  CalibrationFitOptions& fit = request.fit;
  std::string z_range = "10 mm", shift_range = "10";
  double focal_percent = 5.0;
  po::options_description options(
      "usage: nlcs calibrate SCENE.toml POKES.h5 -o CALIBRATED.toml [options]\n\n"
      "Fits, with NLopt, the channels' plane distances (as detector-plane offsets) and\n"
      "the lens focal length, plus per-channel centre shift, rotation, flux (and pixel\n"
      "scale on request) and the DM-to-pupil registration (shift, rotation,\n"
      "magnification), by matching the simulator's images of the flat and the DM pokes\n"
      "in POKES.h5 (from nlcs acquire) to the measured ones: a global CRS2 stage on f and\n"
      "z, then BOBYQA on everything; 1-sigma uncertainties from the Jacobian.\n"
      "CALIBRATED.toml is SCENE.toml with only the fitted values changed (comments kept);\n"
      "a report goes beside it (CALIBRATED.report.txt) and to stdout. Neither may be\n"
      "an input; an existing one is replaced only with --force.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&request.output_path), "the calibrated scene to write (required)")
      ("report", po::value(&request.report_path), "report file (default: OUTPUT with .report.txt)")
      ("force", "replace existing outputs, and fit even where the memory estimate exceeds what the "
                "machine has")
      ("z-range", po::value(&z_range)->default_value(z_range), "search range of each plane offset, +-")
      ("focal-range-percent", po::value(&focal_percent)->default_value(focal_percent),
       "search range of the focal length, +- percent")
      ("shift-range", po::value(&shift_range)->default_value(shift_range),
       "search range of each centre shift, +- pixels")
      ("max-pokes", po::value(&fit.max_pokes)->default_value(fit.max_pokes),
       "pokes used besides the flat (spread over the set)")
      ("global-evaluations", po::value(&fit.global_evaluations)->default_value(fit.global_evaluations),
       "CRS2 evaluations (0 skips the global stage)")
      ("local-evaluations", po::value(&fit.local_evaluations)->default_value(fit.local_evaluations),
       "BOBYQA evaluations")
      ("fit-pixel-scale", "also fit a per-channel pixel scale (degenerate with f; see docs/calibration.md)")
      ("no-rotation", "hold the channel rotations")
      ("no-registration", "hold the DM registration")
      ("no-focal-length", "hold the focal length")
      ("model-pupil-samples", po::value(&fit.model_pupil_samples)->default_value(0),
       "pupil samples of the model (0 = the scene's simulation.pupil_samples, at most 128)")
      ("model-oversample", po::value(&fit.model_oversample)->default_value(0),
       "pixel oversampling of the model (0 = the scene's)")
      ("model-binning", po::value(&fit.model_binning)->default_value(0),
       "camera pixels summed b x b per model pixel (0 = automatic, see docs/calibration.md)")
      ("threads", po::value(&fit.threads)->default_value(fit.threads), "threads computing the model")
      ("seed", po::value(&fit.seed)->default_value(fit.seed), "seed of the global stage")
      ("allow-incomplete", "fit an unfinished acquisition's completed pokes")
      ("set", po::value(&request.overrides)->composing(), "override a scene key (repeatable)");
  po::variables_map vm;
  if (!ParseArguments(args, options, 2, &inputs, &vm)) return kExitOk;
  if (inputs.size() != 2) {
    throw UsageError("nlcs calibrate needs SCENE.toml and POKES.h5 (see 'nlcs calibrate --help')");
  }
  if (request.output_path.empty()) throw UsageError("missing -o CALIBRATED.toml (see 'nlcs calibrate --help')");
  CheckFlags([&] {
    fit.z_range = ParseQuantity(z_range, Dimension::kLength);
    fit.shift_range = ParseQuantity(shift_range, Dimension::kDimensionless);
  });
  fit.focal_range = focal_percent / 100.0;
  fit.fit_pixel_scale = vm.count("fit-pixel-scale") > 0;
  fit.fit_rotation = vm.count("no-rotation") == 0;
  fit.fit_registration = vm.count("no-registration") == 0;
  fit.fit_focal_length = vm.count("no-focal-length") == 0;
  CheckFlags([&] { fit.Validate(); });
  request.scene_path = inputs[0];
  request.pokes_path = inputs[1];
  request.allow_incomplete = vm.count("allow-incomplete") > 0;
  request.force = vm.count("force") > 0;
  request.provenance = MakeProvenance("calibrate", args);

  ProgressDisplay progress;
  fit.progress = progress.Sink();
  const CalibrateOutcome outcome = Calibrate(request);
  progress.Finish();
  std::cout << outcome.report << "wrote " << request.output_path << " and " << outcome.report_path << "\n";
  return kExitOk;
}

}  // namespace nlcs::cli
