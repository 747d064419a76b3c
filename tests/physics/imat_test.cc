// Interaction and control matrices of a noiseless simulated system (issue 6,
// item 3): the simulator makes the poke images by the exact Collins route,
// calib/ measures them through the stretch + free-space retrieval, so
// agreement with the DM model is evidence for the whole chain.
#include <doctest/doctest.h>

#include <filesystem>
#include <random>

#include "calib/imat.h"
#include "calib/simulated_pokes.h"
#include "core/error.h"
#include "optics/resample.h"
#include "scene/parse.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

// 25 nm of surface: 0.5 rad of reflected phase at the poked actuator, well
// inside the retrieval's linear range and well above its noiseless error.
constexpr double kAmplitude = 25e-9;

Eigen::MatrixXd PushPull(int k) { return PushPullPatterns(k); }

// Sylvester Hadamard rows of the smallest order n > k, its constant column
// dropped (it would duplicate the flat), +H and -H so that even orders of the
// response cancel as in push-pull.
Eigen::MatrixXd Hadamard(int k) {
  int n = 1;
  while (n < k + 1) n *= 2;
  Eigen::MatrixXd h = Eigen::MatrixXd::Ones(1, 1);
  while (h.rows() < n) {
    Eigen::MatrixXd next(2 * h.rows(), 2 * h.cols());
    next << h, h, h, -h;
    h = next;
  }
  Eigen::MatrixXd p = Eigen::MatrixXd::Zero(2 * n + 1, k);
  p.middleRows(1, n) = h.middleCols(1, k);
  p.bottomRows(n) = -h.middleCols(1, k);
  return p;
}

PokeSet Simulate(const SystemSimulator& sim, const Eigen::MatrixXd& patterns, const std::string& name,
                 double amplitude = kAmplitude) {
  return SimulatePokes(sim, patterns, amplitude, name);
}

// The DM's phase for `command` on the retrieval grid.
RealArray<double> DmPhaseOnGrid(const SystemSimulator& sim, const Eigen::VectorXd& command, const Grid& grid) {
  Image phase(sim.pupil_grid());
  phase.data = sim.DmPhaseOf(command);
  return SampleScaled(phase, grid, 1.0);
}

double Correlation(Eigen::VectorXd a, Eigen::VectorXd b) {
  a.array() -= a.mean();
  b.array() -= b.mean();
  return a.dot(b) / (a.norm() * b.norm());
}

double Rms(const Eigen::VectorXd& v) { return std::sqrt(v.squaredNorm() / static_cast<double>(v.size())); }

struct Fixture {
  Scene scene = LoadScene(Source("tests/scenes/imat-small.toml"));
  SystemSimulator sim{scene, 1};
  int k = sim.dm()->num_actuators();
};

}  // namespace

TEST_CASE("phase-space interaction matrix reproduces the DM influence functions and flattens a random shape") {
  Fixture f;
  const ImatRecord imat = MeasureInteractionMatrices(Simulate(f.sim, PushPull(f.k), "pushpull"), f.scene);
  REQUIRE(imat.phase);
  const InteractionMatrix& m = *imat.phase;
  MESSAGE(f.k, " actuators, ", imat.num_pokes, " pokes, ", imat.seconds, " s; condition number ",
          m.condition_number, ", ", m.modes_kept, " modes kept; linear-fit residual ", m.fit_residual_rms,
          " rad RMS");

  // (a) Each column against the DM model's phase per metre of command.
  double worst = 1.0, worst_gain_error = 0.0;
  int worst_actuator = -1;
  for (int a = 0; a < f.k; ++a) {
    const Eigen::VectorXd unit = Eigen::VectorXd::Unit(f.k, a);
    const Eigen::VectorXd model = PhaseMeasurement(imat, DmPhaseOnGrid(f.sim, unit, imat.grid));
    const double c = Correlation(m.matrix.col(a), model);
    if (c < worst) {
      worst = c;
      worst_actuator = a;
    }
    worst_gain_error = std::max(worst_gain_error, std::abs(m.matrix.col(a).norm() / model.norm() - 1.0));
    // 0.99: the bound (item 3).
    CHECK_MESSAGE(c > 0.99, "actuator ", a, ": correlation ", c);
  }
  MESSAGE("lowest correlation ", worst, " (actuator ", worst_actuator, "); largest gain error ",
          worst_gain_error * 100, " %");

  // (b) A seeded random DM shape: 30 nm RMS of surface per actuator, 0.45 rad
  // RMS of phase inside the pupil (the retrieval's own ~0.02 rad RMS error on
  // this grid is then ~4 %, below the 5 % to reach).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 30e-9);
  Eigen::VectorXd shape(f.k);
  for (int a = 0; a < f.k; ++a) shape(a) = g(rng);
  const Eigen::VectorXd base = f.sim.BaseCommand();
  RetrievalOptions options;
  options.iterations = f.scene.retrieval.iterations;
  PhaseSensor sensor(f.scene, options, options);
  auto retrieve = [&](const Eigen::VectorXd& command) {
    return sensor.Phase(sensor.Stretch(f.sim.ChannelElectrons(f.sim.DmPhaseOf(command))));
  };
  const RealArray<double> before = retrieve(base + shape);
  const double true_before = Rms(PhaseMeasurement(imat, DmPhaseOnGrid(f.sim, base + shape, imat.grid)));
  const double retrieved_before = Rms(PhaseMeasurement(imat, before));
  // Two control laws: drive the retrieved phase to zero (FlatteningCommand),
  // or to the flat poke's retrieved phase (the reference, which carries the
  // retrieval's own systematic error of ~0.02 rad RMS on this small grid).
  const Eigen::VectorXd to_zero = FlatteningCommand(imat, before);
  const Eigen::VectorXd to_reference = Reconstruct(m, PhaseMeasurement(imat, before) - m.reference);
  const Eigen::VectorXd after_zero = base + shape + to_zero, after_reference = base + shape + to_reference;
  const double true_zero = Rms(PhaseMeasurement(imat, DmPhaseOnGrid(f.sim, after_zero, imat.grid)));
  const double true_reference = Rms(PhaseMeasurement(imat, DmPhaseOnGrid(f.sim, after_reference, imat.grid)));
  const double retrieved_zero = Rms(PhaseMeasurement(imat, retrieve(after_zero)));
  const Eigen::VectorXd reference_deviation = PhaseMeasurement(imat, retrieve(after_reference)) - m.reference;
  const double retrieved_reference = Rms(reference_deviation);
  MESSAGE("random shape: ", true_before, " rad RMS in the pupil (retrieved ", retrieved_before, ")");
  MESSAGE("to zero: true residual ", true_zero, " rad RMS (", 100 * true_zero / true_before, " %), retrieved ",
          retrieved_zero, " (", 100 * retrieved_zero / retrieved_before, " %)");
  MESSAGE("to the reference: true residual ", true_reference, " rad RMS (", 100 * true_reference / true_before,
          " %), retrieved minus reference ", retrieved_reference, " (", 100 * retrieved_reference / retrieved_before,
          " %)");
  // 5 %: the bound (item 3), on the simulator's truth for both laws
  // and on what a lab sees (retrieved minus reference); the retrieved phase
  // driven to zero bottoms out at the retrieval's own error (~4.7 %), so it
  // is reported, not bounded.
  CHECK(true_zero < 0.05 * true_before);
  CHECK(true_reference < 0.05 * true_before);
  CHECK(retrieved_reference < 0.05 * retrieved_before);

  // The intensity-space control matrix on the same shape: y = I - I_flat is
  // linear in the phase only for small shapes, so a few iterations of the
  // loop dc = -C y. Reported (truth residual per iteration); bounded loosely.
  REQUIRE(imat.intensity);
  Eigen::VectorXd command = base + shape;
  std::string history;
  double true_last = 0.0;
  for (int iteration = 0; iteration < 4; ++iteration) {
    const std::vector<Plane> planes = sensor.Stretch(f.sim.ChannelElectrons(f.sim.DmPhaseOf(command)));
    command += Reconstruct(*imat.intensity, IntensityMeasurement(imat, planes) - imat.intensity->reference);
    true_last = Rms(PhaseMeasurement(imat, DmPhaseOnGrid(f.sim, command, imat.grid)));
    history += Concat(" ", 100 * true_last / true_before, " %");
  }
  MESSAGE("intensity-space loop on the same shape, truth residual after 1..4 iterations:", history);
  // 5 % after 4 iterations: the bound, reached by iterating because
  // the intensity response of a 0.45 rad shape is not linear.
  CHECK(true_last < 0.05 * true_before);
}

TEST_CASE("Hadamard and push-pull pokes give the same interaction matrix") {
  Fixture f;
  ImatOptions options;
  const ImatRecord pp = MeasureInteractionMatrices(Simulate(f.sim, PushPull(f.k), "pushpull"), f.scene, options);
  // A Hadamard poke moves every actuator at once: 8 nm each gives about the
  // pupil-RMS phase of one 25 nm push-pull poke, so both stay equally linear.
  const ImatRecord hd =
      MeasureInteractionMatrices(Simulate(f.sim, Hadamard(f.k), "hadamard", 8e-9), f.scene, options);
  for (const std::string space : {"phase", "intensity"}) {
    const bool phase = space == "phase";
    const Eigen::MatrixXd& a = phase ? pp.phase->matrix : pp.intensity->matrix;
    const Eigen::MatrixXd& b = phase ? hd.phase->matrix : hd.intensity->matrix;
    REQUIRE(a.rows() == b.rows());
    const double relative = (a - b).norm() / a.norm();
    double worst_column = 0.0;
    for (int c = 0; c < f.k; ++c) worst_column = std::max(worst_column, (a.col(c) - b.col(c)).norm() / a.col(c).norm());
    MESSAGE(space, ": |H - PP| / |PP| = ", relative, " (worst actuator ", worst_column, ")");
    // Phase: both decode the same linear response; what differs is each
    // poke's retrieval error (~0.5 % of a 0.5 rad poke, the test above) seen
    // through different pattern matrices. Intensity: the response is not
    // linear, and third-order terms, which neither +- design cancels, differ
    // between one actuator and all at once. Measured: phase 1.0 % overall,
    // 3.1 % worst actuator; intensity 1.5 % and 2.7 %. Bounds 2 % and 5 %.
    CHECK(relative < 0.02);
    CHECK(worst_column < 0.05);
  }
}
