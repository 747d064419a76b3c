#include "calib/imat.h"

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "scene/parse.h"
#include "sim/dm.h"

namespace nlcs {
namespace {

// A set of actuator numbers as "3, 7, 12" (at most 12 listed).
std::string ListOf(const std::vector<int>& items) {
  std::string s;
  for (size_t i = 0; i < items.size() && i < 12; ++i) s += (i ? ", " : "") + std::to_string(items[i]);
  if (items.size() > 12) s += Concat(" and ", items.size() - 12, " more");
  return s;
}

// The decode matrix [1 a c_p] and its SVD; throws if it is rank deficient,
// naming the actuators the patterns leave undetermined.
Eigen::JacobiSVD<Eigen::MatrixXd> PatternSvd(const Eigen::MatrixXd& patterns, double amplitude,
                                            double rank_tolerance) {
  const Eigen::Index p = patterns.rows(), k = patterns.cols();
  if (k < 1) throw InvalidArgument("pokes: the patterns have no actuator column");
  if (!(amplitude > 0.0) || !std::isfinite(amplitude)) {
    throw InvalidArgument(Concat("pokes: amplitude = ", amplitude, " m: must be finite and > 0"));
  }
  if (!patterns.allFinite()) throw InvalidArgument("pokes: the patterns hold NaN or infinite values");
  if (p < k + 1) {
    // Not an artefact: the linear model has k + 1 unknowns per measurement sample.
    throw InvalidArgument(Concat("pokes: ", p, " pokes cannot determine ", k,
                                 " actuators and the flat (need at least ", k + 1,
                                 "): the set is incomplete; finish the acquisition (nlcs acquire "
                                 "--resume) so that every actuator is poked"));
  }
  Eigen::MatrixXd x(p, k + 1);
  x.col(0).setOnes();
  // Columns in pattern units (not metres) so the rank test does not depend on the amplitude.
  x.rightCols(k) = patterns;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(x, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  const double limit = rank_tolerance * s(0);
  std::vector<int> undetermined;
  int rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (s(i) > limit) {
      ++rank;
      continue;
    }
    // A null vector's large components are the unknowns it mixes.
    const Eigen::VectorXd v = svd.matrixV().col(i);
    for (Eigen::Index j = 1; j <= k; ++j) {
      if (std::abs(v(j)) > 0.1 * v.cwiseAbs().maxCoeff()) undetermined.push_back(static_cast<int>(j - 1));
    }
  }
  if (rank < k + 1) {
    std::sort(undetermined.begin(), undetermined.end());
    undetermined.erase(std::unique(undetermined.begin(), undetermined.end()), undetermined.end());
    throw InvalidArgument(Concat("pokes: the patterns leave actuator", undetermined.size() == 1 ? " " : "s ",
                                 ListOf(undetermined), " undetermined (rank ", rank, " of ", k + 1,
                                 " with the flat): the set is incomplete or its patterns are "
                                 "linearly dependent; finish the acquisition (nlcs acquire "
                                 "--resume) so that every actuator is poked"));
  }
  return svd;
}

// Binary dilation by `growth` samples (square neighbourhood).
RealArray<double> Grow(const RealArray<double>& mask, int growth) {
  RealArray<double> out = mask;
  const Eigen::Index ny = mask.rows(), nx = mask.cols();
  for (Eigen::Index i = 0; i < ny; ++i)
    for (Eigen::Index j = 0; j < nx; ++j) {
      if (mask(i, j) < 0.5) continue;
      for (Eigen::Index a = std::max<Eigen::Index>(0, i - growth); a <= std::min(ny - 1, i + growth); ++a)
        for (Eigen::Index b = std::max<Eigen::Index>(0, j - growth); b <= std::min(nx - 1, j + growth); ++b)
          out(a, b) = 1.0;
    }
  return out;
}

Eigen::VectorXd Gather(const RealArray<double>& image, const RealArray<double>& mask) {
  Eigen::VectorXd v(static_cast<Eigen::Index>((mask > 0.5).count()));
  Eigen::Index n = 0;
  for (Eigen::Index k = 0; k < image.size(); ++k) {
    if (mask.data()[k] > 0.5) v(n++) = image.data()[k];
  }
  return v;
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

// ------------------------------------------------------------------ options

void ControlRegularization::Validate() const {
  switch (kind) {
    case Kind::kThreshold:
      if (!(threshold > 0.0 && threshold < 1.0)) {
        throw InvalidArgument(Concat("imat.threshold = ", threshold, ": must be in (0, 1)"));
      }
      break;
    case Kind::kModes:
      if (modes < 1) throw InvalidArgument(Concat("imat.modes = ", modes, ": must be >= 1"));
      break;
    case Kind::kTikhonov:
      if (!(tikhonov > 0.0) || !std::isfinite(tikhonov)) {
        throw InvalidArgument(Concat("imat.tikhonov = ", tikhonov, ": must be finite and > 0"));
      }
      break;
  }
}

std::string ControlRegularization::Name() const {
  switch (kind) {
    case Kind::kThreshold: return "threshold";
    case Kind::kModes: return "modes";
    case Kind::kTikhonov: return "tikhonov";
  }
  return "";
}

double ControlRegularization::Value() const {
  switch (kind) {
    case Kind::kThreshold: return threshold;
    case Kind::kModes: return modes;
    case Kind::kTikhonov: return tikhonov;
  }
  return 0.0;
}

void ImatOptions::Validate() const {
  if (!phase && !intensity) throw InvalidArgument("imat: neither phase nor intensity space chosen");
  if (poke_iterations < 0) {
    throw InvalidArgument(Concat("imat.poke_iterations = ", poke_iterations, ": must be >= 0"));
  }
  if (!(support_fraction > 0.0 && support_fraction < 1.0)) {
    throw InvalidArgument(Concat("imat.support_fraction = ", support_fraction, ": must be in (0, 1)"));
  }
  if (support_growth < 0) {
    throw InvalidArgument(Concat("imat.support_growth = ", support_growth, ": must be >= 0"));
  }
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    throw InvalidArgument(Concat("imat.rank_tolerance = ", rank_tolerance, ": must be in (0, 1)"));
  }
  regularization.Validate();
  RetrievalOptions r;
  r.stages = poke_stages;
  if (!poke_algorithm.empty()) r.algorithm = poke_algorithm;
  r.Validate();
}

// ------------------------------------------------------------------ algebra

void InvertInteraction(InteractionMatrix* m, const ControlRegularization& regularization) {
  NLCS_CHECK(m != nullptr, "InvertInteraction needs a matrix");
  regularization.Validate();
  const Eigen::MatrixXd& r = m->matrix;
  if (r.size() == 0) throw InvalidArgument("interaction matrix: empty");
  if (!r.allFinite()) throw InvalidArgument("interaction matrix: holds NaN or infinite values");
  Eigen::BDCSVD<Eigen::MatrixXd> svd(r, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd s = svd.singularValues();
  if (!(s(0) > 0.0)) throw InvalidArgument("interaction matrix: all zero (no actuator moved the measurement)");
  const Eigen::Index n = s.size();
  // Numerical rank: below this a singular value is round-off of a zero.
  const double zero =
      s(0) * std::numeric_limits<double>::epsilon() * static_cast<double>(std::max(r.rows(), r.cols()));
  m->singular_values = s;
  m->modes = svd.matrixV();
  m->condition_number = s(n - 1) > zero ? s(0) / s(n - 1) : std::numeric_limits<double>::infinity();
  m->regularization = regularization.Name();
  m->regularization_value = regularization.Value();
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  switch (regularization.kind) {
    case ControlRegularization::Kind::kThreshold:
      for (Eigen::Index i = 0; i < n; ++i) {
        if (s(i) >= regularization.threshold * s(0) && s(i) > zero) g(i) = 1.0 / s(i);
      }
      break;
    case ControlRegularization::Kind::kModes:
      if (regularization.modes > n) {
        throw InvalidArgument(Concat("imat.modes = ", regularization.modes, ": the matrix has only ", n,
                                     " modes"));
      }
      for (Eigen::Index i = 0; i < regularization.modes; ++i) {
        if (!(s(i) > zero)) {
          throw InvalidArgument(Concat("imat.modes = ", regularization.modes, ": mode ", i + 1,
                                       " has singular value ", s(i), " = 0 to round-off (the matrix "
                                       "is singular, rank ", i, "); keep fewer modes"));
        }
        g(i) = 1.0 / s(i);
      }
      break;
    case ControlRegularization::Kind::kTikhonov: {
      const double alpha = regularization.tikhonov * s(0);
      g = s.array() / (s.array().square() + alpha * alpha);
      break;
    }
  }
  m->mode_gains = g;
  m->modes_kept = static_cast<int>(((g.array() * s.array()) >= 0.5).count());
  m->control = svd.matrixV() * g.asDiagonal() * svd.matrixU().transpose();
}

Eigen::MatrixXd DecodePatterns(const Eigen::MatrixXd& measurements, const Eigen::MatrixXd& patterns,
                               double amplitude, double rank_tolerance, Eigen::VectorXd* intercept,
                               double* residual_rms) {
  if (measurements.rows() != patterns.rows()) {
    throw InvalidArgument(Concat("pokes: ", measurements.rows(), " measurements but ", patterns.rows(),
                                 " pattern rows"));
  }
  if (!measurements.allFinite()) throw InvalidArgument("pokes: a measurement holds NaN or infinite values");
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd = PatternSvd(patterns, amplitude, rank_tolerance);
  // Solved in pattern units, then divided by the amplitude: R per metre.
  const Eigen::MatrixXd b = svd.solve(measurements);  // (K + 1) x M
  if (intercept) *intercept = b.row(0).transpose();
  if (residual_rms) {
    Eigen::MatrixXd x(patterns.rows(), patterns.cols() + 1);
    x.col(0).setOnes();
    x.rightCols(patterns.cols()) = patterns;
    const Eigen::MatrixXd residual = measurements - x * b;
    *residual_rms = std::sqrt(residual.squaredNorm() / static_cast<double>(residual.size()));
  }
  return b.bottomRows(patterns.cols()).transpose() / amplitude;
}

Eigen::VectorXd Reconstruct(const InteractionMatrix& m, const Eigen::VectorXd& deviation) {
  if (deviation.size() != m.control.cols()) {
    throw InvalidArgument(Concat(m.space, " measurement: ", deviation.size(), " samples, the control "
                                 "matrix takes ", m.control.cols()));
  }
  return -(m.control * deviation);
}

// ------------------------------------------------------------------ sensing

Eigen::VectorXd PhaseMeasurement(const ImatRecord& record, const RealArray<double>& phase) {
  if (phase.rows() != record.grid.ny || phase.cols() != record.grid.nx) {
    throw InvalidArgument(Concat("phase measurement: ", phase.cols(), "x", phase.rows(),
                                 " samples, the interaction matrix's grid is ", record.grid.nx, "x",
                                 record.grid.ny));
  }
  Eigen::VectorXd v = Gather(phase, record.pupil_mask);
  if (!v.allFinite()) throw InvalidArgument("phase measurement: NaN or infinite inside the pupil");
  if (v.size() > 0) v.array() -= v.mean();
  return v;
}

Eigen::VectorXd IntensityMeasurement(const ImatRecord& record, const std::vector<Plane>& planes) {
  if (planes.size() != record.plane_support.size()) {
    throw InvalidArgument(Concat("intensity measurement: ", planes.size(), " planes, the interaction "
                                 "matrix has ", record.plane_support.size()));
  }
  std::vector<Eigen::VectorXd> parts;
  Eigen::Index n = 0;
  for (size_t c = 0; c < planes.size(); ++c) {
    const RealArray<double>& a = planes[c].amplitude;
    if (a.rows() != record.grid.ny || a.cols() != record.grid.nx) {
      throw InvalidArgument(Concat("intensity measurement: plane ", planes[c].name,
                                   " is not on the interaction matrix's grid"));
    }
    parts.push_back(Gather(a.square(), record.plane_support[c]));
    n += parts.back().size();
  }
  Eigen::VectorXd v(n);
  n = 0;
  for (const Eigen::VectorXd& p : parts) {
    v.segment(n, p.size()) = p;
    n += p.size();
  }
  return v;
}

Eigen::VectorXd FlatteningCommand(const ImatRecord& record, const RealArray<double>& phase) {
  if (!record.phase) throw InvalidArgument("the interaction matrices hold no phase-space matrix");
  return Reconstruct(*record.phase, PhaseMeasurement(record, phase));
}

// ------------------------------------------------------------------ measurement

ImatRecord MeasureInteractionMatrices(const PokeSet& pokes, const Scene& scene,
                                      const ImatOptions& options) {
  const Eigen::Index p = static_cast<Eigen::Index>(pokes.images.size());
  if (pokes.commands.rows() != p || pokes.patterns.rows() != p) {
    throw InvalidArgument(Concat("pokes: ", p, " images but ", pokes.commands.rows(), " commands and ",
                                 pokes.patterns.rows(), " pattern rows"));
  }
  return MeasureInteractionMatrices(PokeSetSource(pokes), scene, options);
}

ImatRecord MeasureInteractionMatrices(const PokeSource& pokes, const Scene& scene,
                                      const ImatOptions& options) {
  const auto clock = std::chrono::steady_clock::now();
  options.Validate();
  if (!scene.dm.enabled) throw InvalidArgument("scene '" + scene.name + "' has no [dm]: pokes need one");
  const RetrievalOptions cold = SceneRetrievalOptions(scene);
  RetrievalOptions warm = cold;
  if (options.poke_iterations > 0) warm.iterations = options.poke_iterations;
  warm.stages = options.poke_stages;
  // Every poke runs its whole budget, as the reference does its stages: a
  // poke's phase then differs from the reference's by the poke alone, not by
  // where a convergence rule happened to stop.
  warm.stage_tolerance = warm.final_stage_tolerance = 0.0;
  if (!options.poke_algorithm.empty()) warm.algorithm = options.poke_algorithm;
  // GS pokes replace amplitudes: they minimise no likelihood.
  if (warm.algorithm == "gs") warm.misfit = "amplitude";
  PhaseSensor sensor(scene, cold, warm);
  const Grid& grid = sensor.grid();
  const DeformableMirror dm(scene.dm, grid, scene.relay.beam_diameter);
  const int k = dm.num_actuators();

  // Everything about the plan is checked before the first (slow) retrieval;
  // each poke's images as they are read.
  const Eigen::Index p = pokes.num_pokes();
  if (pokes.patterns().rows() != p) {
    throw InvalidArgument(Concat("pokes: ", p, " commands but ", pokes.patterns().rows(),
                                 " pattern rows"));
  }
  if (p < 2) throw InvalidArgument(Concat("pokes: ", p, " pokes: need the flat and at least one poke"));
  if (pokes.patterns().cols() != k || pokes.commands().cols() != k) {
    throw InvalidArgument(Concat("pokes: patterns for ", pokes.patterns().cols(), " actuators and commands for ",
                                 pokes.commands().cols(), ", but the scene's DM has ", k,
                                 " active actuators: use the scene the pokes were taken with"));
  }
  if (pokes.patterns().row(0).cwiseAbs().maxCoeff() != 0.0) {
    throw InvalidArgument("pokes: poke 0 must be the flat (its pattern row is not zero)");
  }
  PatternSvd(pokes.patterns(), pokes.amplitude(), options.rank_tolerance);
  const size_t num_channels = sensor.layout().channels.size();
  const auto check_images = [&](Eigen::Index q, const std::vector<RealArray<double>>& images) {
    if (images.size() != num_channels) {
      throw InvalidArgument(Concat("pokes: poke ", q, " has ", images.size(), " channel images, the scene ",
                                   num_channels, " channels"));
    }
    for (size_t c = 0; c < num_channels; ++c) {
      const int size = sensor.layout().channels[c].roi.size;
      if (images[c].rows() != size || images[c].cols() != size) {
        throw InvalidArgument(Concat("pokes: poke ", q, ", channel ", sensor.layout().channels[c].name,
                                     ": image is ", images[c].cols(), "x", images[c].rows(),
                                     " pixels, the scene's ROI ", size, "x", size));
      }
    }
  };
  // Images in memory cost nothing to look at: all checked now. A file's
  // ROI sizes are its header's (PokeReader checks each poke against them),
  // so its first poke stands for all.
  if (const auto* memory = dynamic_cast<const PokeSetSource*>(&pokes)) {
    for (Eigen::Index q = 0; q < p; ++q) check_images(q, memory->set().images[static_cast<size_t>(q)]);
  } else {
    check_images(0, pokes.Images(0));
  }

  ImatRecord r;
  r.scene_name = scene.name;
  r.scene_toml = SceneToToml(scene);
  r.pattern = pokes.pattern();
  r.amplitude = pokes.amplitude();
  r.num_pokes = static_cast<int>(p);
  r.num_actuators = k;
  r.actuator_positions = dm.actuator_positions();
  r.grid = grid;
  r.wavelength = scene.source.wavelength;
  r.pupil_mask = sensor.mask();
  for (const ChannelLayout& ch : sensor.layout().channels) {
    r.plane_names.push_back(ch.name);
    r.plane_z_eff.push_back(ch.optics.z_eff.value_or(ch.optics.fraunhofer_distance));
  }
  r.retrieval_algorithm = warm.algorithm == cold.algorithm ? cold.algorithm
                                                           : Concat(cold.algorithm, " (pokes: ", warm.algorithm, ")");

  Eigen::MatrixXd phase_rows, intensity_rows;
  RealArray<double> flat_start;
  for (Eigen::Index q = 0; q < p; ++q) {
    std::vector<Plane> planes;
    {
      // Only this poke's images are in memory, and only until they are stretched.
      const std::vector<RealArray<double>> images = pokes.Images(static_cast<int>(q));
      check_images(q, images);
      try {
        planes = sensor.Stretch(images, q == 0 ? &r.warnings : nullptr);
      } catch (const InvalidArgument& e) {
        throw InvalidArgument(Concat("pokes: poke ", q, ": ", e.what()));
      }
    }
    if (options.intensity) {
      if (q == 0) {
        for (const Plane& plane : planes) {
          const RealArray<double> intensity = plane.amplitude.square();
          const RealArray<double> lit =
              (intensity > options.support_fraction * intensity.maxCoeff()).cast<double>();
          // Trusted cells only: weight 1 (WeightFromCoverage, retrieval/stretch.h).
          r.plane_support.push_back(Grow(lit, options.support_growth) * (plane.weight == 1.0).cast<double>());
        }
      }
      const Eigen::VectorXd v = IntensityMeasurement(r, planes);
      if (q == 0) intensity_rows.resize(p, v.size());
      intensity_rows.row(q) = v.transpose();
    }
    if (options.phase) {
      RetrievalSummary summary;
      const RealArray<double> phase =
          q == 0 ? sensor.Phase(planes, {}, &summary, &flat_start) : sensor.Phase(planes, flat_start, &summary);
      const Eigen::VectorXd v = PhaseMeasurement(r, phase);
      if (q == 0) {
        phase_rows.resize(p, v.size());
        r.flat_iterations = summary.iterations;
        r.flat_cost = summary.final_cost;
      } else {
        r.poke_iterations = std::max(r.poke_iterations, summary.iterations);
        r.worst_poke_cost = std::max(r.worst_poke_cost, summary.final_cost);
      }
      phase_rows.row(q) = v.transpose();
    }
    if (options.progress) options.progress({"imat: pokes", static_cast<long>(q + 1), static_cast<long>(p), ""});
  }

  auto make = [&](const char* space, const char* units, const Eigen::MatrixXd& rows) {
    InteractionMatrix m;
    m.space = space;
    m.measurement_units = units;
    m.matrix = DecodePatterns(rows, pokes.patterns(), pokes.amplitude(), options.rank_tolerance, &m.reference,
                              &m.fit_residual_rms);
    try {
      InvertInteraction(&m, options.regularization);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument(Concat(space, " space: ", e.what()));
    }
    return m;
  };
  if (options.phase) r.phase = make("phase", "rad", phase_rows);
  if (options.intensity) r.intensity = make("intensity", "1", intensity_rows);
  r.seconds = Seconds(clock);
  return r;
}

}  // namespace nlcs
