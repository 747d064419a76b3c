// Replay back ends: a camera and a DM that play back a recorded acquisition
// (an nlcs poke file, or a folder of FITS frames as a lab hands them over,
// docs/hardware.md), so the sequencer, the journal and everything downstream
// run on recorded frames exactly as on live ones.
//
// A recording holds one frame per poke, already averaged: replay it with
// frames_per_poke = 1 (the replay camera returns the stored frame for every
// frame index, and an average of one frame is the frame itself).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "hw/acquire.h"
#include "hw/device.h"
#include "scene/scene.h"

namespace nlcs::hw {

struct Recording {
  std::string source;              // "replay of PATH"
  std::string pattern;             // as recorded ("replay" if unknown)
  double amplitude = 0.0;          // m per unit pattern value (0 if unknown)
  int frames_per_poke = 1;         // frames averaged into each recorded frame
  double settle_time = 0.0;        // s, as recorded
  Eigen::MatrixXd commands;        // row p: poke p's planned DM command (m); row 0 the flat
  Eigen::MatrixXd patterns;        // row p: its pattern coefficients
  Eigen::MatrixXd applied;         // row p: the command the DM reported
  int nx = 0, ny = 0;              // detector pixels
  double pixel_pitch = 0.0;        // m
  double bias = 0.0, gain = 1.0;   // ADU, electrons per ADU
  double max_adu = std::numeric_limits<double>::infinity();
  // Frames are whole ADU (a v2 poke file of counts): the journal stores them
  // as integer sums; else (FITS frames, v1 files, expected values) as float32 means.
  bool integer_counts = false;
  // Loads poke p's frame (ny x nx ADU, row-major) on demand: a lab's set does
  // not fit in memory. Throws IoError naming the file.
  std::function<std::vector<float>(int)> load_frame;
  std::vector<std::string> files;  // every file it reads (manifest and frames, or the poke file)
  int num_pokes() const { return static_cast<int>(commands.rows()); }
};

// A complete nlcs poke file (io/pokes.h). Throws IoError if it is incomplete
// or not a poke file.
Recording LoadPokeFileRecording(const std::string& path);

// A folder of FITS frames as a lab hands them over (the convention is in
// docs/hardware.md): manifest.csv lists one FITS file per poke, the flat
// first, with the DM command that made it. Frames are nx x ny of `detector`
// (the scene's), bias and gain default to its. The manifest is read as a
// regular file of at most kMaxManifestBytes (which bounds the commands held
// in memory); its rows are pokes, whose journal the caller sizes before
// creating it (hw/acquire.h PokeFileBytes). Throws IoError naming the file
// and line of anything missing or malformed (frames are read on demand, so a
// bad FITS file shows when its poke is replayed).
inline constexpr std::uintmax_t kMaxManifestBytes = 64u << 20;
Recording LoadFitsFolderRecording(const std::string& folder, const DetectorConfig& detector);

// A recording replayed with `scene` as an acquisition back end (hw/acquire.h):
// `source` is a complete nlcs poke file or a folder of FITS frames. Throws
// IoError unless its frames are the scene's detector size, the scene has a
// [dm] and, when expected_actuators > 0 (the scene DM's active actuators),
// the commands drive that many.
std::unique_ptr<BackEnd> MakeReplayBackEnd(const Scene& scene, const std::string& source,
                                           int expected_actuators);

class ReplayCamera : public Camera {
 public:
  explicit ReplayCamera(std::shared_ptr<const Recording> recording);
  std::string Describe() const override { return "replay camera (" + recording_->source + ")"; }
  int sensor_nx() const override { return recording_->nx; }
  int sensor_ny() const override { return recording_->ny; }
  double pixel_pitch() const override { return recording_->pixel_pitch; }
  double bias_adu() const override { return recording_->bias; }
  double max_adu() const override { return recording_->max_adu; }
  CameraSettings settings() const override { return settings_; }
  // Only the whole sensor at the recorded gain can be replayed.
  void Configure(const CameraSettings& settings) override;
  void SetTag(const AcquisitionTag& tag) override { tag_ = tag; }
  // The recorded frame of the tagged poke; DeviceFault("timeout") if the
  // recording has none.
  Frame Acquire(double timeout) override;

 private:
  std::shared_ptr<const Recording> recording_;
  CameraSettings settings_;
  AcquisitionTag tag_;
  std::uint64_t sequence_ = 0;
};

class ReplayDm : public DmDevice {
 public:
  ReplayDm(std::shared_ptr<const Recording> recording, double stroke);
  std::string Describe() const override { return "replay DM (" + recording_->source + ")"; }
  int num_actuators() const override { return static_cast<int>(recording_->commands.cols()); }
  double stroke() const override { return stroke_; }
  void SetTag(const AcquisitionTag& tag) override { tag_ = tag; }
  void Apply(const Eigen::VectorXd& command) override;
  // What the DM reported for the tagged poke when it was recorded.
  Eigen::VectorXd ReadBack() const override;

 private:
  std::shared_ptr<const Recording> recording_;
  double stroke_ = 0.0;
  AcquisitionTag tag_;
  Eigen::VectorXd last_;
};

}  // namespace nlcs::hw
