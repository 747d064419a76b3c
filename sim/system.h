// The full-system simulator: turbulence (frozen flow) + DM -> pupil field ->
// each channel's detector image by the exact paraxial route for its own ray
// matrix (the matrix Collins operator at sub-pixel sampling, integrated over
// pixels) -> one detector frame with noise. The reconstructor reaches the
// detector another way (stretch by S + free-space propagation), so agreement
// between the two is evidence, not a tautology.
//
// Each channel's optical axis meets the detector at the centre of its ROI's
// pixel (size/2, size/2), the origin of the retrieval's centred grids.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <vector>

#include "optics/propagator.h"
#include "scene/layout.h"
#include "scene/scene.h"
#include "sim/detector.h"
#include "sim/dm.h"
#include "sim/turbulence.h"

namespace nlcs {

// One simulated exposure of the whole detector and the truth behind it.
// (pipeline/simulate.cc turns it into the dataset's record.)
struct SimulatedFrame {
  std::vector<std::uint16_t> adu;    // noisy frame in ADU, ny * nx row-major (empty when noiseless)
  std::vector<float> adu_noiseless;  // or its expectation in ADU (noiseless runs), ny * nx
  RealArray<double> pupil_phase;     // truth, rad, on the simulator's pupil grid
};

class SystemSimulator {
 public:
  // Prepares everything a frame needs (pupil, DM fit, screens, one Collins
  // operator per channel) once. Throws InvalidArgument / SceneError.
  SystemSimulator(const Scene& scene, int num_frames);

  const Scene& scene() const { return scene_; }
  const SensorLayout& layout() const { return layout_; }
  const Grid& pupil_grid() const { return pupil_grid_; }
  const RealArray<double>& pupil_amplitude() const { return amplitude_; }
  const Detector& detector() const { return detector_; }
  int num_frames() const { return num_frames_; }
  // The DM (if the scene has one) and how well it reached the requested shape.
  const DeformableMirror* dm() const { return dm_ ? &*dm_ : nullptr; }
  const std::optional<DeformableMirror::Fit>& dm_fit() const { return dm_fit_; }

  // The scene's DM command (its fitted shape; zeros without a shape), the
  // reference that calibration pokes are added to. Empty without a DM.
  Eigen::VectorXd BaseCommand() const;
  // The DM's reflected phase (rad) on the pupil grid for any command (m of
  // surface per active actuator), unclipped (DeformableMirror::SurfaceOf).
  // Throws InvalidArgument without a DM or on a wrong-length command.
  RealArray<double> DmPhaseOf(const Eigen::VectorXd& command) const;
  // Truth: the pupil phase (rad) of frame k, turbulence plus DM.
  RealArray<double> PupilPhase(int k) const;
  // Expected photo-electrons per pixel of each channel's ROI (size x size) for
  // a pupil phase. The channels run in parallel (OpenMP), each on one thread,
  // so the result is the same on any number of threads.
  std::vector<RealArray<double>> ChannelElectrons(const RealArray<double>& pupil_phase) const;
  // The whole detector's expected photo-electrons (ROIs placed, zero elsewhere).
  RealArray<double> DetectorElectrons(const std::vector<RealArray<double>>& channels) const;
  // The same for the window of `height` rows from row y and `width` columns
  // from column x: exactly those pixels of DetectorElectrons.
  RealArray<double> WindowElectrons(const std::vector<RealArray<double>>& channels, int x, int y,
                                    int width, int height) const;
  // Each channel's ROI as the camera reads it, in electrons above bias: the
  // expected `channels` exposed with detector noise (rng drawn from),
  // quantised to ADU and converted back (ROI pixels off the detector are 0).
  std::vector<RealArray<double>> ExposeChannels(const std::vector<RealArray<double>>& channels,
                                                std::mt19937_64& rng) const;
  // Frame k: noisy (noise_rng drawn from) or noiseless (noise_rng untouched).
  SimulatedFrame Frame(int k, bool noiseless, std::mt19937_64& noise_rng) const;

 private:
  Scene scene_;
  SensorLayout layout_;
  Grid pupil_grid_;
  RealArray<double> amplitude_;
  double pupil_power_ = 0.0;
  int num_frames_ = 1;
  Detector detector_;
  std::optional<DeformableMirror> dm_;
  std::optional<DeformableMirror::Fit> dm_fit_;
  RealArray<double> dm_phase_;
  std::unique_ptr<FrozenFlow> turbulence_;
  // Single precision: intensities need ~1e-6 relative accuracy, and the
  // products (the simulator's cost) run twice as fast.
  std::vector<std::unique_ptr<MatrixCollins<float>>> operators_;
  std::vector<double> electrons_per_channel_;
};

}  // namespace nlcs
