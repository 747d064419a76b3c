// Simulated back ends of the hardware interfaces, driven by the full-system
// simulator (sim/system.h), with faults injected on request.
//
// The camera images the pupil phase of the DM command the simulated DM holds
// (SystemSimulator::DmPhaseOf; turbulence is not used: calibration runs
// without it) through every channel onto the detector, and adds the scene
// detector's noise. The noise of frame f of poke p comes from generators
// seeded with (noise_seed, p, f) and each pixel's place on the sensor alone
// (Detector::ExposeWindow), so an acquisition that is retried, interrupted or
// resumed gives exactly the frames of an uninterrupted one, and a readout
// window (CameraSettings::window) exactly those pixels of the whole frame.
// Only the window's pixels are made: the optics of the channel ROIs once per
// DM command, the noise of each pixel read.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hw/acquire.h"
#include "hw/device.h"
#include "hw/sequencer.h"
#include "sim/dm.h"
#include "sim/system.h"

namespace nlcs::hw {

// One injected fault: the first `count` events of `kind` at poke `poke` fail.
//   timeout         Acquire throws DeviceFault("timeout")
//   dropped         the frame counter skips one (a frame lost on the way)
//   corrupted       the frame holds a NaN, then is all zero, then has the wrong size (cycling)
//   dm-refused      Apply throws DeviceFault("dm-refused")
//   stuck-actuator  Apply leaves the actuator that should move most at its old value
// Camera faults count Acquire calls, DM faults count Apply calls, at that poke.
struct FaultSpec {
  std::string kind;
  int poke = 0;
  int count = 1;
};
// The fault kinds above, in that order.
const std::vector<std::string>& FaultKinds();
// Parses "KIND@POKE" or "KIND@POKExCOUNT" (e.g. "timeout@5", "dropped@3x2").
// Throws InvalidArgument naming the text and the expected form.
FaultSpec ParseFaultSpec(const std::string& text);

// Decides when an injected fault fires; shared by a bench's camera and DM.
class FaultInjector {
 public:
  explicit FaultInjector(std::vector<FaultSpec> faults);
  // True if an event of `kind` at `poke` must fail (and counts it).
  bool Fire(const std::string& kind, int poke);
  // How many events of `kind` have failed at `poke` so far.
  int Fired(const std::string& kind, int poke) const;

 private:
  std::vector<FaultSpec> faults_;
  std::map<std::pair<std::string, int>, int> fired_;
};

struct SimulatedBenchOptions {
  std::uint64_t noise_seed = 1;  // the scene's simulation.noise_seed, recorded in provenance
  bool noiseless = false;        // the camera returns expected ADU (float, unrounded)
  std::vector<FaultSpec> faults;
};

class SimulatedDm : public DmDevice {
 public:
  // `sim` must have a DM and outlive this object.
  SimulatedDm(const SystemSimulator& sim, std::shared_ptr<FaultInjector> faults);
  std::string Describe() const override;
  int num_actuators() const override;
  double stroke() const override;
  std::vector<int> dead_actuators() const override;
  void SetTag(const AcquisitionTag& tag) override { tag_ = tag; }
  void Apply(const Eigen::VectorXd& command) override;
  Eigen::VectorXd ReadBack() const override { return state_; }

 private:
  const SystemSimulator& sim_;
  std::shared_ptr<FaultInjector> faults_;
  AcquisitionTag tag_;
  Eigen::VectorXd state_;
};

class SimulatedCamera : public Camera {
 public:
  // `sim` and `dm` must outlive this object; it images what `dm` reads back
  // (the simulated DM, or the simulated DM plugin). Settings start at the
  // scene's detector (whole sensor, its exposure and gain).
  SimulatedCamera(const SystemSimulator& sim, const DmDevice& dm, const SimulatedBenchOptions& options,
                  std::shared_ptr<FaultInjector> faults);
  std::string Describe() const override;
  int sensor_nx() const override;
  int sensor_ny() const override;
  double pixel_pitch() const override;
  double bias_adu() const override;
  double max_adu() const override;
  CameraSettings settings() const override { return settings_; }
  void Configure(const CameraSettings& settings) override;
  void SetTag(const AcquisitionTag& tag) override { tag_ = tag; }
  Frame Acquire(double timeout) override;
  // Makes only the regions' pixels: exactly those pixels of Acquire's whole
  // frame (the same noise streams), faults injected alike.
  std::vector<Frame> AcquireRegions(const std::vector<Roi>& regions, double timeout) override;

 private:
  // The frame at tag_ read as the windows (x, y, width, height) `windows`:
  // both Acquire and AcquireRegions. Injected corruption hits the first.
  std::vector<Frame> Read(const std::vector<Window>& windows, double timeout);
  const SystemSimulator& sim_;
  const DmDevice& dm_;
  SimulatedBenchOptions options_;
  std::shared_ptr<FaultInjector> faults_;
  CameraSettings settings_;
  std::optional<Detector> detector_;  // the scene's detector with these settings
  AcquisitionTag tag_;
  std::uint64_t sequence_ = 0;
  std::uint64_t untagged_ = 0;  // frames acquired without a tag
  // Each channel's expected electrons for the last command seen (the optics are the cost).
  Eigen::VectorXd cached_command_;
  std::vector<RealArray<double>> cached_channels_;
};

// A simulated camera and DM sharing one fault injector.
struct SimulatedBench {
  std::shared_ptr<FaultInjector> faults;
  std::unique_ptr<SimulatedDm> dm;
  std::unique_ptr<SimulatedCamera> camera;
};
// Throws InvalidArgument if the scene has no DM.
SimulatedBench MakeSimulatedBench(const SystemSimulator& sim, const SimulatedBenchOptions& options);

// What a plan needs of the DM model `dm` (kept by reference): its actuators,
// stroke, and for Zernike patterns its least-squares fit (FitWavefront, no
// stroke pinned for so small a shape) of Noll mode j normalised to the
// asked RMS of reflected wavefront, 2 cos(theta) amplitude, over its pupil.
PlanDm PlanDmOf(const DeformableMirror& dm);
// MakePlan(PlanDmOf(dm), base, options).
AcquisitionPlan MakePlan(const DeformableMirror& dm, const Eigen::VectorXd& base, const PlanOptions& options);

// The active actuators of the scene's DM model (0 without a [dm]): what a
// recording replayed with the scene must command.
int SceneDmActuators(const Scene& scene);

struct SimulatedBackEndOptions {
  bool noiseless = false;  // the camera returns expected ADU
  std::vector<FaultSpec> faults;
  bool force = false;      // build it even where the memory estimate exceeds the machine's
};
// The simulated bench of `scene` (one SystemSimulator, its camera and DM) as
// an acquisition back end (hw/acquire.h). Its DM is the scene's dm.driver:
// the in-process SimulatedDm, or the plugin dm.plugin (hw/dm_plugin.h),
// opened and checked before the simulator is built; injected DM faults
// need the in-process one (InvalidArgument). The noise seeded by the scene's
// simulation.noise_seed (recorded as a seed), plans from its DM model.
// Refuses, before building anything, a simulator whose memory estimate
// (sim/estimate.h) exceeds the machine's unless options.force. Its FFT plans
// are estimated, not measured, so that every run gives the same frames.
// Throws InvalidArgument if the scene has no DM.
std::unique_ptr<BackEnd> MakeSimulatedBackEnd(const Scene& scene, const SimulatedBackEndOptions& options);

}  // namespace nlcs::hw
