// The real-time reconstructor (issue 7): the multi-plane Gerchberg-Saxton of
// solver.h cut down to what a kilohertz AO loop affords. Single precision;
// every weight, transfer function, FFT plan and buffer is made before the
// first frame, so a frame allocates nothing.
//
// One frame (RealtimeRetrieval::Reconstruct):
//  1. each channel's ROI (electrons above dark, row-major) becomes its plane
//     on the common grid by the flux-conserving stretch of stretch.h
//     (StretchPlan: the same box-overlap weights, applied as two sparse
//     separable passes, or as one sparse row per cell for a rotated
//     channel); negative pixels (read noise below the bias) count as zero; the plane is normalised to unit power and square-rooted. The
//     cells the ROI covers only in part keep their fractional weight, as in
//     StretchToCommonGrid. Saturated pixels are NOT masked: the path trusts
//     every pixel, so keep the exposure below the full well.
//  2. `iterations` GS iterations (pupil -> planes in order of z_eff ->
//     pupil, the measured amplitude replaced at each plane and the known
//     pupil amplitude at the pupil) from the pupil field the Workspace holds
//     from its previous frame: the warm start. A new or Reset() Workspace
//     starts flat and runs `cold_iterations` instead.
//  3. the phase at the pupil samples (PupilMask), unwrapped against
//     the Workspace's previous frame (valid while no sample moves by pi or
//     more between its frames), piston removed.
// Workspaces are independent, so N threads with one Workspace each run N
// frames at once (RealtimePipeline below); each then warm-starts from the
// frame N back, its own previous one.
#pragma once

#include <Eigen/Core>
#include <complex>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "optics/fft.h"
#include "optics/grid.h"

namespace nlcs {

// One channel as the real-time path reads it: a square ROI of roi_size
// pixels of pitch pixel_pitch (binned as the camera delivers them, and
// divided by any calibrated pixel scale) at free-space distance z_eff,
// stretched by S; the optical axis at pixel (roi_size/2 + axis_x, roi_size/2 +
// axis_y), the image turned back by the calibrated rotation (StretchGeometry).
struct RealtimeChannel {
  std::string name;
  int roi_size = 0;
  double pixel_pitch = 0.0;  // m
  double z_eff = 0.0;        // m, != 0
  double scale = 0.0;        // S, != 0
  double axis_x = 0.0, axis_y = 0.0;
  double rotation = 0.0;     // rad
};

struct RealtimeOptions {
  int iterations = 5;         // GS iterations per warm-started frame, >= 1
  int cold_iterations = 200;  // GS iterations of a Workspace's first frame, >= 1
  // How the FFT plans are chosen (optics/fft.h): PATIENT-timed, the lowest
  // latency for a long run (~1.3x MEASURE's at 128^2 float); they repeat
  // from run to run through the process's FFT wisdom store.
  FftRigor fft_rigor = FftRigor::kPatient;
  // Throws InvalidArgument naming the field: "realtime.iterations = 0: must be >= 1".
  void Validate() const;
};

class RealtimeRetrieval {
 public:
  // All that a frame reads and writes, per thread; made by NewWorkspace()
  // and used only through this class.
  struct Workspace {
    ComplexArray<float> field;                // the pupil field: this frame's result, the next one's start
    std::vector<RealArray<float>> amplitude;  // measured plane amplitudes, in order of z_eff
    RealArray<float> pass;                    // stretch buffer: ROI rows x grid columns
    Eigen::VectorXf unwrapped;                // phase at the pupil samples, unwrapped, piston kept
    std::vector<std::complex<float>> previous;  // the field there (the unwrapping reference)
    bool cold = true;
    int last_iterations = 0;
  };

  // `pupil_amplitude` on `grid` (the known pupil); channels at focus are
  // refused (the real-time path propagates Fresnel planes only). Throws
  // InvalidArgument naming the channel or field.
  RealtimeRetrieval(const Grid& grid, double wavelength, const std::vector<RealtimeChannel>& channels,
                    const RealArray<double>& pupil_amplitude, RealtimeOptions options = {});
  ~RealtimeRetrieval();
  RealtimeRetrieval(const RealtimeRetrieval&) = delete;
  RealtimeRetrieval& operator=(const RealtimeRetrieval&) = delete;

  const Grid& grid() const { return grid_; }
  const RealtimeOptions& options() const { return options_; }
  int num_channels() const;
  int roi_size(int channel) const;
  // The pupil samples the phase is reported at, as row-major indices on
  // grid() (PupilMask of the pupil amplitude, the mask of the sensor's phase space).
  const std::vector<int>& pupil_samples() const;

  std::unique_ptr<Workspace> NewWorkspace() const;
  // A copy: another thread (or poke) continuing from the same frame.
  std::unique_ptr<Workspace> CopyWorkspace(const Workspace& workspace) const;
  // The next frame starts flat and cold.
  void Reset(Workspace& workspace) const;

  // One frame: `images[c]` points to channel c's roi_size^2 floats. Writes
  // the phase (rad, piston removed) at pupil_samples() into `phase`
  // (resized once, by the first call, if its size differs). Returns false,
  // and resets the workspace, if the frame holds no light in some channel or
  // the result is not finite (the phase is then left unchanged).
  bool Reconstruct(Workspace& workspace, const float* const* images, Eigen::VectorXf& phase) const;
  // GS iterations the last Reconstruct on `workspace` ran.
  static int LastIterations(const Workspace& workspace);

 private:
  struct Prepared;
  Grid grid_;
  RealtimeOptions options_;
  std::unique_ptr<Prepared> prepared_;
};

// Frames on several threads: frame k goes to worker k mod N (each with its
// own Workspace, so it warm-starts from frame k - N), results come back in
// submission order. Submit copies the images, so the caller may reuse its
// buffers at once. One producer thread, at most N frames outstanding:
// Submit throws std::logic_error if frame k - N was not collected.
class RealtimePipeline {
 public:
  RealtimePipeline(const RealtimeRetrieval& retrieval, int workers);
  ~RealtimePipeline();
  RealtimePipeline(const RealtimePipeline&) = delete;
  RealtimePipeline& operator=(const RealtimePipeline&) = delete;

  int workers() const { return static_cast<int>(workers_.size()); }
  void Submit(const float* const* images);
  // Waits for the oldest frame not yet collected; false as for Reconstruct.
  // Throws std::logic_error if nothing is outstanding.
  bool Collect(Eigen::VectorXf& phase);

 private:
  struct Worker;
  void Run(Worker& w);
  const RealtimeRetrieval& retrieval_;
  std::vector<std::unique_ptr<Worker>> workers_;
  long submitted_ = 0, collected_ = 0;
};

}  // namespace nlcs
