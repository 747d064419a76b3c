// The closed adaptive-optics loop (issue 7): frozen-flow turbulence, the DM,
// the four-channel sensor with detector noise, the warm-started phase
// retrieval, the phase-space control matrix and a leaky integrator with a
// frame delay.
//
// Frame k (time k / frame_rate):
//   residual phi_k = turbulence_k + DmPhaseOf(c_k)           (truth, rad, pupil grid)
//   images   = Expose(ChannelElectrons(phi_k), noise rng)    (ADU -> electrons above bias)
//   y_k      = LoopSensor::Measure(images): the pupil phase, warm-started from the
//              previous frame, minus the flat's             (rad at the imat's pupil samples;
//              the scene's retrieval, or the real-time path of retrieval/realtime.h)
//   u_{k+1}  = (1 - leak) u_k - gain C y_k                  (m of surface, C = phase control matrix)
//   c_{k+D}  = clip(base + u_{k+1}, +-stroke)                (D = delay >= 1 frames)
// with base the scene's DM command (SystemSimulator::BaseCommand). With
// D = 1 the correction computed from frame k acts on frame k + 1, the
// shortest a sampled loop allows; a pure integrator with unit plant is then
// stable for 0 < gain < 2, with D = 2 for gain < 1.
//
// Open loop: the same run with gain 0 (the DM stays at base). Every frame
// also reports the open-loop residual of that frame (turbulence + base DM,
// from the truth), so one run carries both curves.
//
// Statistics. The residual RMS is over the simulator's pupil samples inside
// its PupilMask (optics/aperture.h), piston removed; Strehl is the Marechal estimate
// exp(-sigma^2) (sigma in rad).
//
// Divergence. The loop stops (LoopResult::diverged) when the residual RMS
// exceeds divergence_factor times that frame's open-loop RMS for
// divergence_frames frames in a row, when more than saturation_fraction of
// the actuators sit at their stroke for divergence_frames frames in a row,
// when the residual is no smaller than the open loop's for stall_frames
// frames in a row (the loop no longer corrects), or when the retrieval
// returns a non-finite phase. Saturation is never
// silent: each frame counts its clipped actuators.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calib/imat.h"
#include "core/progress.h"
#include "retrieval/realtime.h"
#include "sensor/sensor.h"
#include "sim/system.h"

namespace nlcs {

struct LoopOptions {
  int num_frames = 100;       // frames to run (<= the simulator's num_frames)
  double gain = 0.5;          // integrator gain, >= 0 (0 = open loop)
  double leak = 0.0;          // fraction of the integrator forgotten per frame, [0, 1)
  int delay = 1;              // frames from a measurement to the command it makes, >= 1
  bool noiseless = false;     // detector expectation instead of noisy frames
  std::uint64_t noise_seed = 1;
  // Warm-started retrievals: L-BFGS evaluations (or GS iterations) and
  // spatial-frequency stages. Frame 0 uses the scene's retrieval (cold).
  int warm_iterations = 30;
  std::vector<double> warm_stages = {1.0};
  double divergence_factor = 3.0;    // > 1
  int divergence_frames = 3;         // >= 1
  double saturation_fraction = 0.25; // (0, 1]
  // A loop that stops correcting (residual >= its open loop for this many
  // frames in a row) is stopped too: an unstable loop whose growth the
  // sensor's range bounds ends there rather than above 3x. 0 = never.
  int stall_frames = 10;
  bool fitting_floor = true;  // compute LoopFrame::fitting_rms (one DM fit per frame)
  // Hears stage "loop: frames" after each frame (and "loop: pokes" while a
  // real-time interaction matrix is measured).
  ProgressSink progress;

  // Throws InvalidArgument naming the field: "loop.gain = -1: must be >= 0".
  void Validate() const;
};

struct LoopFrame {
  double residual_rms = 0.0;   // rad, truth, piston removed in the pupil
  double open_loop_rms = 0.0;  // rad, this frame's turbulence + base DM
  // rad, the DM's fitting floor: turbulence + the DM's least-squares fit of
  // the negative of its piston-free part (DeformableMirror::FitWavefront);
  // -1 if not computed.
  double fitting_rms = -1.0;
  double strehl = 0.0;         // exp(-residual_rms^2)
  double measured_rms = 0.0;   // rad, RMS of the measurement y_k
  int iterations = 0;          // retrieval evaluations / iterations
  double seconds = 0.0;        // retrieval wall time
  int saturated = 0;           // actuators clipped at the stroke in this frame's command
};

struct LoopResult {
  std::vector<LoopFrame> frames;  // one per frame run (fewer than asked if diverged)
  Eigen::MatrixXd commands;       // frames run x actuators: c_k (m of surface)
  bool diverged = false;
  int diverged_at = -1;           // frame at which the loop was stopped
  std::string divergence_reason;  // empty unless diverged
  double seconds = 0.0;           // wall time of the whole run
  double wavelength = 0.0;        // m, for waves and nm
  // The mean residual phase (rad, on the simulator's pupil grid, piston
  // removed in the pupil, zero outside it) over frames mean_from .. the last
  // run, mean_from = num_frames / 2 (past the loop's settling); empty if no
  // frame reached mean_from.
  RealArray<double> mean_residual;
  int mean_from = 0;
};

// The loop's wavefront sensor: channel images (electrons above bias, one
// per scene ROI) -> the deviation y (phase-space measurement minus the
// flat's) the control matrix of its interaction matrix acts on.
class LoopSensor {
 public:
  virtual ~LoopSensor() = default;
  virtual const ImatRecord& imat() const = 0;  // with a phase-space matrix
  // False (y unchanged) if the reconstruction is not finite.
  virtual bool Measure(const std::vector<RealArray<double>>& electrons, Eigen::VectorXd* y, LoopFrame* frame) = 0;
};

// The scene's retrieval (cold, frame 0; then options.warm_* warm-started
// from the previous frame's solution) against `imat` (measured on the same
// scene, kept by reference). Throws InvalidArgument for an imat without a
// phase-space matrix or on another grid.
std::unique_ptr<LoopSensor> RetrievalLoopSensor(const Scene& scene, const ImatRecord& imat, const LoopOptions& options);

// The real-time path (retrieval/realtime.h) on the scene's retrieval grid
// with its own phase-space interaction matrix, measured as
// RealtimePushPullImat does. Frame 0 runs realtime.cold_iterations from flat.
std::unique_ptr<LoopSensor> RealtimeLoopSensor(const SystemSimulator& sim, const RealtimeOptions& realtime,
                                               double poke_amplitude = 25e-9, const ImatOptions& imat = {});

// The phase-space interaction and control matrices of the real-time path
// (`retrieval`, made from `sensor`, the measurement model of sim's scene):
// noiseless push-pull pokes of `amplitude` (m of surface) about
// BaseCommand(), the flat from cold and every poke continued from the
// flat's workspace for imat.poke_iterations GS iterations (0 = the
// retrieval's cold_iterations): a converged response, which the loop's
// warm-started frames approach as they accumulate iterations; inverted under
// imat.regularization.
ImatRecord RealtimePushPullImat(const SystemSimulator& sim, const Sensor& sensor, const RealtimeRetrieval& retrieval,
                                double amplitude, const ImatOptions& imat = {});

// Runs the loop on `sim` (which needs a [dm]) with `sensor`. Throws
// InvalidArgument for invalid options, a scene without a DM, or a sensor
// whose control matrix drives another number of actuators.
LoopResult RunLoop(const SystemSimulator& sim, LoopSensor& sensor, const LoopOptions& options);
// The same with RetrievalLoopSensor(sim.scene(), imat, options).
LoopResult RunLoop(const SystemSimulator& sim, const ImatRecord& imat, const LoopOptions& options);

// The phase-space interaction and control matrices of `sim`'s own DM from
// noiseless simulated push-pull pokes of `amplitude` (m of surface) about
// BaseCommand(), as a lab would measure them with `nlcs acquire` + `nlcs
// imat` (MeasureInteractionMatrices; options.phase is forced on).
ImatRecord SimulatedPushPullImat(const SystemSimulator& sim, double amplitude = 25e-9, ImatOptions options = {});

// The RMS (rad) of `phase` over the simulator's pupil (its PupilMask), piston removed.
double PupilRms(const SystemSimulator& sim, const RealArray<double>& phase);

}  // namespace nlcs
