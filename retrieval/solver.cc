#include "retrieval/solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlopt.hpp>
#include <exception>
#include <limits>
#include <optional>
#include <stdexcept>

#include "core/error.h"
#include "optics/fft.h"
#include "retrieval/internal/band_basis.h"
#include "retrieval/internal/gs_kernels.h"

namespace nlcs {
namespace {

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

void RetrievalOptions::Validate() const {
  if (algorithm != "gs" && algorithm != "lbfgs") {
    throw InvalidArgument(Concat("retrieval.algorithm = \"", algorithm,
                                 "\": must be \"gs\" or \"lbfgs\""));
  }
  if (misfit != "amplitude" && misfit != "likelihood") {
    throw InvalidArgument(Concat("retrieval.misfit = \"", misfit, "\": must be \"amplitude\" or \"likelihood\""));
  }
  if (misfit == "likelihood" && algorithm != "lbfgs") {
    throw InvalidArgument(Concat("retrieval.misfit = \"likelihood\": needs retrieval.algorithm = \"lbfgs\" (",
                                 "\"", algorithm, "\" replaces amplitudes and minimises no likelihood)"));
  }
  if (misfit == "likelihood" && polish_gs_iterations > 0) {
    throw InvalidArgument(Concat("retrieval polish_gs_iterations = ", polish_gs_iterations,
                                 ": GS polishes the amplitude misfit; use 0 with retrieval.misfit = \"likelihood\""));
  }
  if (iterations < 1) throw InvalidArgument(Concat("retrieval.iterations = ", iterations, ": must be >= 1"));
  if (!(tolerance >= 0.0) || !std::isfinite(tolerance)) {
    throw InvalidArgument(Concat("retrieval.tolerance = ", tolerance, ": must be finite and >= 0"));
  }
  if (stages.empty()) throw InvalidArgument("retrieval stages: must hold at least one band");
  for (double s : stages) {
    if (!(s > 0.0 && s <= 1.0)) {
      throw InvalidArgument(Concat("retrieval stage band = ", s, ": must be in (0, 1]"));
    }
  }
  for (const auto& [name, value] : {std::pair{"stage_tolerance", stage_tolerance},
                                     std::pair{"final_stage_tolerance", final_stage_tolerance}}) {
    if (!(value >= 0.0 && value <= 1.0)) {
      throw InvalidArgument(Concat("retrieval.", name, " = ", value, ": must be in [0, 1]"));
    }
  }
  if (polish_gs_iterations < 0) {
    throw InvalidArgument(Concat("retrieval polish_gs_iterations = ", polish_gs_iterations,
                                 ": must be >= 0"));
  }
}

LikelihoodConstants LikelihoodConstantsOf(const Plane& plane, int rows, int cols) {
  if (plane.electrons.rows() != rows || plane.electrons.cols() != cols || !plane.electrons.allFinite()) {
    throw InvalidArgument(Concat("plane ", plane.name, ": no finite electron counts on the retrieval grid, which "
                                 "retrieval.misfit = \"likelihood\" needs (planes from the sensor carry them)"));
  }
  if (!(plane.cell_variance >= 0.0) || !std::isfinite(plane.cell_variance)) {
    throw InvalidArgument(Concat("plane ", plane.name, ": cell variance ", plane.cell_variance,
                                 " e-^2: must be finite and >= 0"));
  }
  LikelihoodConstants k;
  k.counts = plane.electrons.sum();
  if (!(k.counts > 0.0)) {
    throw InvalidArgument(Concat("plane ", plane.name, ": holds ", k.counts, " electrons on the grid; the likelihood "
                                 "needs light (check the exposure)"));
  }
  k.floor = 1e-6 * k.counts / (double(rows) * cols);
  k.shift = plane.cell_variance + k.floor;
  return k;
}

// ---------------------------------------------------------------- prepared

template <typename T>
struct MultiPlaneRetrieval<T>::Prepared {
  Fft2<T> fft;
  int n = 0;                         // samples
  std::vector<Plane> planes;         // as given
  std::vector<int> fresnel;          // indices of free-space planes in order of z_eff
  std::vector<int> focal;            // indices of focal planes
  // Pupil -> plane i transfer function / N (FFT order) as its y and x factors
  // (hy carries the 1/N), and the conjugate factors (plane i -> pupil); focal: empty.
  std::vector<std::vector<std::complex<T>>> h_y, h_x, h_y_conj, h_x_conj;
  // Sequential hops pupil->f0, f0->f1, ..., f_last->pupil, each as its y and x
  // factors (the transfer function separates; hop_y carries the 1/N).
  std::vector<std::vector<std::complex<T>>> hop_y, hop_x;
  std::vector<bool> unit_weight;     // plane i has weight 1 everywhere
  std::vector<RealArray<T>> amplitude, weight;
  RealArray<T> pupil;                // known pupil amplitude (unit power) or empty
  // Transforms for a pupil-plane field, which vanishes outside the pupil's
  // rows: set when the pupil leaves rows of the grid dark.
  std::optional<Fft2Band<T>> pupil_band;
  double norm = 1.0;                 // amplitude: sum_i sum w a^2; likelihood: sum_i c_i
  // The likelihood misfit (solver.h): per plane the shifted counts
  // max(n + s, 0) + floor, c_i, and s + floor.
  bool likelihood = false;
  std::vector<RealArray<T>> shifted;
  std::vector<T> counts, shift;
  // Work buffers: a 256^2 array is 1 MB and the iteration must not allocate.
  mutable ComplexArray<T> field, spectrum, back, back_focal, work;
  Prepared(int ny, int nx, FftRigor rigor)
      : fft(ny, nx, rigor), field(ny, nx), spectrum(ny, nx), back(ny, nx), back_focal(ny, nx), work(ny, nx) {}
};

template <typename T>
MultiPlaneRetrieval<T>::MultiPlaneRetrieval(const Grid& grid, double wavelength,
                                            const std::vector<Plane>& planes,
                                            const RealArray<double>& pupil_amplitude,
                                            RetrievalOptions options)
    : grid_(grid), wavelength_(wavelength), options_(std::move(options)) {
  grid.Validate("retrieval grid");
  RequirePositive(wavelength, "wavelength (m)");
  options_.Validate();
  if (planes.empty()) throw InvalidArgument("retrieval needs at least one plane");
  prepared_ = std::make_unique<Prepared>(grid.ny, grid.nx, options_.fft_rigor);
  Prepared& p = *prepared_;
  p.n = grid.nx * grid.ny;
  for (size_t i = 0; i < planes.size(); ++i) {
    if (planes[i].focal) p.focal.push_back(static_cast<int>(i));
    else p.fresnel.push_back(static_cast<int>(i));
  }
  std::sort(p.fresnel.begin(), p.fresnel.end(),
            [&](int a, int b) { return planes[a].z_eff < planes[b].z_eff; });
  for (auto* factors : {&p.h_y, &p.h_x, &p.h_y_conj, &p.h_x_conj}) factors->resize(planes.size());
  for (int i : p.fresnel) {
    internal::SeparableFresnelHop(grid.ny, grid.nx, grid.dy, grid.dx, wavelength, planes[i].z_eff, &p.h_y[i], &p.h_x[i]);
    for (const std::complex<T>& v : p.h_y[i]) p.h_y_conj[i].push_back(std::conj(v));
    for (const std::complex<T>& v : p.h_x[i]) p.h_x_conj[i].push_back(std::conj(v));
  }
  // Sequential hops as their separable y and x factors.
  auto separable_hop = [&](double z) {
    p.hop_y.emplace_back();
    p.hop_x.emplace_back();
    internal::SeparableFresnelHop(grid.ny, grid.nx, grid.dy, grid.dx, wavelength, z, &p.hop_y.back(), &p.hop_x.back());
  };
  double previous = 0.0;
  for (int i : p.fresnel) {
    separable_hop(planes[i].z_eff - previous);
    previous = planes[i].z_eff;
  }
  separable_hop(-previous);
  if (pupil_amplitude.size() > 0) {
    if (pupil_amplitude.rows() != grid.ny || pupil_amplitude.cols() != grid.nx) {
      throw InvalidArgument("retrieval pupil amplitude: shape differs from the retrieval grid");
    }
    const double power = pupil_amplitude.square().sum();
    if (!(power > 0.0)) throw InvalidArgument("retrieval pupil amplitude is all zero");
    p.pupil = (pupil_amplitude / std::sqrt(power)).template cast<T>();
    p.pupil_band = internal::PupilRowBand<T>(pupil_amplitude, options_.fft_rigor);
  }
  SetMeasurements(planes);
}

template <typename T>
MultiPlaneRetrieval<T>::~MultiPlaneRetrieval() = default;

template <typename T>
void MultiPlaneRetrieval<T>::SetMeasurements(const std::vector<Plane>& planes) {
  Prepared& p = *prepared_;
  if (!p.planes.empty() && planes.size() != p.planes.size()) {
    throw InvalidArgument("SetMeasurements: the number of planes changed");
  }
  p.planes = planes;
  p.amplitude.clear();
  p.weight.clear();
  p.unit_weight.clear();
  p.shifted.clear();
  p.counts.clear();
  p.shift.clear();
  p.likelihood = options_.misfit == "likelihood";
  p.norm = 0.0;
  for (const Plane& plane : planes) {
    if (plane.amplitude.rows() != grid_.ny || plane.amplitude.cols() != grid_.nx ||
        plane.weight.rows() != grid_.ny || plane.weight.cols() != grid_.nx) {
      throw InvalidArgument(Concat("plane ", plane.name, ": not on the retrieval grid"));
    }
    if (!plane.amplitude.allFinite() || !plane.weight.allFinite()) {
      throw InvalidArgument(Concat("plane ", plane.name, ": non-finite amplitude or weight"));
    }
    p.amplitude.push_back(plane.amplitude.template cast<T>());
    p.weight.push_back(plane.weight.template cast<T>());
    p.unit_weight.push_back((plane.weight == 1.0).all());
    if (!p.likelihood) {
      p.norm += (plane.weight * plane.amplitude.square()).sum();
      continue;
    }
    const LikelihoodConstants k = LikelihoodConstantsOf(plane, grid_.ny, grid_.nx);
    p.counts.push_back(static_cast<T>(k.counts));
    p.shift.push_back(static_cast<T>(k.shift));
    p.shifted.push_back(((plane.electrons + plane.cell_variance).max(0.0) + k.floor).template cast<T>());
    p.norm += k.counts;
  }
  if (!(p.norm > 0.0)) throw InvalidArgument("retrieval: every plane has zero weight or no light");
}

template <typename T>
ComplexArray<T> MultiPlaneRetrieval<T>::ForwardToPlane(const ComplexArray<T>& pupil, int i) const {
  const Prepared& p = *prepared_;
  ComplexArray<T> u = pupil;
  if (p.planes[i].focal) {
    p.fft.CentredForward(u.data());
    u *= static_cast<T>(1.0 / std::sqrt(double(p.n)));  // unitary
  } else {
    p.fft.Forward(u.data());
    internal::MultiplySeparable(u.data(), p.h_y[i].data(), p.h_x[i].data(), grid_.ny, grid_.nx);
    p.fft.InverseUnscaled(u.data());
  }
  return u;
}

template <typename T>
ComplexArray<T> MultiPlaneRetrieval<T>::AdjointFromPlane(const ComplexArray<T>& field, int i) const {
  const Prepared& p = *prepared_;
  ComplexArray<T> u = field;
  if (p.planes[i].focal) {
    p.fft.CentredInverseUnscaled(u.data());
    u *= static_cast<T>(1.0 / std::sqrt(double(p.n)));
  } else {
    p.fft.Forward(u.data());
    internal::MultiplySeparable(u.data(), p.h_y_conj[i].data(), p.h_x_conj[i].data(), grid_.ny, grid_.nx);
    p.fft.InverseUnscaled(u.data());
  }
  return u;
}

template <typename T>
double MultiPlaneRetrieval<T>::CostAndGradient(const RealArray<double>& phase,
                                               RealArray<double>* gradient) const {
  const Prepared& p = *prepared_;
  ComplexArray<T>& pupil = p.field;
  const bool known = p.pupil.size() > 0;
  const T flat = T(1) / std::sqrt(T(p.n));
  for (Eigen::Index k = 0; k < pupil.size(); ++k) {
    const T a = known ? p.pupil.data()[k] : flat;
    // No sin/cos where the pupil is dark (most of a grid padded for the far planes).
    pupil.data()[k] = a == T(0) ? std::complex<T>(0) : std::polar(a, static_cast<T>(phase.data()[k]));
  }
  // All free-space planes share FFT(U).
  p.spectrum = pupil;
  // The pupil field is zero outside the pupil's rows.
  if (p.pupil_band) p.pupil_band->Forward(p.spectrum.data());
  else p.fft.Forward(p.spectrum.data());
  const T unitary = static_cast<T>(1.0 / std::sqrt(double(p.n)));
  p.back.setZero();
  p.back_focal.setZero();
  double cost = 0.0;
  ComplexArray<T>& u = p.work;
  for (size_t i = 0; i < p.planes.size(); ++i) {
    const bool focal = p.planes[i].focal;
    if (focal) {
      u = pupil * unitary;
      p.fft.CentredForward(u.data());
    } else {
      u = p.spectrum;
      internal::MultiplySeparable(u.data(), p.h_y[i].data(), p.h_x[i].data(), grid_.ny, grid_.nx);
      p.fft.InverseUnscaled(u.data());
    }
    // Cost, and dL/du* in place: w (|u| - a) u / |u|, or the likelihood's.
    cost += p.likelihood ? internal::LikelihoodGradient(u.data(), p.shifted[i].data(), p.weight[i].data(),
                                                        p.counts[i], p.shift[i], u.size())
                         : internal::MisfitGradient(u.data(), p.amplitude[i].data(), p.weight[i].data(), u.size());
    if (gradient == nullptr) continue;
    if (focal) {
      p.fft.CentredInverseUnscaled(u.data());
      p.back_focal += u * unitary;
    } else {
      p.fft.Forward(u.data());
      internal::AddSeparableProduct(p.back.data(), u.data(), p.h_y_conj[i].data(), p.h_x_conj[i].data(),
                                    grid_.ny, grid_.nx);
    }
  }
  if (gradient != nullptr) {
    // Only G inside the pupil enters the gradient (G times the pupil field).
    if (p.pupil_band) p.pupil_band->InverseUnscaled(p.back.data());
    else p.fft.InverseUnscaled(p.back.data());
    p.back += p.back_focal;  // G = dL/dU*
    gradient->resize(grid_.ny, grid_.nx);
    // dL/dphi = -2 Im(conj(G) U), normalised like the cost.
    const double scale = -2.0 / p.norm;
    for (Eigen::Index k = 0; k < pupil.size(); ++k) {
      gradient->data()[k] =
          scale * static_cast<double>(std::imag(std::conj(p.back.data()[k]) * pupil.data()[k]));
    }
  }
  return cost / p.norm;
}

template <typename T>
RetrievalResult MultiPlaneRetrieval<T>::RunGs(const RealArray<double>& phase, int iterations,
                                              RetrievalSummary summary) const {
  const Prepared& p = *prepared_;
  const auto start = std::chrono::steady_clock::now();
  const bool known = p.pupil.size() > 0 && options_.use_pupil_amplitude;
  ComplexArray<T>& u = p.field;
  const T flat = T(1) / std::sqrt(T(p.n));
  for (Eigen::Index k = 0; k < u.size(); ++k) {
    const T a = p.pupil.size() > 0 ? p.pupil.data()[k] : flat;
    // A flat start needs no sin/cos per sample.
    u.data()[k] = phase.size() == 0 ? std::complex<T>(a) : std::polar(a, static_cast<T>(phase.data()[k]));
  }
  std::complex<T>* data = u.data();
  const Eigen::Index count = u.size();
  const int ny = grid_.ny, nx = grid_.nx;
  // Free-space plane s of the sweep is plane fresnel[s]; unit weights skip
  // reading the weight array (null = 1 everywhere).
  auto weight = [&](int i) { return p.unit_weight[i] ? nullptr : p.weight[i].data(); };
  auto sweep_amplitude = [&](int s) { return p.amplitude[p.fresnel[s]].data(); };
  auto sweep_weight = [&](int s) { return weight(p.fresnel[s]); };
  double previous = std::numeric_limits<double>::infinity();
  summary.termination = Concat("iteration limit (", iterations, ")");
  int done = 0;
  const std::string stage = summary.algorithm == "gs" ? "retrieve: gs" : "retrieve: gs polish";
  // With the pupil constraint the field leaves and (without focal planes, which
  // read the whole back-propagated field) re-enters the pupil plane zero
  // outside the pupil's rows, so those two transforms skip the dark rows.
  const Fft2Band<T>* band = known && p.pupil_band ? &*p.pupil_band : nullptr;
  const bool band_back = band != nullptr && p.focal.empty();
  // The pupil constraint's rows: the band's when the rest is zero already.
  const std::ptrdiff_t pupil_offset = band_back ? std::ptrdiff_t(band->row_begin()) * nx : 0;
  const std::ptrdiff_t pupil_count = band_back ? std::ptrdiff_t(band->row_end() - band->row_begin()) * nx : count;
  for (int it = 0; it < iterations; ++it) {
    double cost = internal::FresnelSweep(data, ny, nx, static_cast<int>(p.fresnel.size()), p.fft, band,
                                         band_back ? band : nullptr, p.hop_y, p.hop_x, sweep_amplitude,
                                         sweep_weight);
    for (int i : p.focal) {
      ComplexArray<T> f = ForwardToPlane(u, i);
      cost += internal::ReplaceAmplitude(f.data(), p.amplitude[i].data(), weight(i), f.size());
      u = AdjointFromPlane(f, i);
    }
    cost /= p.norm;
    if (summary.cost_history.empty() && summary.initial_cost == 0.0) summary.initial_cost = cost;
    summary.cost_history.push_back(cost);
    ++done;
    if (options_.progress) options_.progress({stage, done, iterations, "cost " + ProgressNumber(cost)});
    const bool converged = std::abs(previous - cost) <= options_.tolerance * cost;
    if (known) internal::ReplacePupilAmplitude(data + pupil_offset, p.pupil.data() + pupil_offset, pupil_count);
    if (converged) {
      summary.termination = Concat("relative cost change below ", options_.tolerance);
      break;
    }
    previous = cost;
  }
  RetrievalResult result;
  result.phase_is_wrapped = true;
  // Phase and amplitude in one pass, without temporaries. A dark sample (v =
  // 0: all of the grid outside a known pupil, after the pupil constraint) has
  // no phase; it gets 0, without an atan2 (which would give 0 or pi by the
  // zeros' signs), the cost of the conversion otherwise.
  result.phase.resize(u.rows(), u.cols());
  result.amplitude.resize(u.rows(), u.cols());
  for (Eigen::Index k = 0; k < u.size(); ++k) {
    const std::complex<T> v = u.data()[k];
    const bool dark = v.real() == T(0) && v.imag() == T(0);
    result.phase.data()[k] = dark ? 0.0 : static_cast<double>(std::atan2(v.imag(), v.real()));
    result.amplitude.data()[k] = static_cast<double>(std::sqrt(std::norm(v)));  // not abs(): hypot is ~10x slower
  }
  summary.iterations += done;
  summary.final_cost = summary.cost_history.empty() ? 0.0 : summary.cost_history.back();
  summary.seconds += Seconds(start);
  result.summary = std::move(summary);
  return result;
}

namespace {

// The relative cost change that ends an L-BFGS stage: the requested one, but
// no finer than the arithmetic resolves. In float, the cost (a double sum of
// float misfits) changes by round-off alone at ~1e-7 of itself; asking for
// less only runs the line search into that noise.
template <typename T>
double StageTolerance(double requested) {
  return std::max(requested, 16.0 * static_cast<double>(std::numeric_limits<T>::epsilon()));
}

// The window of an L-BFGS stage's convergence rule (RetrievalOptions::stage_tolerance).
constexpr size_t kStageWindow = 5;

std::string NloptReason(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "cost reached stopval";
    case nlopt::FTOL_REACHED: return "relative cost change below tolerance";
    case nlopt::XTOL_REACHED: return "relative phase change below tolerance";
    case nlopt::MAXEVAL_REACHED: return "evaluation limit";
    case nlopt::MAXTIME_REACHED: return "time limit";
    default: return Concat("NLopt result ", static_cast<int>(r));
  }
}

// The variables of one L-BFGS stage (RunLbfgs says why each): coordinates in
// a frequency band (basis set), the pupil's lit samples (lit non-empty), or
// every sample. The map from a field to the variables is linear and the same
// for the phase and for its gradient.
class StageVariables {
 public:
  StageVariables(std::optional<internal::BandBasis> basis, std::vector<Eigen::Index> lit,
                 const Fft2<double>& fft)
      : basis_(std::move(basis)), lit_(std::move(lit)), fft_(fft), work_(fft.ny(), fft.nx()) {}

  size_t size() const {
    return basis_ ? basis_->size() : !lit_.empty() ? lit_.size() : size_t(fft_.ny()) * fft_.nx();
  }
  // x <- the variables' part of `field` (for the band: of its projection).
  void Gather(const RealArray<double>& field, double* x) {
    if (basis_) {
      basis_->Coordinates(field, fft_, &work_, x);
    } else if (!lit_.empty()) {
      for (size_t v = 0; v < lit_.size(); ++v) x[v] = field.data()[lit_[v]];
    } else {
      std::copy(field.data(), field.data() + field.size(), x);
    }
  }
  // phase <- the phase x stands for; samples that are not variables are kept.
  void Scatter(const double* x, RealArray<double>* phase) {
    if (basis_) {
      basis_->ToField(x, fft_, &work_, phase);
    } else if (!lit_.empty()) {
      for (size_t v = 0; v < lit_.size(); ++v) phase->data()[lit_[v]] = x[v];
    } else {
      std::copy(x, x + phase->size(), phase->data());
    }
  }

 private:
  std::optional<internal::BandBasis> basis_;
  std::vector<Eigen::Index> lit_;
  const Fft2<double>& fft_;
  ComplexArray<double> work_;
};

}  // namespace

template <typename T>
RetrievalResult MultiPlaneRetrieval<T>::RunLbfgs(const RealArray<double>& start) const {
  const auto clock = std::chrono::steady_clock::now();
  RetrievalSummary summary;
  summary.algorithm = "lbfgs";
  summary.misfit = options_.misfit;
  RealArray<double> phase = start;
  const int ny = grid_.ny, nx = grid_.nx;
  const Fft2<double> fft(ny, nx, options_.fft_rigor);
  const Prepared& p = *prepared_;
  std::string stalled_stages;  // stages before the last that ended at round-off
  for (size_t stage = 0; stage < options_.stages.size(); ++stage) {
    const double band = options_.stages[stage];
    // A stage below the full band fits phi = P theta, P the low-pass projection
    // onto the frequencies within `band` of Nyquist. L-BFGS on theta (gradient
    // P g) moves theta only within P's range, so it runs here on coordinates in
    // an orthonormal basis of that range (BandBasis): the same iterates, with
    // one transform each way per evaluation instead of two projections, and
    // as many variables as the band has frequencies.
    // The full band with a known pupil: the gradient is exactly zero where the
    // pupil amplitude is (the field there is 0 whatever its phase), so L-BFGS
    // never moves those samples, and only the lit ones are variables (a
    // 62-sample pupil on a 320^2 grid: 3189, not 102400).
    // The full band without a pupil: every sample.
    std::optional<internal::BandBasis> basis;
    std::vector<Eigen::Index> lit;
    if (band < 1.0) {
      basis.emplace(ny, nx, band);
    } else if (p.pupil.size() > 0) {
      for (Eigen::Index k = 0; k < p.pupil.size(); ++k) {
        if (p.pupil.data()[k] != T(0)) lit.push_back(k);
      }
    }
    StageVariables variables(std::move(basis), std::move(lit), fft);
    // Every evaluation is watched for the best point, so that a stop NLopt
    // reports as a failure (its line search finding no decrease: the cost's
    // round-off, in float, on noiseless data) keeps it; an exception of our
    // own is carried out of NLopt (which would report it as a failure) and
    // rethrown as it was.
    struct Context {
      const MultiPlaneRetrieval<T>* self;
      StageVariables* variables;
      RealArray<double>* phase;  // the current phase (samples that are not variables kept)
      RetrievalSummary* summary;
      Progress progress;  // this stage's, when options_.progress is given
      double best_cost = std::numeric_limits<double>::infinity();
      std::vector<double> best_x;
      std::exception_ptr error;
      double window_tolerance = 0.0;  // the stage's convergence rule (0: none)
      std::vector<double> best_history;  // best cost after each evaluation of this stage
      bool converged = false;
    } context{this,
              &variables,
              &phase,
              &summary,
              {Concat("retrieve: lbfgs stage ", stage + 1, "/", options_.stages.size()), 0, options_.iterations, ""},
              std::numeric_limits<double>::infinity(),
              {},
              nullptr,
              stage + 1 < options_.stages.size() ? options_.stage_tolerance : options_.final_stage_tolerance,
              {},
              false};
    auto objective = [](const std::vector<double>& x, std::vector<double>& grad, void* data) {
      auto* c = static_cast<Context*>(data);
      // NLopt's L-BFGS heeds a forced stop only between its line searches.
      if (c->converged || c->error) throw nlopt::forced_stop();
      double cost = 0.0;
      try {
        c->variables->Scatter(x.data(), c->phase);
        RealArray<double> g;
        cost = c->self->CostAndGradient(*c->phase, grad.empty() ? nullptr : &g);
        if (!grad.empty()) c->variables->Gather(g, grad.data());
        c->summary->cost_history.push_back(cost);
        if (cost < c->best_cost) {
          c->best_cost = cost;
          c->best_x = x;
        }
        if (c->self->options_.progress) {
          ++c->progress.done;
          c->progress.detail = "best cost " + ProgressNumber(c->best_cost);
          c->self->options_.progress(c->progress);
        }
        c->best_history.push_back(c->best_cost);
      } catch (...) {
        c->error = std::current_exception();
        throw nlopt::forced_stop();
      }
      // The stage has converged when its best cost fell by less than the
      // tolerance (relative) over the last kStageWindow evaluations: a coarse
      // stage only has to bring the phase near the next stage's basin, and
      // its slow tail (hundreds of evaluations) moves the final phase by
      // nothing the full band does not redo.
      const size_t n = c->best_history.size();
      if (c->window_tolerance > 0.0 && n > kStageWindow &&
          c->best_history[n - 1 - kStageWindow] - c->best_history[n - 1] <=
              c->window_tolerance * c->best_history[n - 1]) {
        c->converged = true;
        throw nlopt::forced_stop();
      }
      return cost;
    };
    std::vector<double> x(variables.size());
    variables.Gather(phase, x.data());
    nlopt::opt opt(nlopt::LD_LBFGS, static_cast<unsigned>(x.size()));
    opt.set_min_objective(objective, &context);
    opt.set_maxeval(options_.iterations);
    opt.set_ftol_rel(StageTolerance<T>(options_.tolerance));
    opt.set_vector_storage(10);
    double value = 0.0;
    // NLopt ended at round-off or at our convergence rule: its x need not be the best point.
    bool keep_best = false;
    try {
      summary.termination = NloptReason(opt.optimize(x, value));
    } catch (const nlopt::roundoff_limited&) {
      keep_best = true;
      summary.termination = "round-off limited (converged to machine precision); kept the best point";
    } catch (const nlopt::forced_stop&) {
      if (context.error) std::rethrow_exception(context.error);
      if (!context.converged) throw Error("NLopt L-BFGS stopped in the retrieval without a reason");
      keep_best = true;
      summary.termination = Concat("converged (best cost down by less than ", context.window_tolerance,
                                   " of itself over the last ", kStageWindow, " evaluations)");
    } catch (const std::runtime_error& e) {
      // NLOPT_FAILURE: no decrease found along the search direction.
      if (!std::isfinite(context.best_cost)) {
        throw Error(Concat("NLopt L-BFGS failed in the retrieval before any finite cost: ", e.what()));
      }
      keep_best = true;
      summary.termination = Concat("line search stalled at the cost's round-off (NLopt: ", e.what(),
                                   "); kept the best point");
    }
    // The phase at NLopt's point, or after a round-off or converged stop at the best point seen.
    if (keep_best && !context.best_x.empty()) x = context.best_x;
    if (keep_best && !context.converged && stage + 1 < options_.stages.size()) {
      stalled_stages += Concat(stalled_stages.empty() ? "" : ", ", stage + 1);
    }
    variables.Scatter(x.data(), &phase);
    // The evaluations made, not NLopt's calls after a stop.
    summary.iterations += static_cast<int>(context.best_history.size());
  }
  if (!stalled_stages.empty()) {
    summary.termination += Concat("; stage(s) ", stalled_stages, " of ", options_.stages.size(),
                                  " ended at the cost's round-off, their best point kept");
  }
  if (!summary.cost_history.empty()) summary.initial_cost = summary.cost_history.front();
  summary.final_cost = CostAndGradient(phase, nullptr);
  summary.seconds = Seconds(clock);
  if (options_.polish_gs_iterations > 0) {
    return RunGs(phase, options_.polish_gs_iterations, summary);
  }
  RetrievalResult result;
  result.phase = phase;
  result.phase_is_wrapped = false;
  result.amplitude = p.pupil.size() > 0 ? RealArray<double>(p.pupil.template cast<double>())
                                        : RealArray<double>::Constant(ny, nx, 1.0 / std::sqrt(double(p.n)));
  result.summary = std::move(summary);
  return result;
}

template <typename T>
RetrievalResult MultiPlaneRetrieval<T>::Run(const RealArray<double>& start_phase) const {
  const bool flat = start_phase.size() == 0;
  if (!flat && (start_phase.rows() != grid_.ny || start_phase.cols() != grid_.nx || !start_phase.allFinite())) {
    throw InvalidArgument("retrieval start phase: must be finite and on the retrieval grid");
  }
  if (options_.algorithm == "gs") {
    RetrievalSummary summary;
    summary.algorithm = "gs";
    summary.misfit = "amplitude";
    return RunGs(start_phase, options_.iterations, summary);
  }
  return RunLbfgs(flat ? RealArray<double>(RealArray<double>::Zero(grid_.ny, grid_.nx)) : start_phase);
}

template class MultiPlaneRetrieval<float>;
template class MultiPlaneRetrieval<double>;

}  // namespace nlcs
