// `nlcs retrieve RUN.h5 -o RESULT.h5` and `nlcs run SCENE.toml`: wavefronts from images.
#include <boost/program_options.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "core/files.h"
#include "core/resources.h"
#include "io/json.h"
#include "io/result.h"
#include "pipeline/report.h"
#include "pipeline/retrieve.h"
#include "pipeline/simulate.h"
#include "retrieval/estimate.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);
void PrintSimulationReport(const std::string& path, const Scene& scene, const SimulationReport& r);

namespace {

// On stderr, so that --json output stays one JSON document.
void PrintWarnings(const ResultRecord& r) {
  for (const std::string& w : r.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
}

void PrintReport(const ResultRecord& r, const std::string& path) {
  std::printf("retrieved frame %d of %s with %s (%s misfit): %d iterations, %.3g s, cost %.3g -> %.3g (%s)\n",
              r.frame, r.input_path.c_str(), r.algorithm.c_str(), r.misfit.c_str(), r.iterations, r.seconds,
              r.initial_cost, r.final_cost, r.termination.c_str());
  if (r.residual) {
    std::printf("residual against truth: %.4f waves RMS (%.4f without tip/tilt)\n",
                r.residual_rms_waves, r.residual_rms_waves_no_tilt);
  }
  std::printf("Zernike (Noll, waves RMS):");
  for (size_t j = 1; j < std::min<size_t>(r.zernike_waves.size(), 11); ++j) {
    std::printf(" Z%zu %.4f", j + 1, r.zernike_waves[j]);
  }
  std::printf("\nwrote %s\n", path.c_str());
}

// --unwrap and --precision: checked before any work (nlcs run simulates first).
void AddSolverChoices(po::options_description& options, RetrieveRequest* request) {
  options.add_options()
      ("misfit", po::value<std::string>()->notifier([request](const std::string& v) { request->misfit = v; }),
       "what L-BFGS minimises: \"amplitude\" (squared amplitude difference) or \"likelihood\" (the "
       "detector's Poisson + read-noise likelihood; retrieval/solver.h) (default: the scene's retrieval.misfit)")
      ("unwrap", po::value(&request->unwrap)->default_value(request->unwrap),
       "unwrapper of a GS phase: \"reliability\" (Herraez 2002) or \"least-squares\" "
       "(Ghiglia & Romero 1994)")
      ("precision", po::value(&request->precision)->default_value(request->precision),
       "solver arithmetic: \"double\" or \"float\"");
}

void CheckSolverChoices(const RetrieveRequest& request) {
  auto check = [](const char* option, const std::string& value, const auto& choices) {
    std::string list;
    for (const char* c : choices) {
      if (value == c) return;
      list += list.empty() ? std::string("'") + c + "'" : std::string(" or '") + c + "'";
    }
    throw po::error(std::string(option) + " '" + value + "': must be " + list);
  };
  check("--unwrap", request.unwrap, kUnwrapChoices);
  if (request.misfit) check("--misfit", *request.misfit, kMisfitChoices);
  check("--precision", request.precision, kPrecisionChoices);
}

// The result and, when the picture folder exists, every picture a retrieval
// may write into it: refused before any work if one may not be written.
// So are the FITS images when the scene (`layout`) is known here; else the
// pipeline checks them before the solver runs.
std::vector<OutputTarget> RetrieveOutputs(const OutputTarget& result, const RetrieveRequest& request,
                                          const SensorLayout* layout) {
  std::vector<OutputTarget> outputs = {result};
  if (layout != nullptr && !request.fits_dir.empty() && CheckOutputFolder(request.fits_dir, "FITS folder")) {
    for (const std::string& name : RetrieveFitsFiles(*layout)) {
      outputs.push_back({(std::filesystem::path(request.fits_dir) / name).string(), request.force, request.inputs,
                         "FITS image"});
    }
  }
  if (!request.png_dir.empty() && CheckOutputFolder(request.png_dir, "picture folder")) {
    for (const char* name : kRetrievePictures) {
      outputs.push_back({(std::filesystem::path(request.png_dir) / name).string(), request.force, request.inputs,
                         "picture"});
    }
  }
  return outputs;
}

}  // namespace

int RunRetrieve(const std::vector<std::string>& args) {
  RetrieveRequest request;
  std::string output_path, scene_path, algorithm;
  int iterations = 0;
  po::options_description options(
      "usage: nlcs retrieve RUN.h5 -o RESULT.h5 [options]\n"
      "       nlcs retrieve --scene SCENE.toml --fits FRAME.fits [--dark DARK.fits] -o RESULT.h5\n\n"
      "Retrieves the pupil wavefront from a dataset's channel images (or from FITS\n"
      "lab frames taken with SCENE.toml): dark and bias removed, each image stretched\n"
      "by its S onto one grid (flux-conserving, about its calibrated axis, at its\n"
      "calibrated pixel scale, turned back by its calibrated rotation), a multi-plane\n"
      "retrieval in the free-space frame, unwrapping, Zernike terms, and the residual\n"
      "against the truth when the dataset holds it.\n\n"
      "The optical axis meets each channel's ROI at the centre of its pixel\n"
      "(n/2, n/2) (0-based, n/2 rounded down; row = y), or off it by the scene's\n"
      "[calibration] shift_x / shift_y pixels: half a pixel in x and y unaccounted\n"
      "for costs 0.0119 -> 0.0154 waves RMS on the paper's scene (mostly tip/tilt),\n"
      "so calibrate a lab sensor (nlcs calibrate) and retrieve with its calibrated\n"
      "scene (--scene). An existing RESULT.h5, picture or FITS image is replaced only with\n"
      "--force, never an input.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the result to write (HDF5, required)")
      ("force", "replace an existing result and pictures, and retrieve even where the memory "
                "estimate exceeds what the machine has")
      ("frame", po::value(&request.frame)->default_value(0), "which frame (0-based)")
      ("algorithm", po::value(&algorithm), "\"lbfgs\" or \"gs\" (default: the scene's retrieval.algorithm)")
      ("iterations", po::value(&iterations), "GS iterations or L-BFGS evaluations per stage")
      ("scene", po::value(&scene_path), "use this (e.g. calibrated) scene instead of the stored one")
      ("set", po::value(&request.overrides)->composing(), "override a key of the scene")
      ("png", po::value(&request.png_dir), "write pictures (measured, stretched, retrieved, truth, residual) here")
      ("json", "print the summary as JSON on stdout")
      ("fits-out", po::value(&request.fits_dir),
       "also write FITS images here (phase, wrapped phase, residual, pupil amplitude, stretched planes and "
       "weights as cubes, one measured plane per channel; docs/fits-output.md)")
      ("fits", po::value(&request.fits_paths)->multitoken(),
       "lab frames instead of a dataset (needs --scene): one whole detector frame in ADU, or one "
       "ROI image per channel in the scene's channel order")
      ("dark", po::value(&request.dark_paths)->multitoken(),
       "dark frame(s) in ADU, shaped like the --fits file(s); default: the scene's bias and dark "
       "current");
  AddSolverChoices(options, &request);
  po::variables_map vm;
  if (!ParseArguments(args, options, "dataset", &request.dataset_path, &vm)) return kExitOk;
  CheckSolverChoices(request);
  const bool fits = !request.fits_paths.empty();
  if (fits && !request.dataset_path.empty()) {
    throw po::error("give either a dataset or --fits frames, not both");
  }
  if (!fits && request.dataset_path.empty()) {
    throw po::error("missing the dataset: nlcs retrieve RUN.h5 -o RESULT.h5 (or --scene S --fits F)");
  }
  if (!request.dark_paths.empty() && !fits) throw po::error("--dark goes with --fits");
  if (fits && scene_path.empty()) {
    throw po::error("--fits needs --scene SCENE.toml, the scene the frames were taken with");
  }
  if (output_path.empty()) throw po::error("missing -o RESULT.h5");
  if (!scene_path.empty()) request.scene_path = scene_path;
  if (!algorithm.empty()) request.algorithm = algorithm;
  if (vm.count("iterations")) request.iterations = iterations;
  request.force = vm.count("force") > 0;
  if (fits) {
    const size_t num_channels = DeriveLayout(LoadScene(scene_path, request.overrides)).channels.size();
    CheckFlags([&] { ValidateFitsRequest(request, num_channels); });
  }
  // Every file read: none is ever written over.
  if (!request.dataset_path.empty()) request.inputs.push_back(request.dataset_path);
  if (!scene_path.empty()) {
    for (const std::string& f : SceneSourceFiles(scene_path)) request.inputs.push_back(f);
  }
  for (const auto* list : {&request.fits_paths, &request.dark_paths}) {
    request.inputs.insert(request.inputs.end(), list->begin(), list->end());
  }
  const OutputTarget target{output_path, request.force, request.inputs, "result"};
  std::optional<SensorLayout> layout;
  if (!scene_path.empty()) layout = DeriveLayout(LoadScene(scene_path, request.overrides));
  CheckOutputs(RetrieveOutputs(target, request, layout ? &*layout : nullptr));
  const Provenance provenance = MakeProvenance("retrieve", args);
  ProgressDisplay progress;
  request.progress = progress.Sink();
  const ResultRecord result =
      fits ? RetrieveFromFits(request, provenance) : RetrieveFromDataset(request, provenance);
  progress.Finish();
  WriteResult(target, result);
  PrintWarnings(result);
  if (vm.count("json")) {
    std::cout << DumpJson(ResultSummaryJson(result));
  } else {
    PrintReport(result, output_path);
  }
  return kExitOk;
}

int RunRun(const std::vector<std::string>& args) {
  RetrieveRequest request;
  std::string scene_path, out_dir, algorithm;
  std::vector<std::string> overrides;
  int frames = 1;
  po::options_description options(
      "usage: nlcs run SCENE.toml [-o DIR] [options]\n\n"
      "Simulates the scene (DIR/run.h5), retrieves the wavefront of its first frame\n"
      "(DIR/result.h5, pictures in DIR/), reports the residual against truth and\n"
      "writes DIR/report.html, one self-contained page of it all (nlcs report).\n"
      "Files already in DIR are replaced only with --force.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&out_dir), "output folder (default out/<scene name>)")
      ("force", "replace the files of an earlier run in the folder, and run even where the memory "
                "or disk estimate exceeds what the machine has")
      ("frames", po::value(&frames)->default_value(1), "frames to simulate")
      ("noiseless", "simulate without detector noise")
      ("algorithm", po::value(&algorithm), "\"lbfgs\" or \"gs\" (default: the scene's)")
      ("set", po::value(&overrides)->composing(), "override a scene key (repeatable)")
      ("json", "print the retrieval summary as JSON")
      ("no-report", "do not write DIR/report.html")
      ("fits-out", po::value(&request.fits_dir),
       "also write the result's FITS images here (as nlcs retrieve --fits-out; docs/fits-output.md)");
  AddSolverChoices(options, &request);
  po::variables_map vm;
  if (!ParseArguments(args, options, "scene", &scene_path, &vm)) return kExitOk;
  CheckSolverChoices(request);
  if (scene_path.empty()) throw po::error("missing the scene file: nlcs run SCENE.toml");
  if (frames < 1) throw po::error("--frames must be >= 1");
  const bool force = vm.count("force") > 0, noiseless = vm.count("noiseless") > 0;
  const bool report = vm.count("no-report") == 0;
  if (!algorithm.empty()) request.algorithm = algorithm;
  const Scene scene = LoadScene(scene_path, overrides);
  if (out_dir.empty()) out_dir = "out/" + scene.name;
  ResourceEstimate need = EstimateSimulateToFile(scene, frames, noiseless);
  need.Then(EstimateRetrieval(scene.retrieval.grid, static_cast<int>(DeriveLayout(scene).channels.size()),
                              request.algorithm.value_or(scene.retrieval.algorithm), request.precision));
  CheckOutputFolder(out_dir, "output folder");
  CheckResources(need, "the run", out_dir, force);
  CreateOutputFolder(out_dir, "output folder");
  const std::string run_path = out_dir + "/run.h5", result_path = out_dir + "/result.h5";
  request.inputs = SceneSourceFiles(scene_path);
  request.force = force;
  request.png_dir = out_dir;
  const OutputTarget run_target{run_path, force, request.inputs, "dataset"};
  const OutputTarget result_target{result_path, force, request.inputs, "result"};
  const SensorLayout layout = DeriveLayout(scene);
  std::vector<OutputTarget> outputs = RetrieveOutputs(result_target, request, &layout);
  outputs.insert(outputs.begin(), run_target);
  const OutputTarget report_target{out_dir + "/report.html", force, request.inputs, "report"};
  if (report) outputs.push_back(report_target);
  CheckOutputs(outputs);
  ProgressDisplay progress;
  const SimulationReport sim =
      SimulateToFile(scene, run_target, frames, noiseless, MakeProvenance("run", args), progress.Sink());
  progress.Finish();
  if (!vm.count("json")) PrintSimulationReport(run_path, scene, sim);
  request.dataset_path = run_path;
  request.progress = progress.Sink();
  const ResultRecord result = RetrieveFromDataset(request, MakeProvenance("run", args));
  progress.Finish();
  WriteResult(result_target, result);
  if (report) WriteRunReport(report_target, result_path, out_dir, MakeProvenance("run", args));
  PrintWarnings(result);
  if (vm.count("json")) {
    std::cout << DumpJson(ResultSummaryJson(result));
  } else {
    PrintReport(result, result_path);
    std::printf("pictures in %s/\n", out_dir.c_str());
    if (report) std::printf("wrote %s\n", report_target.path.c_str());
  }
  return kExitOk;
}

}  // namespace nlcs::cli
