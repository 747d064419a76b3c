// Multi-plane phase retrieval in the free-space (z_eff) frame.
//
// The pupil field U (on the common grid) reaches plane i by free-space
// Fresnel propagation over z_eff_i (a periodic transfer function, prepared
// once), or by a centred FFT for a plane at focus. Two algorithms behind one
// entry point:
//  * "gs": multi-plane Gerchberg-Saxton, sequential through the planes in
//    order of z_eff and back to the pupil, replacing amplitudes with the
//    measured ones where their weight is 1 (a weighted blend elsewhere), and
//    the known pupil amplitude at the pupil.
//  * "lbfgs": the same amplitude misfit minimised over the pupil phase with
//    NLopt's L-BFGS, gradient by the adjoint (checked against finite
//    differences and a dot-product test), coarse to fine in spatial
//    frequency so large aberrations do not trap it; it returns an unwrapped
//    phase directly. Optionally finished by GS iterations.
// Two misfits (RetrievalOptions::misfit):
//  * "amplitude": sum_i sum_x w (|u_i| - a_i)^2 / sum_i sum_x w a_i^2.
//  * "likelihood": the detector's negative log-likelihood, for "lbfgs".
//    Each cell of plane i holds n measured electrons (Plane::electrons) and
//    expects mu = c_i |u_i|^2, c_i = sum_x n (u has unit power over the
//    grid, as a_i^2 has). Its noise is the photo-electrons' Poisson noise
//    plus a Gaussian of variance s (Plane::cell_variance: read noise,
//    quantisation and dark shot noise), which the shifted-Poisson model
//    n + s ~ Poisson(mu + s) matches in mean and variance (Snyder, Hammoud &
//    White 1993, J. Opt. Soc. Am. A 10, 1014; the maximum-likelihood phase
//    diversity of Paxman, Schulz & Fienup 1992 is its Poisson limit). Per
//    cell, with n clipped at >= -s:
//      L = w [(mu + s) - (n + s) - (n + s) log((mu + s) / (n + s))],
//    the deviance / 2 (0 where mu = n), summed and divided by sum_i c_i, so
//    the cost is per detected electron and L-BFGS's relative tolerance means
//    the same at any flux; dL/du* = w c_i (1 - (n + s) / (mu + s)) u. A floor
//    of 1e-6 of the plane's mean count per cell is added to s, so a
//    noiseless detector's dark cells keep the logarithm finite. The weight
//    w (the covered fraction of the cell) makes a partly covered cell's term
//    exactly the shifted-Poisson likelihood of the part that is measured.
//    Saturated and non-finite pixels have w = 0.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/progress.h"
#include "optics/fft.h"
#include "optics/grid.h"
#include "retrieval/stretch.h"

namespace nlcs {

// The accepted values of RetrievalOptions::misfit.
inline constexpr const char* kMisfitChoices[] = {"amplitude", "likelihood"};

struct RetrievalOptions {
  std::string algorithm = "lbfgs";  // "gs" or "lbfgs"
  // "amplitude" or "likelihood" (above); "likelihood" needs "lbfgs" and no GS polish.
  std::string misfit = "amplitude";
  int iterations = 300;             // GS iterations, or L-BFGS evaluations per stage
  double tolerance = 1e-10;         // stop when the relative cost change per iteration is below
  // Spatial-frequency stages of "lbfgs" as fractions of the grid's Nyquist band.
  std::vector<double> stages = {0.0625, 0.125, 0.25, 1.0};
  // An L-BFGS stage ends once its best cost fell by less than this fraction
  // of itself over its last 5 evaluations (0: only `iterations` and
  // `tolerance` end it): `stage_tolerance` for the bands below the full one,
  // `final_stage_tolerance` for the last stage.
  // On the paper's scene (10 seeds) 0.1 and 1e-3 end the stages after
  // 48-106 evaluations in all, where 300 per stage took ~965, at the same
  // residual to 1e-4 waves (docs/performance.md).
  double stage_tolerance = 0.1;
  double final_stage_tolerance = 1e-3;
  int polish_gs_iterations = 0;     // GS iterations after "lbfgs"
  bool use_pupil_amplitude = true;  // impose the known pupil amplitude
  // How the FFT plans are chosen (optics/fft.h): timed, as the iterations run
  // thousands of transforms (up to ~12x faster than kEstimate's at 256^2);
  // they repeat from run to run through the process's FFT wisdom store.
  FftRigor fft_rigor = FftRigor::kMeasure;
  // When given, hears each GS iteration (stage "retrieve: gs", or "retrieve:
  // gs polish" after L-BFGS) and each L-BFGS evaluation (stage "retrieve:
  // lbfgs stage 2/4") with the cost; empty for the frame-by-frame loop.
  ProgressSink progress;
  // Validates; messages name the field: "retrieval.iterations = 0: must be >= 1".
  void Validate() const;
};

struct RetrievalSummary {
  std::string algorithm;
  std::string misfit;       // RetrievalOptions::misfit ("amplitude" for GS)
  std::string termination;  // why it stopped (NLopt codes translated)
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  std::vector<double> cost_history;
  double seconds = 0.0;
};

struct RetrievalResult {
  RealArray<double> phase;      // rad at the pupil; unwrapped for lbfgs, wrapped (-pi, pi] for gs
  bool phase_is_wrapped = true;
  RealArray<double> amplitude;  // at the pupil
  RetrievalSummary summary;
};

// The likelihood misfit's constants of one plane (the model above): c, the
// electrons it holds on the grid (the sum of Plane::electrons); the floor,
// 1e-6 of its mean count per cell; and s, Plane::cell_variance plus the
// floor. Throws InvalidArgument naming the plane for electrons that are not
// finite or not on a rows x cols grid, a negative or non-finite cell
// variance, or no light (c <= 0).
struct LikelihoodConstants {
  double counts = 0.0;  // c (e-)
  double floor = 0.0;   // e-^2
  double shift = 0.0;   // s (e-^2)
};
LikelihoodConstants LikelihoodConstantsOf(const Plane& plane, int rows, int cols);

// Everything that does not change between frames is prepared once here:
// transfer functions, FFT plans, the pupil amplitude.
template <typename T>
class MultiPlaneRetrieval {
 public:
  // `pupil_amplitude` (on `grid`) may be empty for an unknown pupil.
  MultiPlaneRetrieval(const Grid& grid, double wavelength, const std::vector<Plane>& planes,
                      const RealArray<double>& pupil_amplitude, RetrievalOptions options);
  ~MultiPlaneRetrieval();

  // Runs from `start_phase` (rad, unwrapped; empty = flat) and returns the pupil field estimate.
  RetrievalResult Run(const RealArray<double>& start_phase = {}) const;
  // Replaces the measured amplitudes (same planes and grid), e.g. the next frame.
  void SetMeasurements(const std::vector<Plane>& planes);

  // The cost and its gradient with respect to the pupil phase (rad); for tests.
  double CostAndGradient(const RealArray<double>& phase, RealArray<double>* gradient) const;
  // One forward model: pupil phase -> complex field at plane i; and its adjoint.
  ComplexArray<T> ForwardToPlane(const ComplexArray<T>& pupil, int plane) const;
  ComplexArray<T> AdjointFromPlane(const ComplexArray<T>& field, int plane) const;

 private:
  struct Prepared;
  // `phase` empty = a flat start.
  RetrievalResult RunGs(const RealArray<double>& phase, int iterations, RetrievalSummary summary) const;
  RetrievalResult RunLbfgs(const RealArray<double>& start) const;
  Grid grid_;
  double wavelength_;
  RetrievalOptions options_;
  std::unique_ptr<Prepared> prepared_;
};

extern template class MultiPlaneRetrieval<float>;
extern template class MultiPlaneRetrieval<double>;

}  // namespace nlcs
