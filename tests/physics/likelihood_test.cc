// The likelihood misfit (retrieval/solver.h, retrieval.misfit =
// "likelihood"): its adjoint gradient against central differences in double
// and float, the stretch's electron counts and cell variance, bad options
// refused with the field named, and a noisy low-flux retrieval of the
// paper's scene beside the amplitude misfit's.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "core/error.h"
#include "optics/resample.h"
#include "retrieval/metrics.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

constexpr int kN = 32;

// Two free-space planes and a focal one on a 32^2 grid with noisy counts:
// Poisson-like counts of mean ~20 e- plus read noise of either sign (some
// cells below zero, some far below -s, clipped there), weights with partly
// covered and empty cells, a cell variance of 6 e-^2.
std::vector<Plane> NoisyPlanes(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01;
  std::vector<Plane> planes;
  for (double z : {0.1, 0.3, 0.0}) {
    Plane p;
    p.name = "z";
    p.z_eff = z;
    p.focal = z == 0.0;
    p.focal_distance = 0.3;
    p.electrons = RealArray<double>::NullaryExpr(kN, kN, [&] { return 20.0 * u01(rng) + 8.0 * g(rng); });
    p.weight = RealArray<double>::NullaryExpr(kN, kN, [&] {
      const double v = u01(rng);
      return v < 0.1 ? 0.0 : v < 0.3 ? v : 1.0;
    });
    p.amplitude = (p.electrons.max(0.0) / p.electrons.max(0.0).sum()).sqrt();
    p.cell_variance = 6.0;
    planes.push_back(p);
  }
  return planes;
}

RetrievalOptions Likelihood() {
  RetrievalOptions o;
  o.misfit = "likelihood";
  return o;
}

// The gradient of `r` at `phase` against central differences of the double
// model `reference` at step h: at single samples (each step moves one pixel
// of every plane) and along a random direction (all samples at once).
// Returns the worst relative error.
template <typename T>
double WorstGradientError(const MultiPlaneRetrieval<T>& r, const MultiPlaneRetrieval<double>& reference,
                          const RealArray<double>& phase, double h, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  RealArray<double> gradient;
  r.CostAndGradient(phase, &gradient);
  REQUIRE(gradient.allFinite());
  auto cost = [&](const RealArray<double>& x) { return reference.CostAndGradient(x, nullptr); };
  double worst = 0.0;
  for (int k : {0, 100, 517, 1000}) {
    RealArray<double> plus = phase, minus = phase;
    plus.data()[k] += h;
    minus.data()[k] -= h;
    const double fd = (cost(plus) - cost(minus)) / (2 * h);
    worst = std::max(worst, std::abs(gradient.data()[k] - fd) / std::abs(fd));
  }
  const RealArray<double> d = RealArray<double>::NullaryExpr(kN, kN, [&] { return g(rng); });
  const double along = (gradient * d).sum();
  const double fd = (cost(phase + h * d) - cost(phase - h * d)) / (2 * h);
  return std::max(worst, std::abs(along - fd) / std::abs(fd));
}

}  // namespace

TEST_CASE("likelihood misfit: adjoint gradient against central differences, double and float") {
  std::mt19937_64 rng(22);
  std::normal_distribution<double> g;
  const Grid grid = Grid::Square(kN, 40e-6);
  const std::vector<Plane> planes = NoisyPlanes(rng);
  const RealArray<double> pupil = RealArray<double>::Ones(kN, kN);
  const RealArray<double> phase = RealArray<double>::NullaryExpr(kN, kN, [&] { return g(rng); });
  const MultiPlaneRetrieval<double> d(grid, 633e-9, planes, pupil, Likelihood());
  const MultiPlaneRetrieval<float> f(grid, 633e-9, planes, pupil, Likelihood());
  const double cost = d.CostAndGradient(phase, nullptr);
  CHECK(std::isfinite(cost));
  CHECK(cost > 0.0);  // the deviance is >= 0, and a random phase does not fit
  // Double at h = 1e-4 rad: truncation ~h^2 f''' and round-off ~1e-16 / h,
  // both ~1e-8 relative; 1e-5 is the check, as for the amplitude misfit.
  const double error_d = WorstGradientError(d, d, phase, 1e-4, rng);
  // Float's analytic gradient against the same double differences (float
  // cost differences would need a step so large that truncation dominates):
  // float fields carry ~1e-7 relative round-off per transform, and a
  // sample's gradient sums ~1e3 of them over each plane; 1e-4 is the check.
  const double error_f = WorstGradientError(f, d, phase, 1e-4, rng);
  MESSAGE("worst relative gradient error: double ", error_d, ", float ", error_f);
  CHECK(error_d < 1e-5);
  CHECK(error_f < 1e-4);
  // Float and double evaluate the same cost: float's ~1e-7 per transform.
  CHECK(f.CostAndGradient(phase, nullptr) == doctest::Approx(cost).epsilon(1e-5));
}

TEST_CASE("likelihood misfit: zero at the model's own counts, finite where a noiseless plane is dark") {
  // Counts made by the forward model from a known phase (a noiseless
  // detector: s = 0, dark cells hold 0 e-): the deviance is 0 at the answer,
  // > 0 elsewhere, and never NaN although log(0 + s) would be -inf without
  // the floor.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  const Grid grid = Grid::Square(kN, 40e-6);
  std::vector<Plane> planes = NoisyPlanes(rng);
  RealArray<double> pupil(kN, kN);
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j) pupil(i, j) = std::hypot(i - kN / 2, j - kN / 2) < kN / 4 ? 1.0 : 0.0;
  const RealArray<double> truth = RealArray<double>::NullaryExpr(kN, kN, [&] { return 0.3 * g(rng); });
  const MultiPlaneRetrieval<double> model(grid, 633e-9, planes, pupil, RetrievalOptions{});
  ComplexArray<double> u(kN, kN);
  const double norm = std::sqrt(pupil.square().sum());
  for (Eigen::Index k = 0; k < u.size(); ++k) u.data()[k] = std::polar(pupil.data()[k] / norm, truth.data()[k]);
  for (size_t i = 0; i < planes.size(); ++i) {
    planes[i].electrons = 1e4 * model.ForwardToPlane(u, static_cast<int>(i)).abs2();
    planes[i].electrons = (planes[i].electrons < 1e-3).select(0.0, planes[i].electrons);  // dark cells: 0 e-
    planes[i].weight = RealArray<double>::Ones(kN, kN);
    planes[i].cell_variance = 0.0;
  }
  const MultiPlaneRetrieval<double> r(grid, 633e-9, planes, pupil, Likelihood());
  RealArray<double> gradient;
  const double at_truth = r.CostAndGradient(truth, &gradient);
  CHECK(gradient.allFinite());
  // Only the zeroed cells (< 1e-3 of 1e4 e-) and the floor leave anything.
  CHECK(at_truth < 1e-6);
  const double off = r.CostAndGradient(RealArray<double>::Zero(kN, kN), &gradient);
  CHECK(std::isfinite(off));
  CHECK(gradient.allFinite());
  CHECK(off > 1e3 * at_truth);
}

TEST_CASE("the stretch carries each cell's electrons, read noise of either sign kept, and its variance") {
  // A 12x12 image of 10 e- per pixel with one pixel at -30 e- (read noise
  // below the bias), stretched 1:1 onto a 24-sample grid of the same pitch
  // (every cell one pixel): the amplitude takes the negative pixel as 0, the
  // electrons keep it; the cell variance is the pixel's, one pixel per cell.
  MeasuredChannel ch;
  ch.name = "c";
  ch.electrons = RealArray<double>::Constant(12, 12, 10.0);
  ch.electrons(5, 6) = -30.0;
  ch.pixel_pitch = 10e-6;
  ch.z_eff = 0.1;
  ch.scale = 1.0;
  ch.pixel_variance = 7.5;
  const Grid grid = Grid::Square(24, 10e-6);
  const Plane p = StretchToCommonGrid({ch}, grid, 633e-9).front();
  REQUIRE(p.electrons.rows() == 24);
  CHECK(p.electrons.sum() == doctest::Approx(143 * 10.0 - 30.0));
  CHECK(p.electrons.minCoeff() == doctest::Approx(-30.0));
  CHECK(p.cell_variance == doctest::Approx(7.5));
  CHECK(p.amplitude.square().sum() == doctest::Approx(1.0));
  // Doubling the grid pitch (S = 1): four pixels per cell, four times the variance.
  const Plane coarse = StretchToCommonGrid({ch}, Grid::Square(12, 20e-6), 633e-9).front();
  CHECK(coarse.cell_variance == doctest::Approx(30.0));
  // Cells the image covers in part hold its flux over the covered part scaled to the cell;
  // weighted by the covered fraction they add up to the image again.
  CHECK((coarse.electrons * coarse.weight).sum() == doctest::Approx(143 * 10.0 - 30.0));
}

TEST_CASE("likelihood misfit: bad options and planes are refused with the field named") {
  RetrievalOptions o;
  o.misfit = "poisson";
  CHECK_THROWS_WITH_AS(o.Validate(), "retrieval.misfit = \"poisson\": must be \"amplitude\" or \"likelihood\"",
                       InvalidArgument);
  o = Likelihood();
  o.algorithm = "gs";
  CHECK_THROWS_WITH_AS(o.Validate(),
                       "retrieval.misfit = \"likelihood\": needs retrieval.algorithm = \"lbfgs\" (\"gs\" replaces "
                       "amplitudes and minimises no likelihood)",
                       InvalidArgument);
  o = Likelihood();
  o.polish_gs_iterations = 5;
  CHECK_THROWS_AS(o.Validate(), InvalidArgument);
  // A plane without counts (made by hand, not by the stretch).
  std::mt19937_64 rng(3);
  std::vector<Plane> planes = NoisyPlanes(rng);
  planes[1].electrons = RealArray<double>();
  const Grid grid = Grid::Square(kN, 40e-6);
  const RealArray<double> pupil = RealArray<double>::Ones(kN, kN);
  CHECK_THROWS_AS(MultiPlaneRetrieval<double>(grid, 633e-9, planes, pupil, Likelihood()), InvalidArgument);
  planes = NoisyPlanes(rng);
  planes[0].cell_variance = -1.0;
  CHECK_THROWS_AS(MultiPlaneRetrieval<double>(grid, 633e-9, planes, pupil, Likelihood()), InvalidArgument);
}

namespace {

struct NoisyTrial {
  double waves[2] = {0.0, 0.0};   // amplitude, likelihood: residual RMS inside the pupil
  double seconds[2] = {0.0, 0.0};
};

// The paper's scene at 1e6 photons per frame (~1.5 e- per pixel at the
// nearest plane against 2.4 e- of read noise), on a 128^2 grid of 32 um
// (the 4.1 mm of the full scene's grid), one noisy frame (noise seeded),
// retrieved from flat with each misfit.
NoisyTrial RetrieveNoisy(int seed) {
  const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                {"turbulence.seed=" + std::to_string(seed), "simulation.pupil_samples = 128",
                                 "retrieval.grid = 128", "retrieval.pitch = \"32 um\"",
                                 "source.photons_per_frame = 1e6"});
  const SystemSimulator sim(scene, 1);
  const RealArray<double> truth = sim.PupilPhase(0);
  std::mt19937_64 noise(1000 + seed);
  const std::vector<RealArray<double>> images = sim.ExposeChannels(sim.ChannelElectrons(truth), noise);
  Image truth_image(sim.pupil_grid());
  truth_image.data = truth;
  NoisyTrial t;
  for (int k = 0; k < 2; ++k) {
    PhaseSensorOptions options;
    options.cold.misfit = kMisfitChoices[k];
    options.cold.iterations = scene.retrieval.iterations;
    PhaseSensor sensor(scene, options);
    const SensorPhase p = sensor.Retrieve(sensor.Stretch(images));
    REQUIRE(p.finite);
    CHECK(p.summary.misfit == kMisfitChoices[k]);
    const RealArray<double> on_grid = SampleScaled(truth_image, sensor.grid(), 1.0);
    t.waves[k] = ComparePhase(p.raw, on_grid, sensor.mask(), sensor.grid()).rms_rad / (2 * M_PI);
    t.seconds[k] = p.summary.seconds;
    MESSAGE("seed ", seed, " ", std::string(kMisfitChoices[k]), ": ", t.waves[k], " waves RMS, ", p.summary.iterations,
            " evaluations, ", p.summary.seconds, " s (", p.summary.termination, ")");
  }
  return t;
}

}  // namespace

TEST_CASE("noisy low flux: the likelihood retrieval is no worse than the amplitude one") {
  double sum[2] = {0.0, 0.0};
  const int seeds = 3;
  for (int seed = 1; seed <= seeds; ++seed) {
    const NoisyTrial t = RetrieveNoisy(seed);
    for (int k = 0; k < 2; ++k) sum[k] += t.waves[k];
  }
  MESSAGE("mean over ", seeds, " seeds: amplitude ", sum[0] / seeds, ", likelihood ", sum[1] / seeds, " waves RMS");
  // Measured (seeds 1-3): amplitude 0.193, 0.206, 0.190 waves; likelihood
  // 0.031, 0.033, 0.032. The amplitude misfit compares square roots of
  // counts that read noise dominates (and clips at 0) with equal weight
  // everywhere; the likelihood weighs each cell by its noise. The promise
  // checked is the issue's: no worse.
  CHECK(sum[1] <= sum[0]);
}
