// Interaction and control matrices from DM pokes (issue 6).
//
// Measurement. Every poke's channel images go through the scene's sensor
// (sensor/sensor.h: dark removed, calibrated geometry, stretched by S onto
// the retrieval grid), as `nlcs retrieve` does. Two measurement spaces:
//  * phase: the pupil phase (rad) retrieved from the planes, the flat cold
//    (the scene's retrieval) and every poke warm-started from the flat's
//    solution; samples inside the pupil (the sensor's PupilMask), piston
//    removed;
//  * intensity: the stretched planes' intensities (fraction of each plane's
//    power per grid sample) on a support around the flat's beam, all planes
//    stacked.
//
// Decoding. With m_p the measurement of poke p, pattern row c_p and amplitude
// a (so the command is flat + a c_p), the linear model m_p = m_0 + R a c_p is
// fitted over all pokes by least squares, with the intercept m_0 free:
//   [1 a c_p] [m_0; R^T] = m_p^T   for p = 0 .. P-1.
// For push-pull (c = +-e_k) this is exactly R e_k = (m_+ - m_-) / (2 a); for
// Hadamard rows it is the decode by the pattern matrix. R is in measurement
// units per metre of DM surface command.
//
// Inversion. R = U diag(s) V^T (thin SVD); the control matrix is
// C = V diag(g) U^T with g_i = 1/s_i for kept modes (s_i >= threshold s_max,
// or the first N), 0 for dropped ones, or Tikhonov g_i = s_i / (s_i^2 +
// alpha^2), alpha = tikhonov s_max. The command that cancels a measured
// deviation y is dc = -C y (Reconstruct).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/progress.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"
#include "scene/layout.h"
#include "scene/scene.h"
#include "sensor/sensor.h"

namespace nlcs {

// How the control matrix inverts the interaction matrix.
struct ControlRegularization {
  enum class Kind { kThreshold, kModes, kTikhonov };
  Kind kind = Kind::kThreshold;
  // kThreshold: keep modes with s_i >= threshold * s_max. The default drops
  // what the sensor barely sees (piston-like modes of the DM, tails of
  // actuators outside the pupil) while keeping every mode a random DM shape
  // needs (tests/physics/imat_test.cc).
  double threshold = 1e-2;
  int modes = 0;          // kModes: keep the first `modes` (1..actuators)
  double tikhonov = 0.0;  // kTikhonov: alpha / s_max, > 0

  // Throws InvalidArgument naming the field: "imat.threshold = 2: must be in (0, 1)".
  void Validate() const;
  std::string Name() const;  // "threshold", "modes", "tikhonov"
  double Value() const;      // threshold, modes or tikhonov
};

struct ImatOptions {
  bool phase = true;      // measure the phase-space matrix
  bool intensity = true;  // measure the intensity-space matrix
  // Poke retrievals: L-BFGS evaluations (or GS iterations) from the flat's
  // solution, 0 = the scene's retrieval.iterations, and the spatial-frequency
  // stages (a poke is a small step from the flat, so the full band at once).
  int poke_iterations = 0;
  std::vector<double> poke_stages = {1.0};
  // The poke retrievals' algorithm: "" = the scene's, or "gs" / "lbfgs".
  // GS from the flat's solution takes small, deterministic steps to the
  // nearest consistent phase, so push and pull stay in the same basin.
  std::string poke_algorithm;
  // Intensity support: samples where the flat's intensity exceeds this
  // fraction of its plane's peak, grown by `support_growth` samples (pokes
  // move light a little beyond the flat's beam), and trusted (weight 1).
  double support_fraction = 1e-3;
  int support_growth = 2;
  // Patterns whose decode matrix [1 a c_p] has a singular value below this
  // fraction of its largest do not determine every actuator: refused.
  double rank_tolerance = 1e-8;
  ControlRegularization regularization;
  // Hears stage "imat: pokes" after each poke.
  ProgressSink progress;

  void Validate() const;  // "imat.<field> = <value>: <rule>"
};

// The SVD and control matrix of `matrix` (measurements x actuators) under
// `regularization`, filled into `m` (singular_values, modes, condition_number,
// mode_gains, modes_kept, control, regularization names). Throws
// InvalidArgument for an empty, non-finite or all-zero matrix, or for a mode
// count that includes a zero singular value (s_i <= eps max(M, K) s_max:
// the matrix is singular there). Such modes are never inverted; the
// condition number is then infinite.
void InvertInteraction(InteractionMatrix* m, const ControlRegularization& regularization);

// Least-squares decode of pattern measurements: `measurements` (pokes x
// measurement samples, row p = m_p) and `patterns` (pokes x actuators, row 0
// may be the flat) at `amplitude` (m per unit pattern value). Returns R
// (samples x actuators, per m) and, if asked, the intercept m_0 and the RMS
// of the fit residual. Throws InvalidArgument for mismatched sizes, fewer
// pokes than actuators + 1, or patterns that leave actuators undetermined
// (named in the message).
Eigen::MatrixXd DecodePatterns(const Eigen::MatrixXd& measurements, const Eigen::MatrixXd& patterns,
                               double amplitude, double rank_tolerance = 1e-8,
                               Eigen::VectorXd* intercept = nullptr,
                               double* residual_rms = nullptr);

// Phase-space measurement vector of a pupil phase (rad, on record.grid): the
// pupil-mask samples, row-major, their mean removed.
Eigen::VectorXd PhaseMeasurement(const ImatRecord& record, const RealArray<double>& phase);
// Intensity-space measurement vector of stretched planes (as Sensor::Stretch
// gives them): each plane's intensity on its support, planes stacked.
Eigen::VectorXd IntensityMeasurement(const ImatRecord& record, const std::vector<Plane>& planes);

// dc = -C y: the command change (m of surface per actuator) that cancels
// the measured deviation y to first order.
Eigen::VectorXd Reconstruct(const InteractionMatrix& m, const Eigen::VectorXd& deviation);
// The command change that flattens a measured pupil phase (y = its
// phase-space measurement: flat means zero phase, not the flat poke's).
Eigen::VectorXd FlatteningCommand(const ImatRecord& record, const RealArray<double>& phase);

// Measures the interaction matrices of `pokes` taken with `scene`, inverts
// them under options.regularization. Throws InvalidArgument for pokes that do
// not match the scene (no [dm], actuator count, channel count, ROI sizes, no
// flat at row 0, a non-positive amplitude) or whose patterns leave an
// actuator undetermined (the linear model needs every actuator in some
// pattern and at least actuators + 1 pokes: a legitimate rank condition, so
// an unfinished push-pull set is refused, naming the actuators it lacks);
// the messages name the poke, channel or actuator.
// Pokes are read one at a time (PokeSource::Images) and only their
// measurement vectors are kept, so memory does not grow with the images.
ImatRecord MeasureInteractionMatrices(const PokeSource& pokes, const Scene& scene,
                                      const ImatOptions& options = {});
// The same for a poke set in memory.
ImatRecord MeasureInteractionMatrices(const PokeSet& pokes, const Scene& scene,
                                      const ImatOptions& options = {});

}  // namespace nlcs
