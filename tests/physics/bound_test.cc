// The Cramer-Rao bound (retrieval/bound.h, issue 22 item 2): its Fisher
// matrix against central differences of the model's expected counts, its
// exact 1/sqrt(photons) scaling with Poisson noise alone, symmetry and
// positive definiteness, the flux nuisances' cost, the paper's scene, and
// the likelihood retrieval's scatter against it.
#include <doctest/doctest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include "optics/aperture.h"
#include "optics/resample.h"
#include "optics/zernike.h"
#include "pipeline/bound.h"
#include "retrieval/bound.h"
#include "retrieval/metrics.h"
#include "retrieval/solver.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

constexpr int kN = 32;
constexpr double kPitch = 40e-6;    // m: a 1.28 mm grid
// m: the modes' radius; the pupil is 0.97 of it (no sample on the rim, where
// the modes' disk and the pupil might disagree by round-off).
constexpr double kRadius = 0.4e-3;
constexpr double kWavelength = 633e-9;
constexpr int kModes = 15;

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// A small sensor: two free-space planes (Fresnel numbers 2.5 and 0.84) and
// one at focus, the counts the forward model expects for a phase of a few
// Zernike terms at `electrons` per plane, a few partly covered and empty
// cells, and `variance` e-^2 of read noise per cell.
struct Setup {
  Grid grid = Grid::Square(kN, kPitch);
  RealArray<double> pupil, mask, phase;
  std::vector<Plane> planes;
};

Setup MakeSetup(double electrons, double variance) {
  Setup s;
  s.pupil = RealArray<double>::Zero(kN, kN);
  for (int y = 0; y < kN; ++y)
    for (int x = 0; x < kN; ++x) s.pupil(y, x) = std::hypot(s.grid.X(x), s.grid.Y(y)) <= 0.97 * kRadius ? 1.0 : 0.0;
  s.mask = PupilMask(s.pupil);
  s.phase = 0.6 * ZernikeOnGrid(4, s.grid, kRadius) + 0.4 * ZernikeOnGrid(8, s.grid, kRadius) -
            0.3 * ZernikeOnGrid(6, s.grid, kRadius);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u01;
  for (double z : {0.1, 0.3, 0.0}) {
    Plane p;
    p.name = z == 0.0 ? "focus" : "z";
    p.z_eff = z;
    p.focal = z == 0.0;
    p.focal_distance = 0.3;
    p.weight = RealArray<double>::NullaryExpr(kN, kN, [&] {
      const double v = u01(rng);
      return v < 0.05 ? 0.0 : v < 0.15 ? v : 1.0;
    });
    p.amplitude = RealArray<double>::Ones(kN, kN) / kN;  // unused by the bound
    p.electrons = RealArray<double>::Zero(kN, kN);
    p.cell_variance = variance;
    s.planes.push_back(p);
  }
  // The model's own counts: c |u|^2 at the phase.
  RetrievalOptions options;
  options.misfit = "likelihood";
  for (Plane& p : s.planes) p.electrons.setConstant(electrons / (kN * kN));  // any light, to build the model
  const MultiPlaneRetrieval<double> model(s.grid, kWavelength, s.planes, s.pupil, options);
  ComplexArray<double> u(kN, kN);
  const double norm = std::sqrt(s.pupil.square().sum());
  for (Eigen::Index k = 0; k < u.size(); ++k) u.data()[k] = std::polar(s.pupil.data()[k] / norm, s.phase.data()[k]);
  for (int i = 0; i < 3; ++i) s.planes[i].electrons = electrons * model.ForwardToPlane(u, i).abs2();
  return s;
}

ModalBound BoundOf(const Setup& s) {
  return ZernikeCramerRao(s.grid, kWavelength, s.planes, s.pupil, s.phase, s.mask, kRadius, kModes);
}

double MinEigenvalue(const Eigen::MatrixXd& m) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(m).eigenvalues().minCoeff();
}

}  // namespace

TEST_CASE("Cramer-Rao bound: the Fisher matrix equals one from central differences of the expected counts") {
  const Setup s = MakeSetup(1e6, 6.0);
  const ModalBound bound = BoundOf(s);
  REQUIRE(bound.fisher.rows() == kModes - 1);
  // mu(a) = c |Prop(U exp(i (phi + a Z_j)))|^2 through the retrieval's own
  // ForwardToPlane, differenced: F_jk = sum w dmu_j dmu_k / (mu + s).
  RetrievalOptions options;
  options.misfit = "likelihood";
  const MultiPlaneRetrieval<double> model(s.grid, kWavelength, s.planes, s.pupil, options);
  const double norm = std::sqrt(s.pupil.square().sum());
  auto mu = [&](const RealArray<double>& phase, int i) {
    ComplexArray<double> u(kN, kN);
    for (Eigen::Index k = 0; k < u.size(); ++k) u.data()[k] = std::polar(s.pupil.data()[k] / norm, phase.data()[k]);
    return RealArray<double>(s.planes[i].electrons.sum() * model.ForwardToPlane(u, i).abs2());
  };
  // h = 1e-4 rad: the differences' truncation error, ~h^2 mu''' / 6, was
  // measured at 1.8e-6 of F's largest entry at h = 1e-3 and 1.8e-8 at 1e-4
  // (it goes as h^2); round-off, ~1e-16 mu / h, is ~1e-12. 1e-6 is the check.
  const double h = 1e-4;
  Eigen::MatrixXd fd = Eigen::MatrixXd::Zero(kModes - 1, kModes - 1);
  for (int i = 0; i < 3; ++i) {
    const LikelihoodConstants k = LikelihoodConstantsOf(s.planes[i], kN, kN);
    const RealArray<double> var = mu(s.phase, i) + k.shift;
    std::vector<RealArray<double>> d;
    for (int j = 2; j <= kModes; ++j) {
      const RealArray<double> z = ZernikeOnGrid(j, s.grid, kRadius);
      d.push_back((mu(s.phase + h * z, i) - mu(s.phase - h * z, i)) / (2 * h));
    }
    for (int a = 0; a < kModes - 1; ++a)
      for (int b = 0; b < kModes - 1; ++b) fd(a, b) += (s.planes[i].weight * d[a] * d[b] / var).sum();
  }
  const double worst = (bound.fisher - fd).cwiseAbs().maxCoeff() / fd.cwiseAbs().maxCoeff();
  MESSAGE("Fisher matrix: analytic against central differences, worst ", worst, " of the largest entry");
  CHECK(worst < 1e-6);
}

TEST_CASE("Cramer-Rao bound: symmetric, positive definite, and the fluxes' nuisance only raises it") {
  const Setup s = MakeSetup(1e6, 6.0);
  const ModalBound b = BoundOf(s);
  CHECK((b.fisher - b.fisher.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * b.fisher.cwiseAbs().maxCoeff());
  CHECK(MinEigenvalue(b.fisher) > 0.0);
  CHECK(MinEigenvalue(b.covariance) > 0.0);
  // Estimating the planes' fluxes alongside can only cost the modes:
  // covariance - F_modes^-1 is positive semi-definite (to round-off).
  const Eigen::MatrixXd known_flux = b.fisher.inverse();
  CHECK(MinEigenvalue(b.covariance - known_flux) >= -1e-9 * known_flux.diagonal().maxCoeff());
  REQUIRE(b.sigma_rad.size() == size_t(kModes - 1));
  for (size_t j = 0; j < b.sigma_rad.size(); ++j) {
    CHECK(b.noll[j] == int(j) + 2);
    CHECK(b.sigma_rad[j] == doctest::Approx(std::sqrt(b.covariance(j, j))));
  }
  CHECK(b.rms_rad_no_tilt < b.rms_rad);
  CHECK(b.plane_electrons[0] == doctest::Approx(1e6));
  // With Poisson noise alone and every cell measured, the flux is orthogonal
  // to the phase (sum |u|^2 = 1 whatever it is) and costs nothing; 1e-4 for
  // the likelihood's floor (1e-6 of the mean count), which is not Poisson.
  Setup poisson = MakeSetup(1e6, 0.0);
  for (Plane& p : poisson.planes) p.weight.setOnes();
  const ModalBound bp = BoundOf(poisson);
  const Eigen::MatrixXd inverse = bp.fisher.inverse();
  CHECK((bp.covariance - inverse).cwiseAbs().maxCoeff() <= 1e-4 * inverse.cwiseAbs().maxCoeff());
}

TEST_CASE("Cramer-Rao bound: exactly 1/sqrt(photons) with Poisson noise alone, slower with read noise") {
  // Poisson only: mu, dmu and the floor (1e-6 of the mean count) all scale
  // with the flux, so F does, exactly; 1e-9 is round-off in the sums.
  const ModalBound low = BoundOf(MakeSetup(1e5, 0.0)), high = BoundOf(MakeSetup(1e7, 0.0));
  MESSAGE("Poisson only: ", low.rms_rad, " rad at 1e5 e- per plane, ", high.rms_rad, " rad at 1e7");
  CHECK(low.rms_rad / high.rms_rad == doctest::Approx(10.0).epsilon(1e-9));
  for (size_t j = 0; j < low.sigma_rad.size(); ++j) {
    CHECK(low.sigma_rad[j] / high.sigma_rad[j] == doctest::Approx(10.0).epsilon(1e-9));
  }
  // Read noise weighs more at low flux: the bound falls faster than 1/sqrt.
  const ModalBound low_read = BoundOf(MakeSetup(1e5, 6.0)), high_read = BoundOf(MakeSetup(1e7, 6.0));
  CHECK(low_read.rms_rad / high_read.rms_rad > 10.0 * (1.0 + 1e-3));
  CHECK(low_read.rms_rad > low.rms_rad);
}

TEST_CASE("Cramer-Rao bound of the paper's scene: its planes hold the scene's light, the bound is below the truth") {
  // The likelihood test's reduced scene (128^2 grid of 32 um, the 4.1 mm of
  // the full scene's), at 1e6 photons per frame.
  const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                {"simulation.pupil_samples = 128", "retrieval.grid = 128",
                                 "retrieval.pitch = \"32 um\"", "source.photons_per_frame = 1e6"});
  const SceneBound b = SceneZernikeBound(scene, 36);
  double electrons = 0.0;
  for (double c : b.bound.plane_electrons) electrons += c;
  MESSAGE("bound ", b.bound.rms_rad / (2 * std::numbers::pi), " waves RMS (", b.bound.rms_rad_no_tilt / (2 * std::numbers::pi),
          " without tip/tilt), truth ", b.truth_rms_rad / (2 * std::numbers::pi), " waves, ", electrons, " e- on the grid");
  // The photo-electrons are photons x QE (0.65); the far plane loses a few
  // per cent off the grid (retrieval/stretch.h: 3.9 % at this grid's size).
  CHECK(electrons <= 1e6 * 0.65 * (1 + 1e-9));
  CHECK(electrons >= 0.95 * 1e6 * 0.65);
  CHECK(b.bound.noll.size() == 35);
  CHECK(b.bound.rms_rad > 0.0);
  CHECK(b.bound.rms_rad < b.truth_rms_rad);
  CHECK(b.bound.rms_rad_no_tilt < b.bound.rms_rad);
}


namespace {

// The likelihood retrieval's per-mode scatter over noisy frames of the
// reduced paper scene against the bound: the standard deviation over
// `seeds` noise seeds of each of Noll modes 2..36 of the residual, around
// its mean over the seeds (the retrieval's bias, the same in every frame,
// is no part of a variance), as sqrt(sum of variances / sum of bounds^2).
double ScatterOverBound(double photons, int seeds) {
  const Scene scene = LoadScene(Source("scenes/paper-sim-f300.toml"),
                                {"simulation.pupil_samples = 128", "retrieval.grid = 128",
                                 "retrieval.pitch = \"32 um\"",
                                 Concat("source.photons_per_frame = ", photons)});
  const SceneBound b = SceneZernikeBound(scene, 36);
  const SystemSimulator sim(scene, 1);
  const RealArray<double> truth = sim.PupilPhase(0);
  const std::vector<RealArray<double>> expected = sim.ChannelElectrons(truth);
  PhaseSensorOptions options;
  options.cold.misfit = "likelihood";
  options.cold.iterations = scene.retrieval.iterations;
  PhaseSensor sensor(scene, options);
  Image truth_image(sim.pupil_grid());
  truth_image.data = truth;
  const RealArray<double> on_grid = SampleScaled(truth_image, sensor.grid(), 1.0);
  std::vector<std::vector<double>> coefficients;
  for (int seed = 1; seed <= seeds; ++seed) {
    std::mt19937_64 noise(500 + seed);
    const SensorPhase p = sensor.Retrieve(sensor.Stretch(sim.ExposeChannels(expected, noise)));
    const PhaseResidual r = ComparePhase(p.raw, on_grid, sensor.mask(), sensor.grid());
    coefficients.push_back(
        ZernikeCoefficients(r.residual, sensor.mask(), sensor.grid(), 0.5 * scene.relay.beam_diameter, 36));
  }
  double variance = 0.0, bound = 0.0;
  for (int j = 1; j < 36; ++j) {
    double mean = 0.0, square = 0.0;
    for (const auto& c : coefficients) mean += c[j] / seeds;
    for (const auto& c : coefficients) square += (c[j] - mean) * (c[j] - mean) / (seeds - 1);
    variance += square;
    bound += b.bound.sigma_rad[j - 1] * b.bound.sigma_rad[j - 1];
  }
  MESSAGE(photons, " photons: scatter of modes 2..36 ", std::sqrt(variance) / (2 * std::numbers::pi),
          " waves, bound ", std::sqrt(bound) / (2 * std::numbers::pi), " waves");
  return std::sqrt(variance / bound);
}

}  // namespace

TEST_CASE("Cramer-Rao bound: the likelihood retrieval's per-mode scatter is within 2x of it") {
  // Measured, seeds 501-506: 1.40 at 1e6 photons, 1.48 at 1e7, 1.43 at 1e8.
  // The check runs 1e7. Below 1 would break the bound (the estimator is
  // near unbiased for these modes at this flux); 0.8 leaves room for the
  // estimate's own scatter (35 modes x 5 degrees of freedom: ~5 % on the
  // ratio, 4 sigma). 2 is the factor.
  const double ratio = ScatterOverBound(1e7, 6);
  MESSAGE("scatter / bound = ", ratio);
  CHECK(ratio >= 0.8);
  CHECK(ratio <= 2.0);
}
