#include "sweep/point.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <new>

#include "calib/fit.h"
#include "calib/simulated_pokes.h"
#include "control/run.h"
#include "core/error.h"
#include "core/files.h"
#include "core/format.h"
#include "core/log.h"
#include "design/report.h"
#include "io/json.h"
#include "io/result.h"
#include "pipeline/retrieve.h"
#include "pipeline/simulate.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "sim/system.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kFirstZernike = 2, kLastZernike = 11;  // Noll: tip .. spherical

std::string MarkerPath(const std::string& out_dir, int index) {
  return PointFolder(out_dir, index) + "/point.json";
}

json Skeleton(const Study& study, const StudyPoint& point) {
  json j;
  j["point"] = point.index;
  j["seed"] = point.seed ? json(*point.seed) : json(nullptr);
  j["command"] = study.command;
  json axes = json::array();
  for (size_t a = 0; a < study.axes.size(); ++a) {
    const AxisValue& v = study.axes[a].values[point.value_index[a]];
    axes.push_back({{"key", study.axes[a].key},
                    {"value", v.text},
                    {"number", v.number ? json(*v.number) : json(nullptr)}});
  }
  j["axes"] = axes;
  j["overrides"] = point.overrides;
  j["metrics"] = json::object();
  j["warnings"] = json::array();
  j["crashed"] = false;
  return j;
}

json ProvenanceJson(const Provenance& p) {
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  return {{"nlcs_version", p.nlcs_version},
          {"git_commit", p.git_commit},
          {"command_line", p.command_line},
          {"utc_time", UtcNow()},
          {"host", host},
          {"pid", static_cast<long>(getpid())}};
}

void WriteMarker(const std::string& out_dir, int index, const json& marker) {
  WriteFileAtomically({MarkerPath(out_dir, index), true, {}, "point marker"}, DumpJson(marker));
}

void RunRunPoint(const Study& study, const Scene& scene, const std::string& dir,
                 const Provenance& provenance, json& metrics, json& warnings) {
  const std::vector<std::string> inputs = SceneSourceFiles(study.scene_path);
  const OutputTarget run_target{dir + "/run.h5", true, inputs, "dataset"};
  SimulateToFile(scene, run_target, study.frames > 0 ? study.frames : 1, false, provenance);
  RetrieveRequest request;
  request.dataset_path = run_target.path;
  request.png_dir = dir;
  request.force = true;  // the point's own folder: an interrupted attempt's pictures are replaced
  request.inputs = inputs;
  const ResultRecord r = RetrieveFromDataset(request, provenance);
  WriteResult({dir + "/result.h5", true, inputs, "result"}, r);
  metrics["residual_rms_waves"] = r.residual ? json(r.residual_rms_waves) : json(nullptr);
  metrics["residual_rms_waves_no_tilt"] =
      r.residual ? json(r.residual_rms_waves_no_tilt) : json(nullptr);
  for (int j = kFirstZernike; j <= kLastZernike; ++j) {
    metrics[Concat("z", j)] =
        j <= int(r.zernike_waves.size()) ? json(r.zernike_waves[j - 1]) : json(nullptr);
  }
  metrics["iterations"] = r.iterations;
  metrics["final_cost"] = r.final_cost;
  metrics["solver_seconds"] = r.seconds;
  for (const std::string& w : r.warnings) {
    if (std::find(warnings.begin(), warnings.end(), w) == warnings.end()) warnings.push_back(w);
  }
}

// The closed loop as `nlcs loop` runs it with its defaults; the seed is also
// the loop's detector-noise seed. A diverged loop is a failed point (its
// telemetry written).
void RunLoopPoint(const Study& study, const StudyPoint& point, const Scene& scene,
                  const std::string& dir, const Provenance& provenance, json& metrics,
                  std::string& error) {
  LoopRunRequest request;
  request.scene_path = study.scene_path;
  request.inputs = SceneSourceFiles(study.scene_path);
  request.output_path = dir + "/loop.h5";
  request.png_dir = dir;
  request.force = true;  // the point's own, emptied folder
  request.loop.num_frames = study.frames > 0 ? study.frames : 100;
  if (point.seed) request.loop.noise_seed = static_cast<std::uint64_t>(*point.seed);
  request.provenance = provenance;
  const LoopRunOutcome outcome = RunClosedLoop(scene, request);
  const LoopResult& r = outcome.record.result;
  const LoopStatistics s = SummarizeLoop(r);
  metrics["residual_rms_waves"] = s.residual_rms / (2.0 * M_PI);
  metrics["open_loop_rms_waves"] = s.open_loop_rms / (2.0 * M_PI);
  metrics["strehl"] = s.strehl;
  metrics["diverged"] = r.diverged ? 1 : 0;
  metrics["loop_frames"] = static_cast<long>(s.frames);
  metrics["retrieval_seconds"] = s.retrieval_seconds;
  if (r.diverged)
    error = OneLine(Concat("the loop diverged: ", r.divergence_reason, " (telemetry in loop.h5)"));
}

void RunDesignPoint(const Scene& scene, const std::string& dir, json& metrics, json& warnings) {
  const DesignReport report = MakeDesignReport(scene);
  WriteFileAtomically({dir + "/design.json", true, {}, "design report"}, DesignJson(scene, report));
  WriteFileAtomically({dir + "/design.svg", true, {}, "design drawing"}, DesignSvg(scene, report));
  double margin = INFINITY;
  for (const ChannelLayout& c : report.layout.channels) {
    margin = std::min(margin, c.detector_sampling_limit / scene.detector.pixel_pitch);
  }
  const bool feasible = report.warnings.empty() && report.layout.roi_problems.empty();
  metrics["feasible"] = feasible ? 1 : 0;
  metrics["design_warnings"] =
      static_cast<int>(report.warnings.size() + report.layout.roi_problems.size());
  metrics["sampling_margin"] = std::isfinite(margin) ? json(margin) : json(nullptr);
  metrics["sensor_length_m"] = report.layout.footprint.sensor_length;
  for (const std::string& w : report.warnings) warnings.push_back(w);
  for (const std::string& w : report.layout.roi_problems) warnings.push_back(w);
}

// The point's scene is the built sensor (the truth): push-pull pokes of its
// DM simulated from it without turbulence (as `nlcs acquire`), each the mean
// of the study's frames with the scene's detector noise (seeded by
// simulation.noise_seed); then the fit of `nlcs calibrate` from the nominal
// scene (the point's scene with [calibrate.nominal]). Only the flat and the
// pokes the fit uses are simulated (those `nlcs calibrate` loads).
void RunCalibratePoint(const Study& study, const StudyPoint& point, Scene truth,
                       const std::string& dir, json& metrics, json& warnings) {
  const StudyCalibration& c = study.calibration;
  truth.turbulence.enabled = false;  // calibration pokes are taken without turbulence
  std::vector<std::string> nominal_overrides = point.overrides;
  nominal_overrides.insert(nominal_overrides.end(), c.nominal.begin(), c.nominal.end());
  const Scene nominal = LoadScene(study.scene_path, nominal_overrides);
  WriteFileAtomically({dir + "/nominal.toml", true, {}, "nominal scene"}, SceneToToml(nominal));

  const int frames = study.frames > 0 ? study.frames : 1;
  CalibrationFitOptions fit;
  fit.max_pokes = c.max_pokes;
  fit.global_evaluations = c.global_evaluations;
  fit.local_evaluations = c.local_evaluations;
  fit.frames_per_poke = frames;
  fit.seed = point.seed ? static_cast<std::uint64_t>(*point.seed) : 1;
  fit.threads = std::max(1, omp_get_max_threads());  // the point's share of the machine
  fit.Validate();

  const SystemSimulator sim(truth, 1);
  if (!sim.dm()) throw SceneError("calibrate point: the scene has no [dm] to poke");
  const Eigen::MatrixXd all = PushPullPatterns(sim.dm()->num_actuators());
  const std::vector<int> chosen = CalibrationPokes(nominal, all, fit);
  Eigen::MatrixXd patterns(1 + static_cast<Eigen::Index>(chosen.size()), all.cols());
  patterns.row(0) = all.row(0);
  for (size_t i = 0; i < chosen.size(); ++i) {
    patterns.row(1 + static_cast<Eigen::Index>(i)) = all.row(chosen[i]);
  }
  const PokeSet pokes =
      SimulatePokes(sim, patterns, c.amplitude, "pushpull", {frames, truth.simulation.noise_seed});
  std::vector<Roi> rois;
  for (const ChannelLayout& ch : sim.layout().channels) rois.push_back(ch.roi);
  fit.max_pokes = static_cast<int>(chosen.size());  // the simulated ones are the chosen ones
  const CalibrationSummary s = FitCalibration(nominal, pokes, rois, fit);
  WriteFileAtomically({dir + "/calibrated.toml", true, {}, "calibrated scene"},
                      SceneToToml(s.calibrated));
  WriteFileAtomically({dir + "/calibrated.report.txt", true, {}, "calibration report"},
                      CalibrationReport(s));

  const FitParameter& f = s.Get("focal_length");
  metrics["focal_length_m"] = f.value;
  metrics["focal_length_error_m"] = f.value - *truth.lens.focal_length;
  metrics["focal_length_sigma_m"] = std::isfinite(f.sigma) ? json(f.sigma) : json(nullptr);
  // Plane distances: each channel's reduced length (lens to detector, the
  // paper's z, z_offset included) of the calibrated scene against the truth's.
  const SensorLayout fitted = DeriveLayout(s.calibrated), built = DeriveLayout(truth);
  NLCS_CHECK(fitted.channels.size() == built.channels.size());
  double plane_error = 0.0;
  for (size_t i = 0; i < built.channels.size(); ++i) {
    plane_error = std::max(plane_error, std::abs(fitted.channels[i].reduced_length -
                                                 built.channels[i].reduced_length));
  }
  metrics["plane_error_max_m"] = plane_error;
  metrics["initial_reduced_chi2"] = s.initial_reduced_chi2;
  metrics["reduced_chi2"] = s.reduced_chi2;
  metrics["evaluations"] = s.global_evaluations + s.local_evaluations;
  metrics["fit_seconds"] = s.seconds;
  for (const FitParameter& p : s.parameters) {
    if (p.at_bound) warnings.push_back(Concat(p.name, " is at a bound of its search range"));
  }
}

}  // namespace

std::vector<MetricColumn> MetricColumns(const std::string& command) {
  if (command == "loop") {
    return {{"residual_rms_waves", "waves",
             "closed-loop residual, mean RMS over the second half of the frames"},
            {"open_loop_rms_waves", "waves", "the same frames' open-loop RMS"},
            {"strehl", "", "exp(-residual^2), the residual in rad"},
            {"diverged", "", "1 when the loop diverged and was stopped"},
            {"loop_frames", "", "frames run"},
            {"retrieval_seconds", "s", "retrieval time per frame"}};
  }
  if (command == "calibrate") {
    // The error first: the table's signal and the plot's default metric.
    return {{"focal_length_error_m", "m",
             "fitted focal length minus the point's scene's (the truth's)"},
            {"plane_error_max_m", "m",
             "largest |fitted - true| plane distance (lens to detector) over the channels"},
            {"focal_length_m", "m", "fitted lens focal length"},
            {"focal_length_sigma_m", "m", "the fit's 1-sigma on the focal length"},
            {"initial_reduced_chi2", "", "chi^2 per dof at the nominal scene"},
            {"reduced_chi2", "", "chi^2 per dof at the fitted values"},
            {"evaluations", "", "model evaluations, global and local stages"},
            {"fit_seconds", "s", "the fit's time"}};
  }
  if (command == "design") {
    return {
        {"feasible", "", "1 when the design has no warning and its ROIs fit"},
        {"design_warnings", "", "warnings of nlcs design"},
        {"sampling_margin", "", "smallest detector sampling limit / pixel pitch over the channels"},
        {"sensor_length_m", "m", "lens to the far end of the splitter"}};
  }
  std::vector<MetricColumn> c = {
      {"residual_rms_waves", "waves", "residual against truth, RMS over the pupil"},
      {"residual_rms_waves_no_tilt", "waves", "the same without tip and tilt"}};
  for (int j = kFirstZernike; j <= kLastZernike; ++j) {
    c.push_back({Concat("z", j), "waves",
                 Concat("Zernike Z", j, " (Noll) of the retrieved wavefront, RMS")});
  }
  c.push_back({"iterations", "", "solver iterations"});
  c.push_back({"final_cost", "", "solver's final cost"});
  c.push_back({"solver_seconds", "s", "solver time"});
  return c;
}

std::string PointFolder(const std::string& out_dir, int index) {
  char name[32];
  std::snprintf(name, sizeof name, "%04d", index);
  return (fs::path(out_dir) / "points" / name).string();
}

json RunPoint(const Study& study, const StudyPoint& point, const std::string& out_dir,
              const Provenance& provenance) {
  const auto start = std::chrono::steady_clock::now();
  const std::string dir = PointFolder(out_dir, point.index);
  json marker = Skeleton(study, point);
  json metrics = json::object(), warnings = json::array();
  for (const MetricColumn& c : MetricColumns(study.command)) metrics[c.name] = nullptr;
  // The library's warnings of this point go into its marker (and still to
  // whoever listened before: the terminal).
  std::mutex mutex;
  WarningHandler previous;
  previous = SetWarningHandler([&](const std::string& w) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      warnings.push_back(w);
    }
    if (previous) {
      previous(w);
    } else {
      std::fprintf(stderr, "warning: point %d: %s\n", point.index, w.c_str());
    }
  });
  std::string error;
  try {
    // What an interrupted attempt left (partial files, its temporaries) goes:
    // a point starts from an empty folder (the sweep folder's lock keeps
    // other sweeps out of it).
    std::error_code ec;
    fs::remove_all(dir, ec);
    if (ec) throw IoError(Concat("point folder ", dir, ": cannot clear it (", ec.message(), ")"));
    CreateOutputFolder(dir, "point folder");
    Provenance p = provenance;
    if (point.seed) {
      for (const std::string& k : study.seed_keys) p.seeds.emplace_back(k, *point.seed);
    }
    const Scene scene = LoadScene(study.scene_path, point.overrides,
                                  study.command == "design" ? RoiRule::kReport : RoiRule::kMustFit);
    WriteFileAtomically({dir + "/scene.toml", true, {}, "resolved scene"}, SceneToToml(scene));
    if (study.command == "design") {
      RunDesignPoint(scene, dir, metrics, warnings);
    } else if (study.command == "loop") {
      RunLoopPoint(study, point, scene, dir, p, metrics, error);
    } else if (study.command == "calibrate") {
      RunCalibratePoint(study, point, scene, dir, metrics, warnings);
    } else {
      RunRunPoint(study, scene, dir, p, metrics, warnings);
    }
  } catch (const SceneError& e) {
    // A value of an axis the scene refuses: named by its place in the study.
    error = OneLine(e.what());
    for (size_t a = 0; a < study.axes.size(); ++a) {
      const std::string prefix =
          Concat("--set ", point.overrides[study.overrides.size() + a], ": ");
      if (error.rfind(prefix, 0) == 0) {
        error = Concat(study.axes[a].where, ": axis ", study.axes[a].key, ": ",
                       error.substr(prefix.size()));
      }
    }
  } catch (const InternalError& e) {
    error = OneLine(e.what());
  } catch (const Error& e) {
    error = OneLine(e.what());
  } catch (const std::bad_alloc&) {
    error = "out of memory; the point is too large for this machine";
  } catch (const std::exception& e) {
    error = OneLine(Concat("unexpected error: ", e.what()));
  }
  SetWarningHandler(previous);
  marker["status"] = error.empty() ? "ok" : "failed";
  marker["error"] = error;
  marker["metrics"] = metrics;
  marker["warnings"] = warnings;
  marker["time_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  marker["provenance"] = ProvenanceJson(provenance);
  WriteMarker(out_dir, point.index, marker);
  return marker;
}

json WriteCrashMarker(const Study& study, const StudyPoint& point, const std::string& out_dir,
                      const std::string& error) {
  json marker = Skeleton(study, point);
  for (const MetricColumn& c : MetricColumns(study.command)) marker["metrics"][c.name] = nullptr;
  marker["status"] = "failed";
  marker["error"] = OneLine(error);
  marker["crashed"] = true;
  marker["time_s"] = nullptr;
  CreateOutputFolder(PointFolder(out_dir, point.index), "point folder");
  WriteMarker(out_dir, point.index, marker);
  return marker;
}

std::optional<json> ReadMarker(const std::string& out_dir, int index) {
  const std::string path = MarkerPath(out_dir, index);
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  const std::string text = ReadRegularFile(path, "point marker", 16u << 20);
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("status") || !j.contains("point") ||
      j["point"] != index) {
    throw IoError(Concat("point marker ", path, " is not one nlcs sweep wrote for point ", index,
                         "; remove it to redo the point"));
  }
  return j;
}

}  // namespace nlcs
