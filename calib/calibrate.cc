#include "calib/calibrate.h"

#include <cmath>
#include <filesystem>
#include <map>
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

namespace {

// The flat and the pokes the fit uses (CalibrationPokes), each checked as
// the reader reads it: a 281-poke lab set is 6.8 GB of images in double,
// the fit's eight pokes 0.2 GB.
PokeSet LoadFittedPokes(const PokeReader& reader, const Scene& scene,
                        const CalibrationFitOptions& fit, bool allow_incomplete) {
  if (reader.num_completed() < 1) {
    throw IoError(Concat(reader.path(), ": holds no completed poke, not even the flat; acquire it "
                         "with nlcs acquire"));
  }
  std::vector<int> rows{0};
  for (int p : CalibrationPokes(scene, reader.header().patterns.topRows(reader.num_completed()), fit)) {
    rows.push_back(p);
  }
  return LoadPokeSet(reader, allow_incomplete, rows);
}

}  // namespace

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
  const PokeSet pokes = LoadFittedPokes(reader, scene, request.fit, request.allow_incomplete);
  CalibrationFitOptions fit = request.fit;
  fit.frames_per_poke = reader.header().frames_per_poke;
  fit.max_pokes = static_cast<int>(pokes.images.size()) - 1;  // the loaded ones are the chosen ones
  std::vector<Roi> rois;
  for (const ChannelRecord& c : reader.header().channels) rois.push_back(c.roi);
  outcome.summary = FitCalibration(scene, pokes, rois, fit);
  // Back to the poke file's numbering.
  const std::vector<int> chosen =
      CalibrationPokes(scene, reader.header().patterns.topRows(reader.num_completed()), request.fit);
  for (int& p : outcome.summary.pokes_used) p = chosen[p - 1];

  const Provenance& prov = request.provenance;
  std::ostringstream header;
  header << "Calibrated by nlcs " << prov.nlcs_version << " (git " << prov.git_commit << ") at "
         << prov.utc_time << "\nfrom " << request.pokes_path << " (" << reader.num_completed()
         << " pokes in the file, " << pokes.images.size() << " fitted, pattern " << pokes.pattern
         << "), chi^2 per dof " << outcome.summary.initial_reduced_chi2 << " nominal -> "
         << outcome.summary.reduced_chi2 << " fitted, seed " << fit.seed
         << "\nuncertainties: 1-sigma from the Jacobian at the optimum, scaled by chi^2 per dof"
         << "\ncommand: " << prov.command_line;
  const std::string base_dir = fs::path(request.scene_path).parent_path().string();
  // A scene is text of at most 16 MiB (scene/parse.h).
  const std::string original = ReadRegularFile(request.scene_path, "scene file", 16u << 20);
  std::map<std::string, double> sigmas;
  for (const FitParameter& p : outcome.summary.parameters) {
    if (p.fitted && std::isfinite(p.sigma)) sigmas[p.name] = p.sigma;
  }
  const std::string text =
      UpdateSceneText(original, request.scene_path, base_dir.empty() ? "." : base_dir,
                      outcome.summary.calibrated, header.str(), sigmas);
  outcome.report = CalibrationReport(outcome.summary) + "\n" + header.str() + "\n";
  WriteFileAtomically(report_target, outcome.report);
  WriteFileAtomically(scene_target, text);
  return outcome;
}

}  // namespace nlcs
