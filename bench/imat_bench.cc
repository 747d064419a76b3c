// Interaction matrix of the lab scene (scenes/lab-f500.toml: 12 x 12 DM, 140
// active actuators, 320^2 retrieval grid) from 281 noiseless push-pull pokes
// (issue 6, item 6). A plain timed program (each step runs once: a whole
// measurement takes minutes): it prints the time of
//  * one cold retrieval of the flat (the scene's coarse-to-fine L-BFGS) and
//    one warm-started poke retrieval: the baselines, timed in this process;
//  * the interaction matrix in phase space (one cold + 280 warm retrievals),
//    in intensity space alone (stretching only), and both with the SVDs;
// with ratios against the baselines, and how well the phase-space matrix
// reproduces the DM model (correlation per actuator). Measures, never asserts.
//
//   bench_imat [--roi-margin M] [POKE_ITERATIONS [POKE_ALGORITHM]]
// (default: the scene's ROI margin, retrieval.iterations and algorithm).
//   bench_imat --check IMAT.h5 [SCENE.toml]
// only measures an interaction matrix `nlcs imat` wrote (the phase space)
// against the DM model of SCENE.toml (default: the lab scene, which is the
// simulated camera's truth): the lab workflow's accuracy (docs/calibration.md).
// --roi-margin 1.4 gives the scene's earlier ROIs, which lost 10-14 % of the
// light its coma throws outwards (docs/calibration.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "calib/imat.h"
#include "calib/simulated_pokes.h"
#include "io/imat.h"
#include "optics/resample.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Correlation of each phase-space column of `imat` with the DM model's
// phase per unit poke (inside the pupil, piston removed), sorted ascending
// after printing the lowest twelve with their radii.
std::vector<double> ModelCorrelations(const ImatRecord& imat, const SystemSimulator& sim, const Scene& scene) {
  const int k = sim.dm()->num_actuators();
  std::vector<double> correlation;
  for (int a = 0; a < k; ++a) {
    Image model(sim.pupil_grid());
    model.data = sim.DmPhaseOf(Eigen::VectorXd::Unit(k, a));
    Eigen::VectorXd m = PhaseMeasurement(imat, SampleScaled(model, imat.grid, 1.0));
    Eigen::VectorXd r = imat.phase->matrix.col(a);
    r.array() -= r.mean();
    correlation.push_back(m.dot(r) / (m.norm() * r.norm()));
  }
  // Where the worst columns are: each actuator's radius in pupil radii.
  std::vector<int> order(k);
  for (int a = 0; a < k; ++a) order[a] = a;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return correlation[a] < correlation[b]; });
  std::printf("lowest correlations (actuator: correlation, radius / pupil radius):");
  for (int i = 0; i < std::min(k, 12); ++i) {
    const auto [x, y] = imat.actuator_positions[order[i]];
    std::printf(" %d: %.4f, %.2f;", order[i], correlation[order[i]],
                std::hypot(x, y) / (0.5 * scene.relay.beam_diameter));
  }
  std::printf("\n");
  std::sort(correlation.begin(), correlation.end());
  return correlation;
}

void PrintCorrelations(const std::vector<double>& correlation) {
  std::printf("correlation with the DM model per actuator: min %.5f, 10th percentile %.5f, median %.5f; "
              "%d of %zu above 0.99\n",
              correlation.front(), correlation[correlation.size() / 10], correlation[correlation.size() / 2],
              static_cast<int>(std::count_if(correlation.begin(), correlation.end(), [](double c) { return c > 0.99; })),
              correlation.size());
}

int Check(const std::string& imat_path, const std::string& scene_path) {
  const ImatRecord imat = ReadImat(imat_path);
  if (!imat.phase) {
    std::fprintf(stderr, "%s: holds no phase-space matrix (nlcs imat --space phase or both)\n", imat_path.c_str());
    return 1;
  }
  const Scene scene = LoadScene(scene_path);
  const SystemSimulator sim(scene, 1);
  if (sim.dm()->num_actuators() != imat.phase->matrix.cols()) {
    std::fprintf(stderr, "%s: %lld actuators, the scene %s has %d\n", imat_path.c_str(),
                 static_cast<long long>(imat.phase->matrix.cols()), scene_path.c_str(), sim.dm()->num_actuators());
    return 1;
  }
  std::printf("%s against the DM model of %s: %lld x %lld, condition number %.4g, %d modes kept\n",
              imat_path.c_str(), scene_path.c_str(), static_cast<long long>(imat.phase->matrix.rows()),
              static_cast<long long>(imat.phase->matrix.cols()), imat.phase->condition_number,
              imat.phase->modes_kept);
  PrintCorrelations(ModelCorrelations(imat, sim, scene));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  const std::string lab = std::string(NLCS_SOURCE_DIR) + "/scenes/lab-f500.toml";
  if (args.size() >= 2 && args[0] == "--check") return Check(args[1], args.size() > 2 ? args[2] : lab);
  double roi_margin = 0.0;
  if (args.size() >= 2 && args[0] == "--roi-margin") {
    roi_margin = std::atof(args[1].c_str());
    args.erase(args.begin(), args.begin() + 2);
  }
  const int poke_iterations = args.size() > 0 ? std::atoi(args[0].c_str()) : 0;
  const std::string poke_algorithm = args.size() > 1 ? args[1] : "";
  Scene scene = LoadScene(lab);
  if (roi_margin > 0) {
    scene.detector.roi_margin = roi_margin;
    std::printf("lab-f500 with --roi-margin %g: four %d-pixel ROIs\n", roi_margin,
                DeriveLayout(scene).channels[0].roi.size);
  }
  double t = Now();
  const SystemSimulator sim(scene, 1);
  const int k = sim.dm()->num_actuators();
  const double amplitude = 50e-9;  // nlcs acquire's default
  const PokeSet pokes = SimulatePokes(sim, PushPullPatterns(k), amplitude, "pushpull");
  const double simulate_s = Now() - t;
  std::printf("lab-f500: %d actuators, %lld pokes simulated (noiseless) in %.1f s\n", k,
              static_cast<long long>(pokes.patterns.rows()), simulate_s);

  // Baselines: one cold retrieval (the flat) and one warm one (a poke).
  const RetrievalOptions cold = SceneRetrievalOptions(scene);
  RetrievalOptions warm = cold;
  warm.stages = {1.0};
  warm.stage_tolerance = warm.final_stage_tolerance = 0.0;  // as calib/imat.cc's pokes
  if (poke_iterations > 0) warm.iterations = poke_iterations;
  if (!poke_algorithm.empty()) warm.algorithm = poke_algorithm;
  PhaseSensor sensor(scene, cold, warm);
  RealArray<double> flat_full;
  RetrievalSummary summary;
  sensor.Phase(sensor.Stretch(pokes.images[0]), {}, &summary, &flat_full);  // plans measured here, untimed
  t = Now();
  sensor.Phase(sensor.Stretch(pokes.images[0]), {}, &summary, &flat_full);
  const double cold_s = Now() - t;
  const int cold_evaluations = summary.iterations;
  t = Now();
  sensor.Phase(sensor.Stretch(pokes.images[1]), flat_full, &summary);
  const double warm_s = Now() - t;
  const int warm_evaluations = summary.iterations;
  t = Now();
  for (int i = 0; i < 10; ++i) sensor.Stretch(pokes.images[1 + i]);
  const double stretch_s = (Now() - t) / 10;

  ImatOptions options;
  options.poke_iterations = poke_iterations;
  options.poke_algorithm = poke_algorithm;
  options.phase = false;
  t = Now();
  const ImatRecord intensity = MeasureInteractionMatrices(pokes, scene, options);
  const double intensity_s = Now() - t;
  options.phase = true;
  options.intensity = true;
  long last = 0;
  options.progress = [&](const Progress& p) {
    if (p.done * 10 / p.total != last * 10 / p.total) std::fprintf(stderr, "  %ld/%ld pokes\n", p.done, p.total);
    last = p.done;
  };
  t = Now();
  const ImatRecord both = MeasureInteractionMatrices(pokes, scene, options);
  const double both_s = Now() - t;

  // How well the phase-space matrix reproduces the DM model.
  const std::vector<double> correlation = ModelCorrelations(both, sim, scene);
  const double pokes_n = static_cast<double>(pokes.patterns.rows());

  std::printf("\n| what | time | ratio |\n|---|---:|---:|\n");
  std::printf("| one cold retrieval of the flat (%d evaluations, 4 stages) | %.2f s | 1 (baseline) |\n",
              cold_evaluations, cold_s);
  std::printf("| one warm-started poke retrieval (%d evaluations, full band) | %.2f s | %.2f |\n",
              warm_evaluations, warm_s, warm_s / cold_s);
  std::printf("| stretching one poke's 4 images onto the grid | %.1f ms | %.4f |\n", stretch_s * 1e3,
              stretch_s / cold_s);
  std::printf("| intensity-space matrix alone (%.0f pokes stretched, SVD of %lld x %d) | %.1f s | %.2f |\n",
              pokes_n, static_cast<long long>(intensity.intensity->matrix.rows()), k, intensity_s,
              intensity_s / cold_s);
  std::printf("| phase + intensity matrices (1 cold + %.0f warm retrievals, both SVDs) | %.1f s | %.1f |\n",
              pokes_n - 1, both_s, both_s / cold_s);
  std::printf("\nphase + intensity / (cold + %.0f x warm baseline) = %.2f; %.2f s per poke\n", pokes_n - 1,
              both_s / (cold_s + (pokes_n - 1) * warm_s), both_s / pokes_n);
  std::printf("phase space: %lld x %d, condition number %.4g, %d modes kept (threshold %g); "
              "intensity: %lld x %d, condition number %.4g, %d kept\n",
              static_cast<long long>(both.phase->matrix.rows()), k, both.phase->condition_number,
              both.phase->modes_kept, both.phase->regularization_value,
              static_cast<long long>(both.intensity->matrix.rows()), k, both.intensity->condition_number,
              both.intensity->modes_kept);
  PrintCorrelations(correlation);
  std::printf("poke retrievals: up to %d evaluations, worst final cost %.3g (flat %.3g)\n",
              both.poke_iterations, both.worst_poke_cost, both.flat_cost);
  return 0;
}
