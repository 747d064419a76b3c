#include "calib/calibrate.h"

#include <filesystem>
#include <sstream>

#include "calib/estimate.h"
#include "calib/scene_update.h"
#include "core/error.h"
#include "core/files.h"
#include "core/resources.h"
#include "io/pokes.h"
#include "scene/parse.h"
#include "scene/sources.h"

namespace nlcs {

namespace fs = std::filesystem;

CalibrateOutcome Calibrate(const CalibrateRequest& request) {
  request.fit.Validate();
  const Scene scene = LoadScene(request.scene_path, request.overrides);
  std::vector<std::string> inputs = SceneSourceFiles(request.scene_path);
  inputs.push_back(request.pokes_path);
  CalibrateOutcome outcome;
  outcome.report_path =
      request.report_path.empty()
          ? fs::path(request.output_path).replace_extension(".report.txt").string()
          : request.report_path;
  const OutputTarget scene_target{request.output_path, request.force, inputs, "calibrated scene"};
  const OutputTarget report_target{outcome.report_path, request.force, inputs, "report"};
  CheckOutputs({scene_target, report_target});
  CheckResources(EstimateCalibrationFit(scene, request.fit), "the calibration fit", "",
                 request.force);

  const PokeReader reader(request.pokes_path);
  const PokeSet pokes = LoadPokeSet(reader, request.allow_incomplete);
  CalibrationFitOptions fit = request.fit;
  fit.frames_per_poke = reader.header().frames_per_poke;
  std::vector<Roi> rois;
  for (const ChannelRecord& c : reader.header().channels) rois.push_back(c.roi);
  outcome.summary = FitCalibration(scene, pokes, rois, fit);

  const Provenance& prov = request.provenance;
  std::ostringstream header;
  header << "Calibrated by nlcs " << prov.nlcs_version << " (git " << prov.git_commit << ") at "
         << prov.utc_time << "\nfrom " << request.pokes_path << " (" << pokes.images.size()
         << " pokes, pattern " << pokes.pattern << "), reduced chi^2 "
         << outcome.summary.reduced_chi2 << ", seed " << fit.seed
         << "\ncommand: " << prov.command_line;
  const std::string base_dir = fs::path(request.scene_path).parent_path().string();
  // A scene is text of at most 16 MiB (scene/parse.h).
  const std::string original = ReadRegularFile(request.scene_path, "scene file", 16u << 20);
  const std::string text =
      UpdateSceneText(original, request.scene_path, base_dir.empty() ? "." : base_dir,
                      outcome.summary.calibrated, header.str());
  outcome.report = CalibrationReport(outcome.summary) + "\n" + header.str() + "\n";
  WriteFileAtomically(report_target, outcome.report);
  WriteFileAtomically(scene_target, text);
  return outcome;
}

}  // namespace nlcs
