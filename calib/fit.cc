#include "calib/fit.h"

#include <nlopt.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "core/error.h"
#include "sim/system.h"

namespace nlcs {
namespace {

using Images = std::vector<std::vector<RealArray<double>>>;  // [poke][channel]

// A quantity the fit may move: where it lives in the scene.
struct Spec {
  FitParameter p;
  std::function<void(Scene&, double)> set;
};

std::string Indexed(const char* name, size_t c) { return Concat(name, "[", c + 1, "]"); }

std::string NloptResultText(nlopt_result r) {
  switch (r) {
    case NLOPT_SUCCESS: return "success";
    case NLOPT_STOPVAL_REACHED: return "stop value reached";
    case NLOPT_FTOL_REACHED: return "relative chi^2 change below tolerance";
    case NLOPT_XTOL_REACHED: return "parameter change below tolerance";
    case NLOPT_MAXEVAL_REACHED: return "evaluation budget used up (raise it or check the bounds)";
    case NLOPT_MAXTIME_REACHED: return "time budget used up";
    case NLOPT_ROUNDOFF_LIMITED: return "stopped by round-off";
    case NLOPT_FORCED_STOP: return "stopped";
    default: return Concat("NLopt failure ", static_cast<int>(r));
  }
}

// Channels' flat-field centroids (pixels from the ROI centre).
std::pair<double, double> Centroid(const RealArray<double>& image) {
  double sum = 0.0, sx = 0.0, sy = 0.0;
  for (int i = 0; i < image.rows(); ++i) {
    for (int j = 0; j < image.cols(); ++j) {
      const double v = std::max(image(i, j), 0.0);
      sum += v;
      sx += v * (j - 0.5 * (image.cols() - 1));
      sy += v * (i - 0.5 * (image.rows() - 1));
    }
  }
  return sum > 0 ? std::pair{sx / sum, sy / sum} : std::pair{0.0, 0.0};
}

class Problem {
 public:
  Problem(const Scene& nominal, const PokeSet& pokes, const std::vector<Roi>& rois,
          const CalibrationFitOptions& options)
      : options_(options), pokes_(pokes) {
    options.Validate();
    const SensorLayout layout = DeriveLayout(nominal);
    const size_t nc = layout.channels.size();
    if (rois.size() != nc) {
      throw InvalidArgument(Concat("calibration: ", rois.size(), " ROIs for a scene of ", nc,
                                   " channels"));
    }
    if (pokes.images.empty() || pokes.commands.rows() != static_cast<Eigen::Index>(pokes.images.size())) {
      throw InvalidArgument(Concat("calibration: the poke set has ", pokes.images.size(),
                                   " images and ", pokes.commands.rows(),
                                   " commands: they must match and include the flat (row 0)"));
    }
    for (size_t p = 0; p < pokes.images.size(); ++p) {
      if (pokes.images[p].size() != nc) {
        throw InvalidArgument(Concat("calibration: poke ", p, " has ", pokes.images[p].size(),
                                     " channel images; the scene has ", nc));
      }
      for (size_t c = 0; c < nc; ++c) {
        const RealArray<double>& im = pokes.images[p][c];
        if (im.rows() != rois[c].size || im.cols() != rois[c].size) {
          throw InvalidArgument(Concat("calibration: poke ", p, " channel ", c + 1, " image is ",
                                       im.cols(), "x", im.rows(), " pixels; its ROI is ",
                                       rois[c].size, "x", rois[c].size));
        }
        if (!im.allFinite()) {
          throw InvalidArgument(Concat("calibration: poke ", p, " channel ", c + 1,
                                       " holds non-finite pixels"));
        }
      }
    }
    const bool has_dm = nominal.dm.enabled;
    if (has_dm && pokes.commands.cols() != DeformableMirror(nominal.dm, Grid::Square(8, 1.0), 4.0)
                                               .num_actuators()) {
      throw InvalidArgument(Concat("calibration: the pokes command ", pokes.commands.cols(),
                                   " actuators; the scene's DM has a different count"));
    }
    num_channels_ = nc;

    // The model scene: nominal geometry, ROIs pinned to those measured,
    // no turbulence, no requested DM shape (the pokes carry the commands).
    base_ = nominal;
    base_.turbulence.enabled = false;
    base_.dm.shape.clear();
    if (options.model_pupil_samples > 0) base_.simulation.pupil_samples = options.model_pupil_samples;
    if (options.model_oversample > 0) base_.simulation.pixel_oversample = options.model_oversample;
    base_.detector.rois.clear();
    for (size_t c = 0; c < nc; ++c) {
      base_.detector.rois.push_back({static_cast<int>(c + 1), rois[c].x, rois[c].y, rois[c].size});
    }
    CalibrationConfig& cal = base_.calibration;
    auto fill = [&](std::vector<double>& v, double neutral) {
      if (v.empty()) v.assign(nc, neutral);
    };
    fill(cal.z_offset, 0.0);
    fill(cal.shift_x, 0.0);
    fill(cal.shift_y, 0.0);
    fill(cal.rotation, 0.0);
    fill(cal.pixel_scale, 1.0);
    cal.flux.assign(nc, 1.0);  // solved in closed form

    BuildSpecs(nominal, has_dm);

    // Pokes: the flat plus up to max_pokes spread evenly over the rest.
    used_.push_back(0);
    const int rest = static_cast<int>(pokes.images.size()) - 1;
    const int take = has_dm ? std::min(rest, options.max_pokes) : 0;
    for (int k = 0; k < take; ++k) used_.push_back(1 + static_cast<int>((k + 0.5) * rest / take));

    // Noise of a mean of N frames: shot + read + quantisation, from the data.
    const DetectorConfig& d = nominal.detector;
    const double floor = d.read_noise * d.read_noise + d.gain * d.gain / 12.0;
    floor_ = floor;
    for (int p : used_) {
      std::vector<RealArray<double>> w;
      for (size_t c = 0; c < nc; ++c) {
        w.push_back(options.frames_per_poke / (pokes.images[p][c].max(0.0) + floor));
      }
      weights_.push_back(std::move(w));
    }
  }

  // Weights from the model instead of the data: data-based weights favour
  // pixels that fluctuated low and bias the fluxes (and, through them, the
  // geometry) by about one count per pixel.
  void ReweightFromModel(const Images& model, const std::vector<double>& fluxes) {
    for (size_t k = 0; k < model.size(); ++k) {
      for (size_t c = 0; c < num_channels_; ++c) {
        weights_[k][c] = options_.frames_per_poke / ((fluxes[c] * model[k][c]).max(0.0) + floor_);
      }
    }
  }

  std::vector<Spec>& specs() { return specs_; }
  const std::vector<int>& used() const { return used_; }
  size_t num_channels() const { return num_channels_; }
  int evaluations = 0;

  Scene SceneAt(const std::vector<double>& values) const {
    Scene s = base_;
    for (size_t i = 0; i < specs_.size(); ++i) specs_[i].set(s, values[i]);
    return s;
  }

  // Whether the model accepts `values`: every channel's plane where the
  // layout takes it (a Fresnel plane off the focus, B != 0), the one thing
  // the focal length and z offsets can break. The other quantities are
  // feasible anywhere in their bounds (Validate keeps scales and the DM
  // magnification > 0).
  bool Accepts(const std::vector<double>& values) const {
    const std::vector<ChannelPlane> planes = ChannelPlanes(SceneAt(values));
    return std::all_of(planes.begin(), planes.end(), ChannelPlaneAccepted);
  }

  // Model images (flux 1) of the used pokes ([k][c], k over used_) with only
  // the first `num_pokes` used pokes.
  Images Model(const std::vector<double>& values, size_t num_pokes) const {
    const SystemSimulator sim(SceneAt(values), 1);
    std::vector<RealArray<double>> phases;
    for (size_t k = 0; k < num_pokes; ++k) {
      phases.push_back(sim.dm() ? sim.DmPhaseOf(pokes_.commands.row(used_[k]).transpose())
                                : RealArray<double>::Zero(sim.pupil_grid().ny, sim.pupil_grid().nx));
    }
    Images out;
    for (const RealArray<double>& phase : phases) out.push_back(sim.ChannelElectrons(phase));
    return out;
  }

  // chi^2 with each channel's flux at its weighted least-squares value.
  double Chi2(const Images& model, std::vector<double>* fluxes = nullptr) const {
    double chi2 = 0.0;
    if (fluxes) fluxes->assign(num_channels_, 0.0);
    for (size_t c = 0; c < num_channels_; ++c) {
      double md = 0.0, mm = 0.0, dd = 0.0;
      for (size_t k = 0; k < model.size(); ++k) {
        const RealArray<double>& m = model[k][c];
        const RealArray<double>& d = pokes_.images[used_[k]][c];
        const RealArray<double>& w = weights_[k][c];
        md += (w * m * d).sum();
        mm += (w * m * m).sum();
        dd += (w * d * d).sum();
      }
      const double flux = mm > 0 ? std::max(md / mm, 0.0) : 0.0;
      if (fluxes) (*fluxes)[c] = flux;
      chi2 += dd - 2 * flux * md + flux * flux * mm;
    }
    return chi2;
  }

  // Whitened residuals sqrt(w) (flux model - data), every used poke.
  Eigen::VectorXd Residuals(const Images& model, const std::vector<double>& fluxes) const {
    Eigen::VectorXd r(NumResiduals());
    Eigen::Index at = 0;
    for (size_t k = 0; k < model.size(); ++k) {
      for (size_t c = 0; c < num_channels_; ++c) {
        const RealArray<double> v = weights_[k][c].sqrt() *
                                    (fluxes[c] * model[k][c] - pokes_.images[used_[k]][c]);
        r.segment(at, v.size()) = Eigen::Map<const Eigen::VectorXd>(v.data(), v.size());
        at += v.size();
      }
    }
    return r;
  }
  Eigen::Index NumResiduals() const {
    Eigen::Index n = 0;
    for (size_t c = 0; c < num_channels_; ++c) n += pokes_.images[0][c].size();
    return n * static_cast<Eigen::Index>(used_.size());
  }

 private:
  void BuildSpecs(const Scene& nominal, bool has_dm) {
    const CalibrationFitOptions& o = options_;
    const CalibrationConfig& cal = base_.calibration;
    auto add = [&](std::string name, std::string unit, double nominal_value, double lower,
                   double upper, bool fitted, std::function<void(Scene&, double)> set) {
      FitParameter p;
      p.name = std::move(name);
      p.unit = std::move(unit);
      p.nominal = p.value = nominal_value;
      p.lower = lower;
      p.upper = upper;
      p.fitted = fitted;
      specs_.push_back({p, std::move(set)});
    };
    if (nominal.lens.focal_length) {
      const double f = *nominal.lens.focal_length;
      const double r = o.focal_range * std::abs(f);
      add("focal_length", "m", f, f - r, f + r, o.fit_focal_length,
          [](Scene& s, double v) { s.lens.focal_length = v; });
    } else if (o.fit_focal_length) {
      // A general relay has no single focal length to fit; z offsets still apply.
      fit_focal_note_ = true;
    }
    for (size_t c = 0; c < num_channels_; ++c) {
      const double z = cal.z_offset[c];
      add(Indexed("z_offset", c), "m", z, z - o.z_range, z + o.z_range, true,
          [c](Scene& s, double v) { s.calibration.z_offset[c] = v; });
    }
    for (size_t c = 0; c < num_channels_; ++c) {
      const double x = cal.shift_x[c], y = cal.shift_y[c];
      add(Indexed("shift_x", c), "px", x, x - o.shift_range, x + o.shift_range, o.fit_shift,
          [c](Scene& s, double v) { s.calibration.shift_x[c] = v; });
      add(Indexed("shift_y", c), "px", y, y - o.shift_range, y + o.shift_range, o.fit_shift,
          [c](Scene& s, double v) { s.calibration.shift_y[c] = v; });
    }
    for (size_t c = 0; c < num_channels_; ++c) {
      const double r = cal.rotation[c];
      // Channel 1 is the rotation reference (see fit.h); without a DM no
      // rotation is visible through a round pupil at all.
      add(Indexed("rotation", c), "rad", r, r - o.rotation_range, r + o.rotation_range,
          o.fit_rotation && has_dm && c > 0,
          [c](Scene& s, double v) { s.calibration.rotation[c] = v; });
    }
    for (size_t c = 0; c < num_channels_; ++c) {
      const double k = cal.pixel_scale[c];
      add(Indexed("pixel_scale", c), "", k, k * (1 - o.pixel_scale_range),
          k * (1 + o.pixel_scale_range), o.fit_pixel_scale,
          [c](Scene& s, double v) { s.calibration.pixel_scale[c] = v; });
    }
    if (has_dm) {
      const DmRegistration& g = nominal.dm.registration;
      const bool fit = o.fit_registration && pokes_.images.size() > 1;
      add("dm.shift_x", "pitch", g.shift_x, g.shift_x - o.dm_shift_range,
          g.shift_x + o.dm_shift_range, fit, [](Scene& s, double v) { s.dm.registration.shift_x = v; });
      add("dm.shift_y", "pitch", g.shift_y, g.shift_y - o.dm_shift_range,
          g.shift_y + o.dm_shift_range, fit, [](Scene& s, double v) { s.dm.registration.shift_y = v; });
      add("dm.rotation", "rad", g.rotation, g.rotation - o.dm_rotation_range,
          g.rotation + o.dm_rotation_range, fit,
          [](Scene& s, double v) { s.dm.registration.rotation = v; });
      add("dm.magnification", "", g.magnification,
          g.magnification * (1 - o.dm_magnification_range),
          g.magnification * (1 + o.dm_magnification_range), fit,
          [](Scene& s, double v) { s.dm.registration.magnification = v; });
    }
  }

  CalibrationFitOptions options_;
  const PokeSet& pokes_;
  Scene base_;
  size_t num_channels_ = 0;
  std::vector<Spec> specs_;
  std::vector<int> used_;
  std::vector<std::vector<RealArray<double>>> weights_;  // [k][c]
  bool fit_focal_note_ = false;
  double floor_ = 0.0;
};

// NLopt on a subset of parameters, normalised to [-1, 1] between their bounds.
struct Stage {
  Problem* problem;
  std::vector<double>* values;
  std::vector<int> free;  // indices into specs
  size_t num_pokes;
  std::string name;
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> best_values;
};

double StageObjective(unsigned n, const double* x, double*, void* data) {
  Stage& st = *static_cast<Stage*>(data);
  std::vector<double> v = *st.values;
  auto& specs = st.problem->specs();
  for (unsigned i = 0; i < n; ++i) {
    const FitParameter& p = specs[st.free[i]].p;
    v[st.free[i]] = 0.5 * (p.lower + p.upper) + 0.5 * (p.upper - p.lower) * x[i];
  }
  // A parameter set the optics rejects (a plane pushed onto the focus) is worse than any other.
  double chi2 = st.problem->Accepts(v) ? st.problem->Chi2(st.problem->Model(v, st.num_pokes))
                                       : std::numeric_limits<double>::max();
  if (!std::isfinite(chi2)) chi2 = std::numeric_limits<double>::max();
  ++st.problem->evaluations;
  if (chi2 < st.best) {
    st.best = chi2;
    st.best_values = v;
  }
  return chi2;
}

int RunStage(Stage& st, nlopt_algorithm algorithm, int max_evaluations, double tolerance,
             std::uint64_t seed, std::string* termination) {
  const unsigned n = static_cast<unsigned>(st.free.size());
  if (n == 0 || max_evaluations <= 0) return 0;
  auto& specs = st.problem->specs();
  std::vector<double> x(n), lo(n, -1.0), hi(n, 1.0);
  for (unsigned i = 0; i < n; ++i) {
    const FitParameter& p = specs[st.free[i]].p;
    x[i] = std::clamp((2 * (*st.values)[st.free[i]] - p.lower - p.upper) / (p.upper - p.lower),
                      -1.0, 1.0);
  }
  nlopt_opt opt = nlopt_create(algorithm, n);
  nlopt_set_lower_bounds(opt, lo.data());
  nlopt_set_upper_bounds(opt, hi.data());
  nlopt_set_min_objective(opt, StageObjective, &st);
  nlopt_set_maxeval(opt, max_evaluations);
  nlopt_set_ftol_rel(opt, tolerance);
  std::vector<double> step(n, algorithm == NLOPT_GN_CRS2_LM ? 0.5 : 0.02);
  nlopt_set_initial_step(opt, step.data());
  if (algorithm == NLOPT_GN_CRS2_LM) {
    nlopt_srand(static_cast<unsigned long>(seed));
    nlopt_set_population(opt, 10 * (n + 1));
  }
  const int before = st.problem->evaluations;
  double minimum = 0.0;
  const nlopt_result r = nlopt_optimize(opt, x.data(), &minimum);
  nlopt_destroy(opt);
  if (termination) *termination = NloptResultText(r);
  if (!st.best_values.empty()) *st.values = st.best_values;
  return st.problem->evaluations - before;
}

// The indices of the fitted parameters that `pick` (given a name) selects.
template <typename Pick>
std::vector<int> Fitted(Problem& problem, const Pick& pick) {
  std::vector<int> free;
  const std::vector<Spec>& specs = problem.specs();
  for (size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].p.fitted && pick(specs[i].p.name)) free.push_back(static_cast<int>(i));
  }
  return free;
}

// (1) Each channel's centre shift moved by its flat-field centroid against the model's.
void SeedShifts(Problem& problem, const PokeSet& pokes, std::vector<double>& values) {
  const std::vector<Spec>& specs = problem.specs();
  const Images flat = problem.Model(values, 1);
  for (size_t c = 0; c < problem.num_channels(); ++c) {
    const auto [mx, my] = Centroid(flat[0][c]);
    const auto [dx, dy] = Centroid(pokes.images[0][c]);
    for (size_t i = 0; i < specs.size(); ++i) {
      const FitParameter& p = specs[i].p;
      if (p.name == Indexed("shift_x", c)) values[i] = std::clamp(values[i] + dx - mx, p.lower, p.upper);
      if (p.name == Indexed("shift_y", c)) values[i] = std::clamp(values[i] + dy - my, p.lower, p.upper);
    }
  }
}

// Pseudo-inverse of J^T J, column-scaled: a degenerate direction shows as a
// huge sigma, not a crash.
Eigen::MatrixXd PseudoInverse(const Eigen::MatrixXd& normal) {
  const Eigen::VectorXd scale = normal.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(scale.asDiagonal() * normal * scale.asDiagonal());
  const Eigen::VectorXd ev = eig.eigenvalues();
  Eigen::VectorXd inv(ev.size());
  for (Eigen::Index i = 0; i < ev.size(); ++i) inv(i) = ev(i) > 1e-14 * ev.maxCoeff() ? 1.0 / ev(i) : 1e28;
  return Eigen::MatrixXd(scale.asDiagonal() * eig.eigenvectors() * inv.asDiagonal() *
                         eig.eigenvectors().transpose() * scale.asDiagonal());
}

// The Jacobian of the whitened residuals at `values` (whose model is `best`)
// over the `free` parameters by central differences (step 0.5 % of each
// range: large against the model's float round-off, small against the
// curvature), then the fluxes as linear columns. `step_done` is called after
// each parameter's column.
Eigen::MatrixXd Jacobian(Problem& problem, const std::vector<double>& values, const std::vector<int>& free,
                         const Images& best, const std::vector<double>& fluxes,
                         const std::function<void()>& step_done) {
  const size_t nc = problem.num_channels(), all_pokes = problem.used().size();
  Eigen::MatrixXd jac(problem.NumResiduals(), free.size() + nc);
  for (size_t a = 0; a < free.size(); ++a) {
    const FitParameter& p = problem.specs()[free[a]].p;
    const double h = 0.005 * (p.upper - p.lower);
    std::vector<double> plus = values, minus = values;
    plus[free[a]] += h;
    minus[free[a]] -= h;
    jac.col(a) = (problem.Residuals(problem.Model(plus, all_pokes), fluxes) -
                  problem.Residuals(problem.Model(minus, all_pokes), fluxes)) / (2 * h);
    step_done();
  }
  const std::vector<double> zero(nc, 0.0);
  const Eigen::VectorXd data_only = problem.Residuals(best, zero);
  for (size_t c = 0; c < nc; ++c) {
    std::vector<double> unit(nc, 0.0);
    unit[c] = 1.0;
    jac.col(free.size() + c) = problem.Residuals(best, unit) - data_only;  // sqrt(w) M_c
  }
  return jac;
}

// (4) The Gauss-Newton polish from `values` (moved to its end): weights from
// the model, then up to three steps on one Jacobian, kept while chi^2 falls.
// BOBYQA stops on a relative chi^2 change; along the narrow f-z valley a
// Gauss-Newton step finishes the job exactly.
struct Polished {
  Eigen::MatrixXd jacobian;     // at the start: the covariance's
  std::vector<double> fluxes;   // at the end
  double chi2 = 0.0;
};
Polished Polish(Problem& problem, const std::vector<int>& free, std::vector<double>& values,
                const std::function<void()>& jacobian_step_done) {
  const size_t all_pokes = problem.used().size();
  Polished out;
  Images best = problem.Model(values, all_pokes);
  problem.Chi2(best, &out.fluxes);
  problem.ReweightFromModel(best, out.fluxes);
  out.chi2 = problem.Chi2(best, &out.fluxes);
  out.jacobian = Jacobian(problem, values, free, best, out.fluxes, jacobian_step_done);
  const Eigen::MatrixXd& jac = out.jacobian;
  for (int iteration = 0; iteration < 3 && !free.empty(); ++iteration) {
    const Eigen::VectorXd r = problem.Residuals(best, out.fluxes);
    const Eigen::VectorXd step = -PseudoInverse(jac.transpose() * jac) * (jac.transpose() * r);
    std::vector<double> trial = values;
    for (size_t a = 0; a < free.size(); ++a) {
      const FitParameter& p = problem.specs()[free[a]].p;
      trial[free[a]] = std::clamp(values[free[a]] + step(a), p.lower, p.upper);
    }
    if (!problem.Accepts(trial)) break;
    std::vector<double> trial_fluxes;
    Images trial_model = problem.Model(trial, all_pokes);
    const double chi2 = problem.Chi2(trial_model, &trial_fluxes);
    if (!(chi2 < out.chi2)) break;
    const bool converged = out.chi2 - chi2 < 1e-3;  // chi^2 units: far below 1
    values = trial;
    out.fluxes = trial_fluxes;
    best = std::move(trial_model);
    out.chi2 = chi2;
    // The Jacobian is kept (a frozen-Jacobian Gauss-Newton): these steps are
    // tiny against the scale on which J changes, and each J costs 2n models.
    if (converged) break;
  }
  return out;
}

// Every parameter's value and 1-sigma (from `cov`, over the free ones and
// then the fluxes), the fluxes last.
std::vector<FitParameter> Parameters(Problem& problem, const std::vector<double>& values,
                                     const std::vector<int>& free, const std::vector<double>& fluxes,
                                     const Eigen::MatrixXd& cov) {
  std::vector<FitParameter> out;
  const std::vector<Spec>& specs = problem.specs();
  for (size_t i = 0; i < specs.size(); ++i) {
    FitParameter p = specs[i].p;
    p.value = values[i];
    const auto it = std::find(free.begin(), free.end(), static_cast<int>(i));
    if (it != free.end()) {
      const Eigen::Index a = it - free.begin();
      p.sigma = std::sqrt(std::max(cov(a, a), 0.0));
      const double margin = 1e-3 * (p.upper - p.lower);
      p.at_bound = p.value <= p.lower + margin || p.value >= p.upper - margin;
    }
    out.push_back(p);
  }
  for (size_t c = 0; c < fluxes.size(); ++c) {
    FitParameter p;
    p.name = Indexed("flux", c);
    p.nominal = 1.0;
    p.value = fluxes[c];
    p.lower = 0.0;
    p.upper = std::numeric_limits<double>::infinity();
    p.fitted = true;
    const Eigen::Index a = static_cast<Eigen::Index>(free.size() + c);
    p.sigma = std::sqrt(std::max(cov(a, a), 0.0));
    out.push_back(p);
  }
  return out;
}

// The calibrated scene: the nominal one with the fitted values and the
// measured ROIs (the shifts are relative to them).
Scene CalibratedScene(const Scene& nominal, const Scene& fitted, const std::vector<double>& fluxes) {
  Scene s = nominal;
  s.lens.focal_length = fitted.lens.focal_length;
  s.calibration = fitted.calibration;
  s.calibration.flux = fluxes;
  s.dm.registration = fitted.dm.registration;
  s.detector.rois = fitted.detector.rois;
  return s;
}

// The model's products are small (ROI x pupil): Eigen's threads only add
// contention (3x slower on a loaded 2-core machine), so the fit runs on one.
struct SingleEigenThread {
  int saved = Eigen::nbThreads();
  SingleEigenThread() { Eigen::setNbThreads(1); }
  ~SingleEigenThread() { Eigen::setNbThreads(saved); }
};

}  // namespace

void CalibrationFitOptions::Validate() const {
  auto positive = [](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw InvalidArgument(Concat("calibration fit.", name, " = ", v, ": must be > 0"));
    }
  };
  positive(z_range, "z_range");
  positive(focal_range, "focal_range");
  positive(shift_range, "shift_range");
  positive(rotation_range, "rotation_range");
  positive(pixel_scale_range, "pixel_scale_range");
  positive(dm_shift_range, "dm_shift_range");
  positive(dm_rotation_range, "dm_rotation_range");
  positive(dm_magnification_range, "dm_magnification_range");
  // Below 0.5, f, the pixel scales and the DM magnification keep their sign
  // across the search range and the Jacobian's steps beyond it.
  if (focal_range >= 0.5) throw InvalidArgument(Concat("calibration fit.focal_range = ", focal_range, ": must be < 0.5"));
  if (pixel_scale_range >= 0.5) throw InvalidArgument(Concat("calibration fit.pixel_scale_range = ", pixel_scale_range, ": must be < 0.5"));
  if (dm_magnification_range >= 0.5) throw InvalidArgument(Concat("calibration fit.dm_magnification_range = ", dm_magnification_range, ": must be < 0.5"));
  if (max_pokes < 0) throw InvalidArgument(Concat("calibration fit.max_pokes = ", max_pokes, ": must be >= 0"));
  if (global_evaluations < 0) throw InvalidArgument(Concat("calibration fit.global_evaluations = ", global_evaluations, ": must be >= 0"));
  if (local_evaluations < 1) throw InvalidArgument(Concat("calibration fit.local_evaluations = ", local_evaluations, ": must be >= 1"));
  if (frames_per_poke < 1) throw InvalidArgument(Concat("calibration fit.frames_per_poke = ", frames_per_poke, ": must be >= 1"));
  if (model_pupil_samples != 0 && model_pupil_samples < 32) throw InvalidArgument(Concat("calibration fit.model_pupil_samples = ", model_pupil_samples, ": must be 0 or >= 32"));
  if (model_oversample < 0 || model_oversample > 8) throw InvalidArgument(Concat("calibration fit.model_oversample = ", model_oversample, ": must be 0..8"));
}

const FitParameter& CalibrationSummary::Get(const std::string& name) const {
  for (const FitParameter& p : parameters) {
    if (p.name == name) return p;
  }
  throw InvalidArgument(Concat("calibration: no parameter named ", name));
}

CalibrationSummary FitCalibration(const Scene& nominal, const PokeSet& pokes,
                                  const std::vector<Roi>& rois,
                                  const CalibrationFitOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const SingleEigenThread single_thread;
  Problem problem(nominal, pokes, rois, options);
  std::vector<double> values;
  for (const Spec& s : problem.specs()) values.push_back(s.p.nominal);
  const size_t all_pokes = problem.used().size();
  auto report = [&](const std::string& stage) {
    if (options.progress) options.progress(stage, problem.evaluations, 0.0);
  };

  CalibrationSummary summary;
  summary.pokes_used.assign(problem.used().begin() + 1, problem.used().end());
  summary.initial_chi2 = problem.Chi2(problem.Model(values, all_pokes));
  if (options.fit_shift) SeedShifts(problem, pokes, values);  // (1)

  // (2) Global: f and the z offsets on the flat.
  Stage global{&problem, &values,
               Fitted(problem, [](const std::string& n) { return n == "focal_length" || n.rfind("z_offset", 0) == 0; }),
               1, "global", std::numeric_limits<double>::infinity(), {}};
  report("global");
  summary.global_evaluations =
      RunStage(global, NLOPT_GN_CRS2_LM, options.global_evaluations, 1e-6, options.seed, nullptr);
  // (3) Local: everything fitted, flat and pokes.
  const std::vector<int> free = Fitted(problem, [](const std::string&) { return true; });
  Stage local{&problem, &values, free, all_pokes, "local", std::numeric_limits<double>::infinity(), {}};
  report("local");
  summary.local_evaluations = RunStage(local, NLOPT_LN_BOBYQA, options.local_evaluations,
                                       options.local_tolerance, options.seed, &summary.termination);

  // (4) Gauss-Newton polish, then uncertainties: cov = (J^T J)^-1 chi^2 / dof.
  const Polished polished = Polish(problem, free, values, [&] { report("jacobian"); });
  summary.final_chi2 = polished.chi2;
  summary.degrees_of_freedom =
      problem.NumResiduals() - static_cast<long long>(free.size() + problem.num_channels());
  summary.reduced_chi2 = summary.final_chi2 / std::max<long long>(summary.degrees_of_freedom, 1);
  const Eigen::MatrixXd& jac = polished.jacobian;
  const Eigen::MatrixXd cov = PseudoInverse(jac.transpose() * jac) * std::max(summary.reduced_chi2, 1e-300);
  summary.parameters = Parameters(problem, values, free, polished.fluxes, cov);
  summary.calibrated = CalibratedScene(nominal, problem.SceneAt(values), polished.fluxes);
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

std::string CalibrationReport(const CalibrationSummary& s) {
  std::ostringstream o;
  o << "nlcs calibration fit\n"
    << "  pokes used: flat + " << s.pokes_used.size() << "\n"
    << "  chi^2: nominal " << s.initial_chi2 << " -> fitted " << s.final_chi2 << " ("
    << s.degrees_of_freedom << " dof, reduced " << s.reduced_chi2 << ")\n"
    << "  evaluations: global " << s.global_evaluations << ", local " << s.local_evaluations
    << " (" << s.termination << "), " << std::fixed << std::setprecision(1) << s.seconds
    << " s\n\n";
  o << std::left << std::setw(18) << "parameter" << std::right << std::setw(16) << "nominal"
    << std::setw(16) << "fitted" << std::setw(14) << "1-sigma" << std::setw(16) << "lower"
    << std::setw(16) << "upper" << "  unit\n";
  o << std::defaultfloat << std::setprecision(8);
  for (const FitParameter& p : s.parameters) {
    o << std::left << std::setw(18) << p.name << std::right << std::setw(16) << p.nominal
      << std::setw(16) << p.value << std::setw(14)
      << (p.fitted ? Concat(std::setprecision(3), p.sigma) : std::string("held")) << std::setw(16)
      << p.lower << std::setw(16) << p.upper << "  " << p.unit << (p.at_bound ? "  AT BOUND" : "")
      << "\n";
  }
  for (const FitParameter& p : s.parameters) {
    if (p.at_bound) {
      o << "warning: " << p.name << " ended at a bound of its search range: widen the range or "
           "check the scene\n";
    }
  }
  return o.str();
}

}  // namespace nlcs
