// `nlcs imat scene.toml pokes.h5 -o imat.h5`: interaction and control
// matrices from a poke acquisition (calib/imat.h).
#include <boost/program_options.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "calib/estimate.h"
#include "calib/imat.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "core/error.h"
#include "core/files.h"
#include "core/resources.h"
#include "scene/parse.h"
#include "scene/sources.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

namespace {

void PrintSpace(const InteractionMatrix& m) {
  const Eigen::VectorXd& s = m.singular_values;
  const std::string per_m = m.measurement_units == "rad" ? "rad per m" : "plane-power fraction per m";
  std::printf("%-9s %lld x %lld (measurements x actuators, %s), singular values %.4g .. %.4g, "
              "condition number %.4g; %s %g keeps %d of %lld modes; linear-fit residual %.3g RMS\n",
              m.space.c_str(), static_cast<long long>(m.matrix.rows()),
              static_cast<long long>(m.matrix.cols()), per_m.c_str(), s(0),
              s(s.size() - 1), m.condition_number, m.regularization.c_str(), m.regularization_value,
              m.modes_kept, static_cast<long long>(s.size()), m.fit_residual_rms);
}

}  // namespace

int RunImat(const std::vector<std::string>& args) {
  std::vector<std::string> inputs, overrides;
  std::string output_path, space = "both", poke_algorithm;
  int modes = 0, poke_iterations = 0;
  double threshold = 0.0, tikhonov = 0.0;
  po::options_description options(
      "usage: nlcs imat SCENE.toml POKES.h5 -o IMAT.h5 [options]\n\n"
      "Interaction and control matrices from a poke acquisition (nlcs acquire): each\n"
      "actuator's push-pull (or Hadamard-decoded) response, in phase space (the pupil\n"
      "phase retrieved from every poke, warm-started from the flat's) and/or intensity\n"
      "space (the channel images stretched by S onto the retrieval grid, stacked); their\n"
      "SVD, singular values and condition number; the control matrix by modal\n"
      "truncation (--threshold, --modes) or Tikhonov (--tikhonov). Schema nlcs.imat in\n"
      "docs/hdf5-schema.md. An existing IMAT.h5 is replaced only with --force, never an\n"
      "input.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the interaction-matrix file to write (HDF5, required)")
      ("force", "replace an existing IMAT.h5, and measure even where the memory estimate exceeds "
                "what the machine has")
      ("space", po::value(&space)->default_value(space), "\"phase\", \"intensity\" or \"both\"")
      ("threshold", po::value(&threshold),
       "keep modes with singular value >= X times the largest (default 0.01)")
      ("modes", po::value(&modes), "keep the N largest modes")
      ("tikhonov", po::value(&tikhonov), "Tikhonov: alpha = A times the largest singular value")
      ("poke-iterations", po::value(&poke_iterations)->default_value(0),
       "retrieval evaluations per warm-started poke (0 = the scene's retrieval.iterations)")
      ("poke-algorithm", po::value(&poke_algorithm),
       "\"gs\" or \"lbfgs\" for the poke retrievals (default: the scene's retrieval.algorithm); "
       "gs steps from the flat's solution and keeps push and pull in one basin")
      ("allow-incomplete", "use an unfinished acquisition's completed pokes")
      ("set", po::value(&overrides)->composing(), "override a scene key (repeatable)");
  po::variables_map vm;
  if (!ParseArguments(args, options, 2, &inputs, &vm)) return kExitOk;
  if (inputs.size() != 2) throw po::error("needs SCENE.toml and POKES.h5: nlcs imat SCENE.toml POKES.h5 -o IMAT.h5");
  if (output_path.empty()) throw po::error("missing -o IMAT.h5");
  ImatOptions imat;
  if (space == "phase") {
    imat.intensity = false;
  } else if (space == "intensity") {
    imat.phase = false;
  } else if (space != "both") {
    throw UsageError(Concat("--space ", space, ": must be \"phase\", \"intensity\" or \"both\""));
  }
  const int chosen = static_cast<int>(vm.count("threshold") + vm.count("modes") + vm.count("tikhonov"));
  if (chosen > 1) throw po::error("--threshold, --modes and --tikhonov exclude each other: choose one");
  if (vm.count("threshold")) {
    imat.regularization.threshold = threshold;
  } else if (vm.count("modes")) {
    imat.regularization.kind = ControlRegularization::Kind::kModes;
    imat.regularization.modes = modes;
  } else if (vm.count("tikhonov")) {
    imat.regularization.kind = ControlRegularization::Kind::kTikhonov;
    imat.regularization.tikhonov = tikhonov;
  }
  imat.poke_iterations = poke_iterations;
  imat.poke_algorithm = poke_algorithm;
  CheckFlags([&] { imat.Validate(); });

  const bool force = vm.count("force") > 0;

  const Scene scene = LoadScene(inputs[0], overrides);
  std::vector<std::string> files = SceneSourceFiles(inputs[0]);
  files.push_back(inputs[1]);
  const OutputTarget target{output_path, force, files, "interaction matrices"};
  CheckOutput(target);
  const PokeReader reader(inputs[1]);
  CheckResources(EstimateInteractionMatrices(scene, reader.num_completed(), reader.header().num_actuators, imat),
                 "the interaction matrices", "", force);
  const PokeFileSource pokes(reader, vm.count("allow-incomplete") > 0);  // read poke by poke
  ProgressDisplay progress;
  imat.progress = progress.Sink();
  ImatRecord record = MeasureInteractionMatrices(pokes, scene, imat);
  progress.Finish();
  record.input_path = inputs[1];
  record.provenance = MakeProvenance("imat", args);
  WriteImat(target, record);
  for (const std::string& w : record.warnings) std::fprintf(stderr, "warning: flat poke: %s\n", w.c_str());

  std::printf("%d pokes (%s, %.4g nm) of %d actuators in %.1f s\n", record.num_pokes,
              record.pattern.c_str(), record.amplitude * 1e9, record.num_actuators, record.seconds);
  if (record.phase) {
    PrintSpace(*record.phase);
    std::printf("          retrieval %s: flat %d evaluations (cost %.3g), pokes up to %d (worst cost %.3g)\n",
                record.retrieval_algorithm.c_str(), record.flat_iterations, record.flat_cost,
                record.poke_iterations, record.worst_poke_cost);
  }
  if (record.intensity) PrintSpace(*record.intensity);
  std::printf("wrote %s\n", output_path.c_str());
  return kExitOk;
}

}  // namespace nlcs::cli
