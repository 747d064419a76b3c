#include "hw/device.h"

#include <cmath>

#include "scene/detector.h"

namespace nlcs::hw {

void CameraSettings::Validate(int sensor_nx, int sensor_ny) const {
  const Window& w = window;
  if (w.width < 0 || w.height < 0 || (w.width == 0) != (w.height == 0)) {
    throw InvalidArgument(Concat("camera.window = ", w.width, "x", w.height,
                                 ": both sides must be > 0, or both 0 for the whole sensor"));
  }
  if (w.x < 0 || w.y < 0 || w.x + w.width > sensor_nx || w.y + w.height > sensor_ny) {
    throw InvalidArgument(Concat("camera.window = (", w.x, ", ", w.y, ", ", w.width, "x", w.height,
                                 "): must lie on the ", sensor_nx, "x", sensor_ny, " sensor"));
  }
  if (!(exposure > 0.0) || !std::isfinite(exposure)) {
    throw InvalidArgument(Concat("camera.exposure = ", exposure, " s: must be finite and > 0"));
  }
  if (!(gain > 0.0) || !std::isfinite(gain)) {
    throw InvalidArgument(Concat("camera.gain = ", gain, " e/ADU: must be finite and > 0"));
  }
}

std::vector<Frame> Camera::AcquireRegions(const std::vector<Roi>& regions, double timeout) {
  Frame whole = Acquire(timeout);
  const Window& w = settings().window;
  const int x0 = w.width > 0 ? w.x : 0, y0 = w.width > 0 ? w.y : 0;
  const int nx = w.width > 0 ? w.width : sensor_nx(), ny = w.width > 0 ? w.height : sensor_ny();
  // A frame that fails its checks anywhere, in the regions or not, is not cut.
  bool sound = true;
  try {
    CheckFrame(whole, nx, ny, max_adu());
  } catch (const DeviceFault&) {
    sound = false;
  }
  if (!sound) {
    std::vector<Frame> uncut;
    uncut.push_back(std::move(whole));
    return uncut;
  }
  std::vector<Frame> frames(regions.size());
  for (size_t r = 0; r < regions.size(); ++r) {
    const Roi on_frame{regions[r].x - x0, regions[r].y - y0, regions[r].size};
    Frame& f = frames[r];
    f.width = f.height = on_frame.size;
    f.sequence = whole.sequence;
    f.adu.resize(static_cast<size_t>(on_frame.size) * on_frame.size);
    CutRoi(whole.adu.data(), nx, ny, on_frame, f.adu.data());
  }
  return frames;
}

void CheckRegions(const std::vector<Frame>& frames, const std::vector<Roi>& regions, int frame_width,
                  int frame_height, double max_adu) {
  if (frames.size() != regions.size()) {
    if (frames.size() == 1) CheckFrame(frames.front(), frame_width, frame_height, max_adu);
    throw DeviceFault("corrupted", Concat("the camera returned ", frames.size(), " region(s) of a frame, ",
                                          regions.size(), " were asked for"));
  }
  for (size_t r = 0; r < frames.size(); ++r) {
    CheckFrame(frames[r], regions[r].size, regions[r].size, max_adu);
  }
}

void CheckCommand(const DmDevice& dm, const Eigen::VectorXd& command, const std::string& what) {
  if (command.size() != dm.num_actuators()) {
    throw InvalidArgument(Concat(what, ": ", command.size(), " values for a DM of ",
                                 dm.num_actuators(), " actuators"));
  }
  for (Eigen::Index k = 0; k < command.size(); ++k) {
    const double v = command[k];
    if (!std::isfinite(v)) throw InvalidArgument(Concat(what, ": actuator ", k, " is not finite"));
    if (std::abs(v) > dm.stroke()) {
      throw InvalidArgument(Concat(what, ": actuator ", k, " asked for ", v * 1e9,
                                   " nm, beyond the stroke of +-", dm.stroke() * 1e9,
                                   " nm; lower the amplitude"));
    }
  }
}

void CheckFrame(const Frame& frame, int expected_width, int expected_height, double max_adu) {
  const size_t pixels = static_cast<size_t>(expected_width) * expected_height;
  if (frame.width != expected_width || frame.height != expected_height || frame.adu.size() != pixels) {
    throw DeviceFault("corrupted", Concat("frame ", frame.sequence, " is ", frame.width, "x",
                                          frame.height, " (", frame.adu.size(), " values), expected ",
                                          expected_width, "x", expected_height));
  }
  bool any = false;
  for (size_t i = 0; i < pixels; ++i) {
    const float v = frame.adu[i];
    if (!std::isfinite(v) || v < 0.0f || v > max_adu) {
      throw DeviceFault("corrupted", Concat("frame ", frame.sequence, ": pixel (", i % expected_width,
                                            ", ", i / expected_width, ") = ", v,
                                            " ADU, outside [0, ", max_adu, "]"));
    }
    any = any || v != 0.0f;
  }
  if (!any) throw DeviceFault("corrupted", Concat("frame ", frame.sequence, " is all zero"));
}

}  // namespace nlcs::hw
