// The hardware interfaces: a camera and a deformable mirror as the
// acquisition sequencer (hw/sequencer.h) sees them. Simulated (hw/simulated.h)
// and replay (hw/replay.h) back ends implement them; vendor drivers can plug
// in behind the same two classes later. Units are SI (s, m); frames are in
// ADU, row-major (row = y), like every nlcs array.
//
// Errors. A bad request (a command beyond the stroke, a window off the
// sensor) throws InvalidArgument. A device that fails to do what it was asked
// throws DeviceFault, a HardwareError carrying a short `kind` ("timeout",
// "dm-refused", ...) that the sequencer records and retries.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "scene/layout.h"

namespace nlcs::hw {

// A device failed to do what it was asked: no frame within the timeout, a
// command refused. `kind` is one word the poke journal records. A fault on a
// frame that did arrive (incomplete, corrupt) carries that frame's counter
// (Frame::sequence): the frame was seen and faulted once, so the next one
// following it is no jump.
class DeviceFault : public HardwareError {
 public:
  DeviceFault(std::string kind, const std::string& message,
              std::optional<std::uint64_t> frame_sequence = std::nullopt)
      : HardwareError(message), kind_(std::move(kind)), frame_sequence_(frame_sequence) {}
  const std::string& kind() const { return kind_; }
  const std::optional<std::uint64_t>& frame_sequence() const { return frame_sequence_; }

 private:
  std::string kind_;
  std::optional<std::uint64_t> frame_sequence_;
};

// Where in an acquisition the next device call belongs. Simulated and replay
// back ends derive their frame from it (the noise of frame f of poke p, or
// the stored frame of poke p); real hardware ignores it.
struct AcquisitionTag {
  int poke = -1;     // index in the plan (0 = the flat)
  int frame = -1;    // index among the frames averaged for the poke
  int attempt = 1;   // 1-based attempt at this poke
};

// A readout window on the sensor, in pixels; width = height = 0 is the whole sensor.
struct Window {
  int x = 0, y = 0;  // lower-left pixel (row y, column x)
  int width = 0, height = 0;
};

struct CameraSettings {
  Window window;
  double exposure = 1e-3;  // s
  double gain = 1.0;       // electrons per ADU
  // Throws InvalidArgument "camera.<field> = <value>: <rule>" if bad for a
  // sensor of sensor_nx x sensor_ny pixels.
  void Validate(int sensor_nx, int sensor_ny) const;
};

struct Frame {
  int width = 0, height = 0;  // pixels
  std::vector<float> adu;     // height x width, row-major
  // The camera's frame counter: consecutive frames differ by 1; a larger
  // step means frames were dropped on the way.
  std::uint64_t sequence = 0;
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual std::string Describe() const = 0;  // "simulated camera 640x160 (seed 1)"
  virtual int sensor_nx() const = 0;
  virtual int sensor_ny() const = 0;
  virtual double pixel_pitch() const = 0;    // m
  virtual double bias_adu() const = 0;       // ADU of a dark pixel
  virtual double max_adu() const = 0;        // largest value a pixel can report
  virtual CameraSettings settings() const = 0;
  // Applies window, exposure and gain; throws InvalidArgument if invalid.
  virtual void Configure(const CameraSettings& settings) = 0;
  virtual void SetTag(const AcquisitionTag& /*tag*/) {}
  // Waits up to `timeout` (s) for the next frame; throws DeviceFault
  // ("timeout") if none arrives. The frame is returned as the camera sent it:
  // the caller checks it (CheckFrame).
  virtual Frame Acquire(double timeout) = 0;
  // Reads only `regions` (squares in sensor pixels, on the current window)
  // of the next frame, as a camera with several readout regions does: one
  // Frame per region, region.size x region.size, row-major, each carrying
  // the frame's counter. The base reads the whole frame (Acquire) and cuts
  // the regions (scene/detector.h CutRoi); a whole frame that fails
  // CheckFrame (anywhere: the wrong size, a NaN off the regions) comes back
  // as it was sent, alone, for CheckRegions to refuse. Cameras that can read regions override it (hw/simulated.h).
  // Unchecked like Acquire: the caller checks what it gets (CheckRegions).
  virtual std::vector<Frame> AcquireRegions(const std::vector<Roi>& regions, double timeout);
};

class DmDevice {
 public:
  virtual ~DmDevice() = default;
  virtual std::string Describe() const = 0;
  virtual int num_actuators() const = 0;
  virtual double stroke() const = 0;  // m of surface, the limit each way
  // Actuators known not to move (held at 0): their read-back is not checked.
  virtual std::vector<int> dead_actuators() const { return {}; }
  virtual void SetTag(const AcquisitionTag& /*tag*/) {}
  // Applies `command` (m of surface per actuator). Throws InvalidArgument on a
  // wrong length, a non-finite value or one beyond +-stroke (nothing applied),
  // DeviceFault ("dm-refused") if the device rejects it.
  virtual void Apply(const Eigen::VectorXd& command) = 0;
  // The command the device reports it holds (e.g. from its strain gauges).
  virtual Eigen::VectorXd ReadBack() const = 0;
};

// Checks `command` against `dm` (length, finite, within +-stroke); throws
// InvalidArgument naming `what`, the actuator and the value.
void CheckCommand(const DmDevice& dm, const Eigen::VectorXd& command, const std::string& what);

// Checks a frame the camera returned: its size, every value finite and in
// [0, max_adu], not all zero. Throws DeviceFault("corrupted") saying which.
void CheckFrame(const Frame& frame, int expected_width, int expected_height, double max_adu);
// Checks what Camera::AcquireRegions returned for `regions` of a frame of
// frame_width x frame_height: one Frame per region (a lone frame of another
// count is checked as the whole frame), each by CheckFrame for its
// region's size. Throws DeviceFault("corrupted").
void CheckRegions(const std::vector<Frame>& frames, const std::vector<Roi>& regions, int frame_width,
                  int frame_height, double max_adu);

}  // namespace nlcs::hw
