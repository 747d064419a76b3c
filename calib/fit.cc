#include "calib/fit.h"

#include <nlopt.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <iomanip>
#include <memory>
#include <mutex>
#include <numeric>
#include <sstream>
#include <thread>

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

// Runs fn(0) .. fn(n - 1) on up to `threads` threads; each call writes only
// its own result, so the outcome does not depend on the thread count.
template <typename Fn>
void ParallelFor(int n, int threads, const Fn& fn) {
  const int workers = std::max(1, std::min(threads, n));
  if (workers == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&] {
    for (int i = next++; i < n; i = next++) {
      try {
        fn(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < workers; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

// Sums b x b blocks of a square image (b divides its side).
RealArray<double> Bin(const RealArray<double>& image, int b) {
  if (b == 1) return image;
  const Eigen::Index n = image.rows() / b;
  RealArray<double> out(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) out(i, j) = image.block(i * b, j * b, b, b).sum();
  }
  return out;
}

}  // namespace

Scene CalibrationModelScene(const Scene& nominal, const std::vector<Roi>& rois,
                            const CalibrationFitOptions& options) {
  Scene base = nominal;
  base.turbulence.enabled = false;
  base.dm.shape.clear();
  base.simulation.pupil_samples = options.model_pupil_samples > 0
                                      ? options.model_pupil_samples
                                      : std::min(nominal.simulation.pupil_samples, kCalibrationPupilSamples);
  if (options.model_oversample > 0) base.simulation.pixel_oversample = options.model_oversample;
  base.detector.rois.clear();
  for (size_t c = 0; c < rois.size(); ++c) {
    base.detector.rois.push_back({static_cast<int>(c + 1), rois[c].x, rois[c].y, rois[c].size});
  }
  return base;
}

// The simulator puts the axis floor(n m / 2) / m + shift + 1/2 pixels from an
// n-pixel ROI's edge at oversampling m (optics/grid.h: x_j = (j - N/2) dx,
// N = n m); the binned shift keeps that point where it is on the camera. The
// model centres each channel on its ROI, so only the ROI side matters.
Scene CalibrationBinnedScene(Scene s, int b) {
  if (b == 1) return s;
  const int m = s.simulation.pixel_oversample;
  auto edge_to_axis = [m](int n) { return static_cast<double>(n * m / 2) / m + 0.5; };  // minus the shift
  s.detector.pixel_pitch *= b;
  s.detector.nx /= b;
  s.detector.ny /= b;
  for (size_t c = 0; c < s.detector.rois.size(); ++c) {
    RoiOverride& r = s.detector.rois[c];
    const double full = edge_to_axis(r.size), binned = edge_to_axis(r.size / b);
    r.x /= b;
    r.y /= b;
    r.size /= b;
    for (std::vector<double>* shift : {&s.calibration.shift_x, &s.calibration.shift_y}) {
      if (c < shift->size()) (*shift)[c] = ((*shift)[c] + full) / b - binned;
    }
  }
  return s;
}

namespace {

Scene ModelBase(const Scene& nominal, const std::vector<Roi>& rois,
                const CalibrationFitOptions& options) {
  return CalibrationModelScene(nominal, rois, options);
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
    if (pokes.images.empty() || pokes.commands.rows() != static_cast<Eigen::Index>(pokes.images.size()) ||
        pokes.patterns.rows() != pokes.commands.rows()) {
      throw InvalidArgument(Concat("calibration: the poke set has ", pokes.images.size(),
                                   " images, ", pokes.commands.rows(), " commands and ",
                                   pokes.patterns.rows(),
                                   " patterns: they must match and include the flat (row 0)"));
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
    binning_ = CalibrationBinning(nominal, rois, options);

    base_ = ModelBase(nominal, rois, options);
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

    used_.push_back(0);
    for (int p : CalibrationPokes(nominal, pokes.patterns, options)) used_.push_back(p);

    // The data in model pixels; noise of a mean of N frames of b x b sums:
    // shot + read + quantisation, from the data until a model exists.
    const DetectorConfig& d = nominal.detector;
    floor_ = binning_ * binning_ * (d.read_noise * d.read_noise + d.gain * d.gain / 12.0);
    for (int p : used_) {
      std::vector<RealArray<double>> data, w;
      for (size_t c = 0; c < nc; ++c) {
        data.push_back(Bin(pokes.images[p][c], binning_));
        w.push_back(options.frames_per_poke / (data.back().max(0.0) + floor_));
      }
      data_.push_back(std::move(data));
      weights_.push_back(std::move(w));
    }
  }

  int binning() const { return binning_; }
  const RealArray<double>& Data(size_t k, size_t c) const { return data_[k][c]; }
  std::string NoiseModel() const {
    return Concat("var = (model + ", binning_ * binning_, " x (read^2 + gain^2/12)) / ",
                  options_.frames_per_poke, " e-^2 per ", binning_, "x", binning_,
                  "-pixel sum (shot, read, quantisation; mean of ", options_.frames_per_poke,
                  " frames)");
  }

  // Progress: one report per model evaluation of the current stage.
  void BeginStage(const std::string& name, long total, long long residuals) {
    stage_ = name;
    stage_done_ = 0;
    stage_total_ = total;
    stage_best_ = std::numeric_limits<double>::infinity();
    stage_residuals_ = residuals;
    Report();
  }
  void Tick(double chi2) {
    ++stage_done_;
    if (chi2 < stage_best_) stage_best_ = chi2;
    if (stage_total_ > 0 && stage_done_ > stage_total_) stage_total_ = stage_done_;
    Report();
  }
  void EndStage() {
    stage_total_ = stage_done_;
    Report();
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

  // Model images (flux 1, model pixels) of the first `num_pokes` used pokes
  // ([k][c], k over used_), for each of `sets` of values ([set][k][c]):
  // the simulators are built and the images computed on options.threads.
  std::vector<Images> Models(const std::vector<std::vector<double>>& sets, size_t num_pokes) const {
    const int n_sets = static_cast<int>(sets.size());
    std::vector<std::unique_ptr<SystemSimulator>> sims(n_sets);
    ParallelFor(n_sets, options_.threads, [&](int i) {
      sims[i] = std::make_unique<SystemSimulator>(CalibrationBinnedScene(SceneAt(sets[i]), binning_), 1);
    });
    std::vector<Images> out(n_sets, Images(num_pokes));
    const int jobs = n_sets * static_cast<int>(num_pokes);
    ParallelFor(jobs, options_.threads, [&](int job) {
      const int i = job / static_cast<int>(num_pokes);
      const size_t k = static_cast<size_t>(job % static_cast<int>(num_pokes));
      const SystemSimulator& sim = *sims[i];
      const RealArray<double> phase =
          sim.dm() ? sim.DmPhaseOf(pokes_.commands.row(used_[k]).transpose())
                   : RealArray<double>::Zero(sim.pupil_grid().ny, sim.pupil_grid().nx);
      out[i][k] = sim.ChannelElectrons(phase);
    });
    return out;
  }
  Images Model(const std::vector<double>& values, size_t num_pokes) const {
    return std::move(Models({values}, num_pokes)[0]);
  }

  // chi^2 with each channel's flux at its weighted least-squares value;
  // `per_channel` (if given) receives each channel's share.
  double Chi2(const Images& model, std::vector<double>* fluxes = nullptr,
              std::vector<double>* per_channel = nullptr) const {
    double chi2 = 0.0;
    if (fluxes) fluxes->assign(num_channels_, 0.0);
    if (per_channel) per_channel->assign(num_channels_, 0.0);
    for (size_t c = 0; c < num_channels_; ++c) {
      double md = 0.0, mm = 0.0, dd = 0.0;
      for (size_t k = 0; k < model.size(); ++k) {
        const RealArray<double>& m = model[k][c];
        const RealArray<double>& d = data_[k][c];
        const RealArray<double>& w = weights_[k][c];
        md += (w * m * d).sum();
        mm += (w * m * m).sum();
        dd += (w * d * d).sum();
      }
      const double flux = mm > 0 ? std::max(md / mm, 0.0) : 0.0;
      if (fluxes) (*fluxes)[c] = flux;
      const double share = dd - 2 * flux * md + flux * flux * mm;
      if (per_channel) (*per_channel)[c] = share;
      chi2 += share;
    }
    return chi2;
  }

  // Whitened residuals sqrt(w) (flux model - data), every used poke.
  Eigen::VectorXd Residuals(const Images& model, const std::vector<double>& fluxes) const {
    Eigen::VectorXd r(NumResiduals(model.size()));
    Eigen::Index at = 0;
    for (size_t k = 0; k < model.size(); ++k) {
      for (size_t c = 0; c < num_channels_; ++c) {
        const RealArray<double> v = weights_[k][c].sqrt() * (fluxes[c] * model[k][c] - data_[k][c]);
        r.segment(at, v.size()) = Eigen::Map<const Eigen::VectorXd>(v.data(), v.size());
        at += v.size();
      }
    }
    return r;
  }
  // Model pixels of the first `num_pokes` used pokes (all by default).
  Eigen::Index NumResiduals(size_t num_pokes = 0) const {
    Eigen::Index n = 0;
    for (size_t c = 0; c < num_channels_; ++c) n += data_[0][c].size();
    return n * static_cast<Eigen::Index>(num_pokes ? num_pokes : used_.size());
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
  std::vector<std::vector<RealArray<double>>> data_;     // [k][c], model pixels
  std::vector<std::vector<RealArray<double>>> weights_;  // [k][c]
  bool fit_focal_note_ = false;
  double floor_ = 0.0;
  int binning_ = 1;
  // The current stage, for progress reports.
  void Report() const {
    if (!options_.progress) return;
    const double dof = static_cast<double>(std::max<long long>(stage_residuals_, 1));
    options_.progress({stage_, stage_done_, stage_total_,
                       std::isfinite(stage_best_) ? Concat("best chi2/dof ", std::setprecision(4),
                                                           stage_best_ / dof)
                                                  : std::string()});
  }
  std::string stage_;
  long stage_done_ = 0, stage_total_ = 0;
  double stage_best_ = std::numeric_limits<double>::infinity();
  long long stage_residuals_ = 1;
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
  nlopt_opt opt = nullptr;  // while RunStage runs it
  // An exception from the model or the progress sink (the Python module's
  // sink throws on Ctrl-C): kept here, as it must not unwind through NLopt's
  // C code, and rethrown by RunStage once NLopt has returned.
  std::exception_ptr stop;
};

// One model evaluation at NLopt's `x` (normalised) and its report.
double StageEvaluation(Stage& st, unsigned n, const double* x) {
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
  st.problem->Tick(chi2);
  if (chi2 < st.best) {
    st.best = chi2;
    st.best_values = v;
  }
  return chi2;
}

// NLopt's objective. Once `st.stop` is set it evaluates nothing: NLopt has
// been told to stop (nlopt_force_stop) and returns after this call.
double StageObjective(unsigned n, const double* x, double*, void* data) noexcept {
  Stage& st = *static_cast<Stage*>(data);
  if (st.stop) {
    nlopt_force_stop(st.opt);
    return std::numeric_limits<double>::max();
  }
  try {
    return StageEvaluation(st, n, x);
  } catch (...) {
    st.stop = std::current_exception();
    nlopt_force_stop(st.opt);
    return std::numeric_limits<double>::max();
  }
}

// Runs NLopt's `algorithm` on the stage. An exception from an evaluation
// (Ctrl-C from Python through the progress sink, a model that throws) stops
// NLopt within that evaluation and is rethrown here.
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
  st.opt = opt;
  const nlopt_result r = nlopt_optimize(opt, x.data(), &minimum);
  nlopt_destroy(opt);
  st.opt = nullptr;
  if (st.stop) std::rethrow_exception(st.stop);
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
void SeedShifts(Problem& problem, std::vector<double>& values) {
  const std::vector<Spec>& specs = problem.specs();
  const Images flat = problem.Model(values, 1);
  const double b = problem.binning();  // centroids in model pixels, shifts in camera pixels
  for (size_t c = 0; c < problem.num_channels(); ++c) {
    const auto [mx, my] = Centroid(flat[0][c]);
    const auto [dx, dy] = Centroid(problem.Data(0, c));
    for (size_t i = 0; i < specs.size(); ++i) {
      const FitParameter& p = specs[i].p;
      if (p.name == Indexed("shift_x", c)) values[i] = std::clamp(values[i] + b * (dx - mx), p.lower, p.upper);
      if (p.name == Indexed("shift_y", c)) values[i] = std::clamp(values[i] + b * (dy - my), p.lower, p.upper);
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
  // A few parameters' steps at a time, their models in parallel.
  const size_t batch = 2;
  for (size_t a0 = 0; a0 < free.size(); a0 += batch) {
    const size_t a1 = std::min(free.size(), a0 + batch);
    std::vector<std::vector<double>> sets;
    std::vector<double> steps;
    for (size_t a = a0; a < a1; ++a) {
      const FitParameter& p = problem.specs()[free[a]].p;
      const double h = 0.005 * (p.upper - p.lower);
      std::vector<double> plus = values, minus = values;
      plus[free[a]] += h;
      minus[free[a]] -= h;
      sets.push_back(std::move(plus));
      sets.push_back(std::move(minus));
      steps.push_back(h);
    }
    const std::vector<Images> models = problem.Models(sets, all_pokes);
    for (size_t a = a0; a < a1; ++a) {
      const size_t i = 2 * (a - a0);
      jac.col(a) = (problem.Residuals(models[i], fluxes) - problem.Residuals(models[i + 1], fluxes)) /
                   (2 * steps[a - a0]);
      step_done();
      step_done();
    }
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
  Images model;                 // at the end, flux 1
};
Polished Polish(Problem& problem, const std::vector<int>& free, std::vector<double>& values) {
  const size_t all_pokes = problem.used().size();
  Polished out;
  Images best = problem.Model(values, all_pokes);
  problem.Chi2(best, &out.fluxes);
  problem.ReweightFromModel(best, out.fluxes);
  out.chi2 = problem.Chi2(best, &out.fluxes);
  problem.Tick(out.chi2);
  out.jacobian = Jacobian(problem, values, free, best, out.fluxes, [&] { problem.Tick(out.chi2); });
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
    problem.Tick(chi2);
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
  out.model = std::move(best);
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
  if (model_binning < 0) throw InvalidArgument(Concat("calibration fit.model_binning = ", model_binning, ": must be 0 (automatic) or >= 1"));
  if (threads < 1 || threads > 256) throw InvalidArgument(Concat("calibration fit.threads = ", threads, ": must be 1..256"));
  if (model_oversample < 0 || model_oversample > 8) throw InvalidArgument(Concat("calibration fit.model_oversample = ", model_oversample, ": must be 0..8"));
}

const FitParameter& CalibrationSummary::Get(const std::string& name) const {
  for (const FitParameter& p : parameters) {
    if (p.name == name) return p;
  }
  throw InvalidArgument(Concat("calibration: no parameter named ", name));
}

int CalibrationBinning(const Scene& nominal, const std::vector<Roi>& rois,
                       const CalibrationFitOptions& options) {
  int side = 0;
  for (const Roi& r : rois) side = std::gcd(side, r.size);
  if (options.model_binning > 0) {
    for (const Roi& r : rois) {
      if (r.size % options.model_binning != 0) {
        throw InvalidArgument(Concat("calibration fit.model_binning = ", options.model_binning,
                                     ": does not divide the ", r.size,
                                     "-pixel ROI side; choose a divisor of every ROI side"));
      }
    }
    return options.model_binning;
  }
  if (rois.empty() || side <= 0) return 1;
  const SensorLayout layout = DeriveLayout(ModelBase(nominal, rois, options));
  double limit = std::numeric_limits<double>::infinity();
  for (const ChannelLayout& ch : layout.channels) limit = std::min(limit, ch.detector_sampling_limit);
  int smallest = side;
  for (const Roi& r : rois) smallest = std::min(smallest, r.size);
  // The binned pixel within half the limit (the intensity's Nyquist pitch),
  // and its model sub-samples within a sixth (a third of Nyquist): the
  // model integrates each pixel by its m x m sub-samples, exact only where
  // they resolve the pattern.
  const Scene base = ModelBase(nominal, rois, options);
  const double m = base.simulation.pixel_oversample;
  int best = 1;
  for (int b = 2; b <= side; ++b) {
    if (side % b != 0 || smallest / b < 64) continue;
    const double pixel = b * nominal.detector.pixel_pitch;
    if (pixel > 0.5 * limit || pixel / m > limit / 6.0) break;
    best = b;
  }
  return best;
}

std::vector<int> CalibrationPokes(const Scene& nominal, const Eigen::MatrixXd& patterns,
                                  const CalibrationFitOptions& options) {
  const int rest = static_cast<int>(patterns.rows()) - 1;
  const int take = nominal.dm.enabled ? std::min(std::max(rest, 0), options.max_pokes) : 0;
  if (take == 0) return {};
  // Pokes that move the beam: most of the pattern's weight on actuators
  // within 0.85 of the pupil radius (a poke of an actuator beyond the pupil
  // edge shows only through its influence's tail).
  std::vector<int> candidates;
  const DeformableMirror dm(nominal.dm, Grid::Square(8, 1.0), 2.0);  // pupil radius 1
  if (patterns.cols() == dm.num_actuators()) {
    Eigen::VectorXd inner(dm.num_actuators());
    for (int a = 0; a < dm.num_actuators(); ++a) {
      const auto [x, y] = dm.actuator_positions()[a];
      inner(a) = std::hypot(x, y) <= 0.85 ? 1.0 : 0.0;
    }
    for (int p = 1; p <= rest; ++p) {
      const Eigen::VectorXd w = patterns.row(p).transpose().cwiseAbs2();
      if (w.sum() > 0 && w.dot(inner) >= 0.5 * w.sum()) candidates.push_back(p);
    }
  }
  if (static_cast<int>(candidates.size()) < take) {
    candidates.clear();
    for (int p = 1; p <= rest; ++p) candidates.push_back(p);
  }
  // Spread evenly over the candidates (push-pull sets: over the pupil).
  std::vector<int> used;
  const int n = static_cast<int>(candidates.size());
  for (int k = 0; k < take; ++k) used.push_back(candidates[static_cast<int>((k + 0.5) * n / take)]);
  return used;
}

CalibrationSummary FitCalibration(const Scene& nominal, const PokeSet& pokes,
                                  const std::vector<Roi>& rois,
                                  const CalibrationFitOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const SingleEigenThread single_thread;
  Problem problem(nominal, pokes, rois, options);
  std::vector<double> values;
  for (const Spec& s : problem.specs()) values.push_back(s.p.nominal);
  const std::vector<double> nominal_values = values;
  const size_t all_pokes = problem.used().size();

  CalibrationSummary summary;
  summary.binning = problem.binning();
  summary.noise_model = problem.NoiseModel();
  summary.pokes_used.assign(problem.used().begin() + 1, problem.used().end());
  if (options.fit_shift) SeedShifts(problem, values);  // (1)

  // (2) Global: f and the z offsets on the flat.
  Stage global{&problem, &values,
               Fitted(problem, [](const std::string& n) { return n == "focal_length" || n.rfind("z_offset", 0) == 0; }),
               1, "global", std::numeric_limits<double>::infinity(), {}, nullptr, nullptr};
  problem.BeginStage("calibrate: global", global.free.empty() ? 0 : options.global_evaluations,
                     problem.NumResiduals(1) - static_cast<long long>(global.free.size()));
  summary.global_evaluations =
      RunStage(global, NLOPT_GN_CRS2_LM, options.global_evaluations, 1e-6, options.seed, nullptr);
  problem.EndStage();
  // (3) Local: everything fitted, flat and pokes.
  const std::vector<int> free = Fitted(problem, [](const std::string&) { return true; });
  const long long dof =
      problem.NumResiduals() - static_cast<long long>(free.size() + problem.num_channels());
  Stage local{&problem, &values, free, all_pokes, "local", std::numeric_limits<double>::infinity(), {}, nullptr, nullptr};
  problem.BeginStage("calibrate: local", free.empty() ? 0 : options.local_evaluations, dof);
  summary.local_evaluations = RunStage(local, NLOPT_LN_BOBYQA, options.local_evaluations,
                                       options.local_tolerance, options.seed, &summary.termination);
  problem.EndStage();

  // (4) Gauss-Newton polish, then uncertainties: cov = (J^T J)^-1 chi^2 / dof.
  // Evaluations: the model at the optimum, 2 per free parameter, up to 3
  // steps, the nominal values at the end.
  problem.BeginStage("calibrate: uncertainties", 2 * static_cast<long>(free.size()) + 5, dof);
  const Polished polished = Polish(problem, free, values);
  // The nominal values' chi^2 with the same (final) weights, pokes and pixels.
  std::vector<double> initial_channels, final_channels, final_fluxes;
  summary.initial_chi2 = problem.Chi2(problem.Model(nominal_values, all_pokes), nullptr, &initial_channels);
  problem.Tick(summary.initial_chi2);
  problem.EndStage();
  const Images& best = polished.model;
  summary.final_chi2 = problem.Chi2(best, &final_fluxes, &final_channels);
  summary.degrees_of_freedom = dof;
  summary.initial_reduced_chi2 = summary.initial_chi2 / std::max<long long>(dof, 1);
  summary.reduced_chi2 = summary.final_chi2 / std::max<long long>(dof, 1);
  for (size_t c = 0; c < problem.num_channels(); ++c) {
    ChannelMisfit m;
    double rr = 0.0, dd = 0.0;
    for (size_t k = 0; k < all_pokes; ++k) {
      const RealArray<double>& d = problem.Data(k, c);
      rr += (final_fluxes[c] * best[k][c] - d).square().sum();
      dd += d.square().sum();
      m.pixels += d.size();
    }
    m.initial_chi2 = initial_channels[c];
    m.final_chi2 = final_channels[c];
    m.residual_rms = std::sqrt(rr / std::max<long long>(m.pixels, 1));
    m.signal_rms = std::sqrt(dd / std::max<long long>(m.pixels, 1));
    summary.channels.push_back(m);
  }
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
    << "  pokes used: flat + " << s.pokes_used.size() << "; model pixels of " << s.binning << "x"
    << s.binning << " camera pixels\n"
    << "  noise model: " << s.noise_model << "\n"
    << "  reduced chi^2 (chi^2 per degree of freedom, same weights and pixels for both): nominal "
    << std::setprecision(5) << s.initial_reduced_chi2 << " -> fitted " << s.reduced_chi2
    << "  (chi^2 " << std::setprecision(8) << s.initial_chi2 << " -> " << s.final_chi2 << ", "
    << s.degrees_of_freedom << " dof; ~1 = fitted to the noise)\n";
  o << "  per channel: chi^2/pixel nominal -> fitted, RMS residual / RMS signal (e- per model pixel)\n";
  for (size_t c = 0; c < s.channels.size(); ++c) {
    const ChannelMisfit& m = s.channels[c];
    const double n = static_cast<double>(std::max<long long>(m.pixels, 1));
    o << "    channel " << c + 1 << ": " << std::setprecision(5) << m.initial_chi2 / n << " -> "
      << m.final_chi2 / n << ", " << std::setprecision(4) << m.residual_rms << " / " << m.signal_rms
      << " (" << m.pixels << " pixels)\n";
  }
  o << std::setprecision(6)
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
