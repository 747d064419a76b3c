#include "control/loop.h"

#include <chrono>
#include <cmath>
#include <deque>

#include "calib/simulated_pokes.h"
#include "core/error.h"
#include "optics/aperture.h"
#include "optics/resample.h"
#include "sensor/sensor.h"

namespace nlcs {

void LoopOptions::Validate() const {
  if (num_frames < 1) throw InvalidArgument(Concat("loop.frames = ", num_frames, ": must be >= 1"));
  if (!std::isfinite(gain) || gain < 0.0) throw InvalidArgument(Concat("loop.gain = ", gain, ": must be >= 0"));
  if (!std::isfinite(leak) || leak < 0.0 || leak >= 1.0) {
    throw InvalidArgument(Concat("loop.leak = ", leak, ": must be in [0, 1)"));
  }
  if (delay < 1 || delay > 1000) throw InvalidArgument(Concat("loop.delay = ", delay, ": must be in 1..1000 frames"));
  if (warm_iterations < 1) {
    throw InvalidArgument(Concat("loop.warm_iterations = ", warm_iterations, ": must be >= 1"));
  }
  if (!(divergence_factor > 1.0)) {
    throw InvalidArgument(Concat("loop.divergence_factor = ", divergence_factor, ": must be > 1"));
  }
  if (divergence_frames < 1) {
    throw InvalidArgument(Concat("loop.divergence_frames = ", divergence_frames, ": must be >= 1"));
  }
  if (stall_frames < 0) throw InvalidArgument(Concat("loop.stall_frames = ", stall_frames, ": must be >= 0"));
  if (!(saturation_fraction > 0.0 && saturation_fraction <= 1.0)) {
    throw InvalidArgument(Concat("loop.saturation_fraction = ", saturation_fraction, ": must be in (0, 1]"));
  }
}

double PupilRms(const SystemSimulator& sim, const RealArray<double>& phase) {
  const RealArray<double>& a = sim.pupil_amplitude();
  NLCS_CHECK(phase.rows() == a.rows() && phase.cols() == a.cols(), "pupil phase shape");
  double n = 0.0, sum = 0.0, sum2 = 0.0;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    if (!InsidePupil(a.data()[i])) continue;
    const double v = phase.data()[i];
    n += 1.0;
    sum += v;
    sum2 += v * v;
  }
  NLCS_CHECK(n > 0.0, "empty pupil");
  const double mean = sum / n;
  return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
}

namespace {

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

ImatRecord SimulatedPushPullImat(const SystemSimulator& sim, double amplitude, ImatOptions options) {
  if (!sim.dm()) throw InvalidArgument("loop: the scene has no [dm]: a closed loop needs one");
  const PokeSet s = SimulatePokes(sim, PushPullPatterns(sim.dm()->num_actuators()), amplitude, "pushpull");
  options.phase = true;
  return MeasureInteractionMatrices(s, sim.scene(), options);
}

namespace {

class RetrievalSensor : public LoopSensor {
 public:
  RetrievalSensor(const Scene& scene, const ImatRecord& imat, const LoopOptions& options)
      : imat_(imat), sensor_(scene, Cold(scene), Warm(scene, options)) {
    if (!imat.phase) {
      throw InvalidArgument("loop: the interaction matrix has no phase-space matrix (imat --space phase)");
    }
    if (sensor_.grid().nx != imat.grid.nx || sensor_.grid().ny != imat.grid.ny) {
      throw InvalidArgument(Concat("loop: the interaction matrix's grid is ", imat.grid.nx, "x", imat.grid.ny,
                                   ", the scene's retrieval grid ", sensor_.grid().nx, "x", sensor_.grid().ny));
    }
  }
  const ImatRecord& imat() const override { return imat_; }
  bool Measure(const std::vector<RealArray<double>>& electrons, Eigen::VectorXd* y, LoopFrame* t) override {
    SensorPhase p = sensor_.Retrieve(sensor_.Stretch(electrons), start_);
    t->iterations = p.summary.iterations;
    t->seconds = p.summary.seconds;
    if (!p.finite) return false;
    start_ = std::move(p.full);
    *y = PhaseMeasurement(imat_, p.phase) - imat_.phase->reference;
    return true;
  }

 private:
  static RetrievalOptions Cold(const Scene& scene) {
    RetrievalOptions o;
    o.algorithm = scene.retrieval.algorithm;
    o.misfit = scene.retrieval.misfit;
    o.iterations = scene.retrieval.iterations;
    return o;
  }
  static RetrievalOptions Warm(const Scene& scene, const LoopOptions& options) {
    RetrievalOptions o = Cold(scene);
    o.iterations = options.warm_iterations;
    o.stages = options.warm_stages;
    return o;
  }
  const ImatRecord& imat_;
  PhaseSensor sensor_;
  RealArray<double> start_;  // the previous frame's solution (warm start)
};

ImatRecord RealtimeImatRecord(const SystemSimulator& sim, const RealtimeRetrieval& retrieval) {
  ImatRecord r;
  const Scene& scene = sim.scene();
  r.scene_name = scene.name;
  r.grid = retrieval.grid();
  r.wavelength = scene.source.wavelength;
  r.pupil_mask = RealArray<double>::Zero(r.grid.ny, r.grid.nx);
  for (int k : retrieval.pupil_samples()) r.pupil_mask.data()[k] = 1.0;
  r.num_actuators = sim.dm()->num_actuators();
  for (const ChannelLayout& ch : sim.layout().channels) {
    r.plane_names.push_back(ch.name);
    r.plane_z_eff.push_back(ch.optics.z_eff.value_or(0.0));
  }
  r.retrieval_algorithm = "realtime-gs";
  return r;
}

class RealtimeSensor : public LoopSensor {
 public:
  RealtimeSensor(const SystemSimulator& sim, const RealtimeOptions& realtime, double amplitude,
                 const ImatOptions& imat)
      : sensor_(sim.scene()),
        retrieval_(sensor_.grid(), sensor_.wavelength(), sensor_.RealtimeChannels(), sensor_.pupil(), realtime),
        imat_(RealtimePushPullImat(sim, sensor_, retrieval_, amplitude, imat)),
        input_(sensor_),
        workspace_(retrieval_.NewWorkspace()) {}
  const ImatRecord& imat() const override { return imat_; }
  bool Measure(const std::vector<RealArray<double>>& electrons, Eigen::VectorXd* y, LoopFrame* t) override {
    const auto t0 = std::chrono::steady_clock::now();
    const float* const* images = input_.Convert(electrons);
    const bool ok = images != nullptr && retrieval_.Reconstruct(*workspace_, images, phase_);
    t->seconds = Seconds(t0);
    t->iterations = RealtimeRetrieval::LastIterations(*workspace_);
    if (!ok) return false;
    *y = phase_.cast<double>() - imat_.phase->reference;
    return true;
  }

 private:
  Sensor sensor_;
  RealtimeRetrieval retrieval_;
  ImatRecord imat_;
  RealtimeInput input_;
  std::unique_ptr<RealtimeRetrieval::Workspace> workspace_;
  Eigen::VectorXf phase_;
};

}  // namespace

std::unique_ptr<LoopSensor> RetrievalLoopSensor(const Scene& scene, const ImatRecord& imat,
                                                const LoopOptions& options) {
  return std::make_unique<RetrievalSensor>(scene, imat, options);
}

std::unique_ptr<LoopSensor> RealtimeLoopSensor(const SystemSimulator& sim, const RealtimeOptions& realtime,
                                               double poke_amplitude, const ImatOptions& imat) {
  if (!sim.dm()) throw InvalidArgument("loop: the scene has no [dm]: a closed loop needs one");
  return std::make_unique<RealtimeSensor>(sim, realtime, poke_amplitude, imat);
}

ImatRecord RealtimePushPullImat(const SystemSimulator& sim, const Sensor& sensor, const RealtimeRetrieval& retrieval,
                                double amplitude, const ImatOptions& options) {
  if (!sim.dm()) throw InvalidArgument("loop: the scene has no [dm]: a closed loop needs one");
  RequirePositive(amplitude, "poke amplitude (m)");
  options.regularization.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  const int k = sim.dm()->num_actuators();
  const Eigen::VectorXd base = sim.BaseCommand();
  Eigen::MatrixXd patterns = Eigen::MatrixXd::Zero(2 * k + 1, k);
  for (int a = 0; a < k; ++a) {
    patterns(1 + 2 * a, a) = 1.0;
    patterns(2 + 2 * a, a) = -1.0;
  }
  RealtimeInput input(sensor);
  const int m = static_cast<int>(retrieval.pupil_samples().size());
  Eigen::MatrixXd measurements(patterns.rows(), m);
  std::unique_ptr<RealtimeRetrieval::Workspace> flat = retrieval.NewWorkspace();
  Eigen::VectorXf phase;
  const int poke_iterations = options.poke_iterations > 0 ? options.poke_iterations : retrieval.options().cold_iterations;
  for (Eigen::Index p = 0; p < patterns.rows(); ++p) {
    const Eigen::VectorXd command = base + amplitude * patterns.row(p).transpose();
    const float* const* images = input.Convert(sim.ChannelElectrons(sim.DmPhaseOf(command)));
    if (images == nullptr) throw Error(Concat("real-time imat: poke ", p, " gave non-finite channel images"));
    bool ok = false;
    if (p == 0) {
      ok = retrieval.Reconstruct(*flat, images, phase);  // cold
    } else {
      // From the flat's solution, poke_iterations in steps of `iterations`
      // (each step unwraps against the previous one).
      std::unique_ptr<RealtimeRetrieval::Workspace> w = retrieval.CopyWorkspace(*flat);
      int done = 0;
      do {
        ok = retrieval.Reconstruct(*w, images, phase);
        done += retrieval.options().iterations;
      } while (ok && done < poke_iterations);
    }
    if (!ok) throw Error(Concat("real-time imat: poke ", p, " gave no finite phase"));
    measurements.row(p) = phase.cast<double>().transpose();
    if (options.progress) options.progress({"loop: pokes", static_cast<long>(p) + 1, static_cast<long>(patterns.rows()), ""});
  }
  ImatRecord r = RealtimeImatRecord(sim, retrieval);
  r.pattern = "pushpull";
  r.amplitude = amplitude;
  r.num_pokes = static_cast<int>(patterns.rows());
  r.flat_iterations = retrieval.options().cold_iterations;
  r.poke_iterations = poke_iterations;
  InteractionMatrix im;
  im.space = "phase";
  im.measurement_units = "rad";
  im.matrix = DecodePatterns(measurements, patterns, amplitude, options.rank_tolerance, &im.reference,
                             &im.fit_residual_rms);
  InvertInteraction(&im, options.regularization);
  r.phase = std::move(im);
  r.seconds = Seconds(t0);
  return r;
}

LoopResult RunLoop(const SystemSimulator& sim, const ImatRecord& imat, const LoopOptions& options) {
  options.Validate();
  if (!sim.dm()) throw InvalidArgument("loop: the scene has no [dm]: a closed loop needs one");
  const std::unique_ptr<LoopSensor> sensor = RetrievalLoopSensor(sim.scene(), imat, options);
  return RunLoop(sim, *sensor, options);
}

LoopResult RunLoop(const SystemSimulator& sim, LoopSensor& sensor, const LoopOptions& options) {
  options.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  const Scene& scene = sim.scene();
  if (!sim.dm()) throw InvalidArgument("loop: the scene has no [dm]: a closed loop needs one");
  if (options.num_frames > sim.num_frames()) {
    throw InvalidArgument(Concat("loop.frames = ", options.num_frames, ": the simulator was prepared for ",
                                 sim.num_frames(), " frames"));
  }
  const InteractionMatrix& m = *sensor.imat().phase;
  const int k = sim.dm()->num_actuators();
  if (m.control.rows() != k) {
    throw InvalidArgument(Concat("loop: the control matrix drives ", m.control.rows(), " actuators, the scene's DM has ", k));
  }

  const Eigen::VectorXd base = sim.BaseCommand();
  const double stroke = scene.dm.stroke;
  const RealArray<double> base_phase = sim.DmPhaseOf(base);
  const RealArray<double> inside = PupilMask(sim.pupil_amplitude());  // PupilRms's samples
  // commands[j] is the DM command of frame (current + j); the queue holds delay entries.
  std::deque<Eigen::VectorXd> queued(static_cast<size_t>(options.delay), base);
  Eigen::VectorXd integrator = Eigen::VectorXd::Zero(k);  // u, m of surface relative to base
  std::mt19937_64 rng(options.noise_seed);
  Eigen::VectorXd y;

  LoopResult result;
  result.wavelength = scene.source.wavelength;
  result.commands.resize(options.num_frames, k);
  int over_rms = 0, over_stroke = 0, stalled = 0, averaged = 0;
  result.mean_from = options.num_frames / 2;
  for (int f = 0; f < options.num_frames; ++f) {
    // The command of this frame, clipped at the stroke and counted.
    Eigen::VectorXd command = queued.front();
    queued.pop_front();
    LoopFrame t;
    for (int a = 0; a < k; ++a) {
      if (std::abs(command(a)) >= stroke) {
        command(a) = std::copysign(stroke, command(a));
        ++t.saturated;
      }
    }
    result.commands.row(f) = command.transpose();

    const RealArray<double> turbulence = sim.PupilPhase(f) - base_phase;  // PupilPhase holds the scene DM
    const RealArray<double> residual = turbulence + sim.DmPhaseOf(command);
    t.residual_rms = PupilRms(sim, residual);
    t.open_loop_rms = PupilRms(sim, turbulence + base_phase);
    t.strehl = std::exp(-t.residual_rms * t.residual_rms);
    if (f >= result.mean_from) {
      const double piston = (residual * inside).sum() / inside.sum();
      if (result.mean_residual.size() == 0) result.mean_residual = RealArray<double>::Zero(residual.rows(), residual.cols());
      result.mean_residual += (residual - piston) * inside;
      ++averaged;
    }
    if (options.fitting_floor) {
      // Piston first: no sensor sees it, and a DM asked for it bends its edge.
      const double piston = (turbulence * inside).sum() / inside.sum();
      const DeformableMirror::Fit fit =
          sim.dm()->FitWavefront((turbulence - piston) * (-scene.source.wavelength / (2.0 * M_PI)));
      t.fitting_rms = PupilRms(sim, turbulence + sim.DmPhaseOf(fit.command));
    }

    const std::vector<RealArray<double>> expected = sim.ChannelElectrons(residual);
    const std::vector<RealArray<double>> electrons =
        options.noiseless ? expected : sim.ExposeChannels(expected, rng);
    std::string reason;
    if (!sensor.Measure(electrons, &y, &t)) {
      reason = "the reconstruction returned a non-finite phase";
    } else {
      t.measured_rms = std::sqrt(y.squaredNorm() / static_cast<double>(y.size()));
      integrator = (1.0 - options.leak) * integrator - options.gain * (m.control * y);
      queued.push_back(base + integrator);
    }
    result.frames.push_back(t);

    over_rms = t.residual_rms > options.divergence_factor * t.open_loop_rms ? over_rms + 1 : 0;
    over_stroke = t.saturated > options.saturation_fraction * k ? over_stroke + 1 : 0;
    stalled = t.residual_rms >= t.open_loop_rms && options.gain > 0.0 ? stalled + 1 : 0;
    if (reason.empty() && over_rms >= options.divergence_frames) {
      reason = Concat("residual ", t.residual_rms, " rad RMS > ", options.divergence_factor, " x the open-loop ",
                      t.open_loop_rms, " rad RMS for ", over_rms, " frames");
    }
    if (reason.empty() && over_stroke >= options.divergence_frames) {
      reason = Concat(t.saturated, " of ", k, " actuators at the stroke (", stroke * 1e6, " um) for ", over_stroke,
                      " frames");
    }
    if (reason.empty() && options.stall_frames > 0 && stalled >= options.stall_frames) {
      reason = Concat("residual ", t.residual_rms, " rad RMS >= the open-loop ", t.open_loop_rms,
                      " rad RMS for ", stalled, " frames: the loop no longer corrects");
    }
    if (options.progress) {
      options.progress({"loop: frames", f + 1, options.num_frames, "residual " + ProgressNumber(t.residual_rms) + " rad RMS"});
    }
    if (!reason.empty()) {
      result.diverged = true;
      result.diverged_at = f;
      result.divergence_reason = Concat("loop diverged at frame ", f, " (gain ", options.gain, ", delay ",
                                        options.delay, "): ", reason);
      result.commands.conservativeResize(f + 1, k);
      break;
    }
  }
  if (averaged > 0) result.mean_residual /= static_cast<double>(averaged);
  result.seconds = Seconds(t0);
  return result;
}

}  // namespace nlcs
