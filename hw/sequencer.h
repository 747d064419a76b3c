// The calibration acquisition: a plan of DM commands (a flat reference, then
// poke patterns in push-pull pairs) and the sequencer that plays it through
// a Camera and a DmDevice into a poke journal (io/pokes.h), one poke at a
// time, so that a killed or faulted run keeps every completed poke.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "core/progress.h"
#include "hw/device.h"
#include "io/pokes.h"

namespace nlcs::hw {

enum class PatternKind { kPushPull, kHadamard, kZernike };
// "pushpull", "hadamard", "zernike"; throws InvalidArgument on anything else.
PatternKind ParsePattern(const std::string& name);
const char* PatternName(PatternKind kind);

struct PlanOptions {
  PatternKind pattern = PatternKind::kPushPull;
  double amplitude = 50e-9;  // m of DM surface per unit pattern value
  // Zernike: modes Noll 2 .. num_modes + 1; 0 = min(actuators - 1, 35).
  int num_modes = 0;
  void Validate() const;  // throws InvalidArgument "plan.<field> = <value>: <rule>"
};

// What a plan needs to know of the DM. Zernike patterns need a model of it
// (its influence functions over the pupil): the simulated back end supplies
// one (hw/simulated.h PlanDmOf), a bench without a model cannot plan them.
struct PlanDm {
  int num_actuators = 0;
  double stroke = 0.0;  // m of surface, each way
  // The command (m of surface per actuator) that best makes Noll mode `noll`
  // with an RMS reflected wavefront of 2 cos(theta) `amplitude` over the
  // pupil; empty if the DM has no model.
  std::function<Eigen::VectorXd(int noll, double amplitude)> zernike_command;
};

// Row p of `commands` is poke p's absolute DM command (m of surface per
// active actuator); row 0 is the flat, `base`. Then, for each pattern vector
// v_i, two rows: base + amplitude v_i and base - amplitude v_i.
//   push-pull: v_i = the unit vector of actuator i (2 K + 1 pokes);
//   Hadamard:  v_i = row i of the Sylvester Hadamard matrix of order
//              2^ceil(log2 K), first K columns (entries +-1);
//   Zernike:   v_i = dm.zernike_command(i + 2, amplitude) / amplitude, for
//              num_modes modes (0 = min(K - 1, 35)): the surface RMS is
//              about amplitude.
// `patterns` holds v_i (signed) per row, zero for the flat. Throws
// InvalidArgument if a command leaves +-stroke (naming poke, actuator,
// value), or for Zernike patterns on a DM without a model.
struct AcquisitionPlan {
  std::string pattern;
  double amplitude = 0.0;
  Eigen::MatrixXd commands;
  Eigen::MatrixXd patterns;
};
AcquisitionPlan MakePlan(const PlanDm& dm, const Eigen::VectorXd& base, const PlanOptions& options);

struct SequencerOptions {
  int frames_per_poke = 1;        // frames averaged per poke
  double settle_time = 1e-3;      // s waited after each DM command
  double frame_timeout = 1.0;     // s to wait for a frame
  int max_attempts = 3;           // attempts per poke before giving up
  // Largest |read-back - command| accepted (m); 0 = 1e-3 of the stroke (a
  // 12-bit DAC over +-stroke resolves 5e-4 stroke: twice that).
  double readback_tolerance = 0.0;
  void Validate() const;  // throws InvalidArgument "acquire.<field> = <value>: <rule>"
};

struct AcquisitionSummary {
  int planned = 0;
  int already_done = 0;  // pokes in the journal before this call (resume)
  int completed = 0;     // pokes in the journal after it
  int faults = 0;        // faults met (each retried or fatal)
  double seconds = 0.0;
};

// Plays pokes writer.num_completed() .. end of `plan` through `dm` and
// `camera` into `writer`: per poke, apply the command, wait settle_time, check
// the read-back, acquire and check frames_per_poke frames (size, values, frame
// counter), sum them, Append. A DeviceFault at any step is recorded with
// writer.RecordFault and the poke retried from the start; after max_attempts
// failures it throws HardwareError naming the poke, the last fault and what to
// do (every completed poke stays in the file). `progress` hears stage
// "acquire: pokes" (done of planned, faults retried) after each poke.
// A journal without full frames (writer.full_frames() false) reads only the
// channel ROIs (Camera::AcquireRegions, checked by CheckRegions) and stores
// them (AppendRois): the same values as a whole frame read and cut. The
// camera must read its whole sensor (window 0 x 0): the journal's frames
// and channel ROIs are on the full detector.
AcquisitionSummary RunAcquisition(Camera& camera, DmDevice& dm, PokeWriter& writer,
                                  const AcquisitionPlan& plan, const SequencerOptions& options,
                                  const ProgressSink& progress = {});

}  // namespace nlcs::hw
