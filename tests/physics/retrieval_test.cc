// Retrieval from simulated data: the simulator reaches the detector by the
// matrix Collins operator; the reconstructor by stretch-by-S and free-space
// Fresnel propagation, so a small residual is evidence for both.
#include <doctest/doctest.h>

#include <filesystem>
#include <random>

#include "core/error.h"

#include "optics/resample.h"
#include "retrieval/metrics.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"
#include "scene/parse.h"
#include "optics/aperture.h"
#include "scene/pupil.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// Noiseless channel images as the retrieval takes them.
std::vector<MeasuredChannel> Measured(const SystemSimulator& sim,
                                      const std::vector<RealArray<double>>& images) {
  std::vector<MeasuredChannel> channels;
  for (size_t c = 0; c < images.size(); ++c) {
    const ChannelLayout& ch = sim.layout().channels[c];
    channels.push_back({ch.name, images[c], sim.scene().detector.pixel_pitch, ch.optics.z_eff,
                        ch.optics.scale, ch.optics.fraunhofer_distance, 0.0});
  }
  return channels;
}

struct Trial {
  PhaseResidual residual;
  RetrievalSummary summary;
  double truth_rms = 0.0;
};

Trial RetrieveSimulated(const Scene& scene, const std::string& algorithm,
                        RetrievalOptions options = RetrievalOptions{}) {
  const SystemSimulator sim(scene, 1);
  const RealArray<double> truth = sim.PupilPhase(0);
  const std::vector<RealArray<double>> images = sim.ChannelElectrons(truth);
  const std::vector<MeasuredChannel> channels = Measured(sim, images);
  const Grid grid = Grid::Square(scene.retrieval.grid,
                                 scene.retrieval.pitch.value_or(scene.detector.pixel_pitch));
  const std::vector<Plane> planes = StretchToCommonGrid(channels, grid, scene.source.wavelength);
  const RealArray<double> pupil = TelescopePupil(scene.telescope, scene.relay.beam_diameter, grid);
  options.algorithm = algorithm;
  options.iterations = scene.retrieval.iterations;
  const MultiPlaneRetrieval<double> retrieval(grid, scene.source.wavelength, planes, pupil, options);
  const RetrievalResult result = retrieval.Run();
  Image truth_image(sim.pupil_grid());
  truth_image.data = truth;
  const RealArray<double> truth_on_grid = SampleScaled(truth_image, grid, 1.0);
  const RealArray<double> mask = PupilMask(pupil);
  Trial t;
  t.residual = ComparePhase(result.phase, truth_on_grid, mask, grid);
  t.summary = result.summary;
  const RealArray<double> zero = RealArray<double>::Zero(grid.ny, grid.nx);
  t.truth_rms = ComparePhase(zero, truth_on_grid, mask, grid).rms_rad;
  return t;
}

}  // namespace

TEST_CASE("paper's simulation, noiseless: residual under 0.03 waves RMS") {
  // Three seeds in CI (one under the sanitizers, which check memory, not
  // statistics); all ten, with plain GS beside, in bench/validation_sweep.sh.
#ifdef NLCS_SANITIZED
  for (int seed : {1}) {
#else
  for (int seed : {1, 2, 3}) {
#endif
    for (const char* algorithm : {"lbfgs"}) {
      const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                    {"turbulence.seed=" + std::to_string(seed)});
      const Trial t = RetrieveSimulated(scene, algorithm);
      const double waves = t.residual.rms_rad / (2 * M_PI);
      MESSAGE("seed ", seed, " ", algorithm, ": truth ", t.truth_rms / (2 * M_PI), " waves RMS, residual ",
              waves, " waves (", t.residual.rms_rad_no_tilt / (2 * M_PI), " without tip/tilt), ",
              t.summary.iterations, " iterations, ", t.summary.seconds, " s, ", t.summary.termination);
      if (std::string(algorithm) == "lbfgs") CHECK(waves <= 0.03);
    }
  }
}

TEST_CASE("the stages' convergence rule ends them early at the residual of running them out") {
  const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"), {"turbulence.seed=1"});
  const Trial rule = RetrieveSimulated(scene, "lbfgs");
  const double rule_waves = rule.residual.rms_rad / (2 * M_PI);
  MESSAGE("with the rule: ", rule_waves, " waves, ", rule.summary.iterations, " evaluations, ",
          rule.summary.seconds, " s");
  // Every evaluation made is counted, and one is recorded per count.
  CHECK(rule.summary.iterations == static_cast<int>(rule.summary.cost_history.size()));
  // Measured: 58 evaluations on this seed (48-106 over seeds 1-10); 4 x 300 is the cap.
  CHECK(rule.summary.iterations < 150);
#ifndef NLCS_SANITIZED  // the run-out retrieval is ~965 evaluations: statistics, not memory
  RetrievalOptions run_out;
  run_out.stage_tolerance = run_out.final_stage_tolerance = 0.0;
  const Trial full = RetrieveSimulated(scene, "lbfgs", run_out);
  const double full_waves = full.residual.rms_rad / (2 * M_PI);
  MESSAGE("run out: ", full_waves, " waves, ", full.summary.iterations, " evaluations, ", full.summary.seconds, " s");
  CHECK(full.summary.iterations > 5 * rule.summary.iterations);
  // Seeds 1-10 agreed to the 1e-4 waves docs/validation.md prints (0.0115-0.0134
  // waves); 2e-4 is that rounding twice over.
  CHECK(std::abs(rule_waves - full_waves) <= 2e-4);
#endif
}

TEST_CASE("lab case: 2 waves PV horizontal coma (Noll Z8) from the 12x12 DM is recovered") {
  const Scene scene = LoadScene(Source("scenes/lab-f500.toml"));
  const SystemSimulator sim(scene, 1);
  const RealArray<double> truth = sim.PupilPhase(0);
  const std::vector<RealArray<double>> images = sim.ChannelElectrons(truth);
  const std::vector<MeasuredChannel> channels = Measured(sim, images);
  const Grid grid = Grid::Square(scene.retrieval.grid,
                                 scene.retrieval.pitch.value_or(scene.detector.pixel_pitch));
  const RealArray<double> pupil = TelescopePupil(scene.telescope, scene.relay.beam_diameter, grid);
  RetrievalOptions options;
  options.iterations = scene.retrieval.iterations;
  const MultiPlaneRetrieval<double> retrieval(
      grid, scene.source.wavelength, StretchToCommonGrid(channels, grid, scene.source.wavelength),
      pupil, options);
  const RetrievalResult result = retrieval.Run();
  const RealArray<double> mask = PupilMask(pupil);
  Image truth_image(sim.pupil_grid());
  truth_image.data = truth;
  const RealArray<double> truth_on_grid = SampleScaled(truth_image, grid, 1.0);
  const double radius = 0.5 * scene.relay.beam_diameter;
  const std::vector<double> got = ZernikeCoefficients(result.phase, mask, grid, radius, 21);
  const std::vector<double> injected = ZernikeCoefficients(truth_on_grid, mask, grid, radius, 21);
  // Requested: 2 waves PV of Z8 = sqrt(8)(3 rho^3 - 2 rho) cos(theta), PV 2 sqrt(8) per unit coefficient.
  const double requested = 2.0 / (2 * std::sqrt(8.0));
  MESSAGE("Z8: retrieved ", got[7] / (2 * M_PI), " waves, injected ", injected[7] / (2 * M_PI),
          " waves, requested ", requested, " waves");
  // 3 %: the bound for the coma term.
  CHECK(got[7] == doctest::Approx(injected[7]).epsilon(0.03));
  CHECK(injected[7] / (2 * M_PI) == doctest::Approx(requested).epsilon(0.03));
  double worst = 0;
  for (int j = 1; j < 21; ++j) {  // piston (j = 1) carries no information
    if (j == 7) continue;
    worst = std::max(worst, std::abs(got[j]));
  }
  MESSAGE("largest other term ", worst / std::abs(got[7]) * 100, " % of Z8");
  CHECK(worst < 0.05 * std::abs(got[7]));
}

TEST_CASE("planes beyond focus reconstruct as well as convergent ones") {
  const Scene scene = LoadScene(Source("scenes/divergent.toml"));
  const Trial t = RetrieveSimulated(scene, "lbfgs");
  MESSAGE("divergent: residual ", t.residual.rms_rad / (2 * M_PI), " waves RMS, ", t.summary.iterations,
          " iterations");
  CHECK(t.residual.rms_rad / (2 * M_PI) <= 0.03);
}

TEST_CASE("retrieval gradient: adjoint dot-product test and finite differences") {
  const Grid grid = Grid::Square(32, 40e-6);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  std::vector<Plane> planes;
  for (double z : {0.1, 0.3}) {
    Plane p;
    p.name = "z";
    p.z_eff = z;
    p.amplitude = RealArray<double>::NullaryExpr(32, 32, [&] { return std::abs(g(rng)); });
    p.weight = RealArray<double>::Ones(32, 32);
    planes.push_back(p);
  }
  Plane focal = planes[0];
  focal.focal = true;
  focal.focal_distance = 0.3;
  planes.push_back(focal);
  const RealArray<double> pupil = RealArray<double>::Ones(32, 32);
  const MultiPlaneRetrieval<double> r(grid, 633e-9, planes, pupil, RetrievalOptions{});
  // <A x, y> = <x, A^H y> for every plane's operator.
  for (int i = 0; i < 3; ++i) {
    ComplexArray<double> x(32, 32), y(32, 32);
    for (Eigen::Index k = 0; k < x.size(); ++k) {
      x.data()[k] = {g(rng), g(rng)};
      y.data()[k] = {g(rng), g(rng)};
    }
    const std::complex<double> lhs = (r.ForwardToPlane(x, i).conjugate() * y).sum();
    const std::complex<double> rhs = (x.conjugate() * r.AdjointFromPlane(y, i)).sum();
    CHECK(std::abs(lhs - rhs) < 1e-12 * std::abs(lhs));
  }
  RealArray<double> phase = RealArray<double>::NullaryExpr(32, 32, [&] { return g(rng); });
  RealArray<double> gradient;
  r.CostAndGradient(phase, &gradient);
  for (int k : {0, 100, 517, 1000}) {
    const double h = 1e-4;
    RealArray<double> plus = phase, minus = phase;
    plus.data()[k] += h;
    minus.data()[k] -= h;
    const double fd = (r.CostAndGradient(plus, nullptr) - r.CostAndGradient(minus, nullptr)) / (2 * h);
    // Central differences at h = 1e-4 rad: truncation ~h^2 f''' and round-off
    // ~1e-16 / h, both ~1e-8 of these ~1e-5 gradients; 1e-5 relative is the check.
    CHECK(gradient.data()[k] == doctest::Approx(fd).epsilon(1e-5));
  }
}

TEST_CASE("retrieval options are validated with the field named") {
  RetrievalOptions o;
  o.iterations = 0;
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieval.iterations = 0: must be >= 1", InvalidArgument);
  o = RetrievalOptions{};
  o.stage_tolerance = -0.1;
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieval.stage_tolerance = -0.1: must be in [0, 1]", InvalidArgument);
  o = RetrievalOptions{};
  o.final_stage_tolerance = std::nan("");
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieval.final_stage_tolerance = nan: must be in [0, 1]", InvalidArgument);
  o = RetrievalOptions{};
  o.algorithm = "magic";
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieval.algorithm = \"magic\": must be \"gs\" or \"lbfgs\"",
                       InvalidArgument);
}

namespace {
// Planes made by the reconstructor's own forward model from a known phase:
// a self-consistent problem whose exact answer is known.
std::vector<Plane> SyntheticPlanes(const MultiPlaneRetrieval<double>& model, const RealArray<double>& pupil,
                                   const RealArray<double>& phase, std::vector<Plane> planes) {
  ComplexArray<double> u(pupil.rows(), pupil.cols());
  const double norm = std::sqrt(pupil.square().sum());
  for (Eigen::Index k = 0; k < u.size(); ++k) u.data()[k] = std::polar(pupil.data()[k] / norm, phase.data()[k]);
  for (size_t i = 0; i < planes.size(); ++i) planes[i].amplitude = model.ForwardToPlane(u, static_cast<int>(i)).abs();
  return planes;
}
}  // namespace

TEST_CASE("warm start, float and double: a self-consistent problem is solved from its answer and from flat") {
  const Grid grid = Grid::Square(64, 60e-6);
  const RealArray<double> pupil = TelescopePupil(TelescopeConfig{0.5}, 2e-3, grid);
  std::vector<Plane> planes;
  for (double z : {0.15, 0.45, 0.825}) {
    Plane p;
    p.name = "z";
    p.z_eff = z;
    p.amplitude = RealArray<double>::Ones(64, 64);  // replaced by the synthetic data below
    p.weight = RealArray<double>::Ones(64, 64);
    planes.push_back(p);
  }
  RealArray<double> truth(64, 64);
  for (int i = 0; i < 64; ++i)
    for (int j = 0; j < 64; ++j) truth(i, j) = 2.0 * std::sin(grid.X(j) / 6e-4) + 1.5 * std::pow(grid.Y(i) / 1e-3, 2);
  RetrievalOptions gs;
  gs.algorithm = "gs";
  gs.iterations = 1;
  const MultiPlaneRetrieval<double> model(grid, 633e-9, planes, pupil, gs);
  planes = SyntheticPlanes(model, pupil, truth, planes);
  const RealArray<double> mask = PupilMask(pupil);
  // Warm start at the answer: one GS iteration leaves it there (round-off only).
  const MultiPlaneRetrieval<double> warm(grid, 633e-9, planes, pupil, gs);
  const RetrievalResult at_answer = warm.Run(truth);
  CHECK(at_answer.summary.final_cost < 1e-20);
  CHECK(ComparePhase(at_answer.phase, truth, mask, grid).rms_rad < 1e-9);
  // From flat, L-BFGS in double and float reach the answer; float agrees to its precision.
  RetrievalOptions lbfgs;
  lbfgs.iterations = 400;
  const RetrievalResult d = MultiPlaneRetrieval<double>(grid, 633e-9, planes, pupil, lbfgs).Run();
  const RetrievalResult f = MultiPlaneRetrieval<float>(grid, 633e-9, planes, pupil, lbfgs).Run();
  const double rms_d = ComparePhase(d.phase, truth, mask, grid).rms_rad;
  const double rms_f = ComparePhase(f.phase, truth, mask, grid).rms_rad;
  MESSAGE("self-consistent problem from flat: double ", rms_d, " rad, float ", rms_f, " rad RMS");
  CHECK(rms_d < 1e-3);  // converged to the noiseless answer: cost ~1e-10
  CHECK(rms_f < 1e-2);  // float fields: ~1e-7 relative round-off in each transform
}
