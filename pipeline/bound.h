// The Cramer-Rao bound of a scene (`nlcs bound`): how well any unbiased
// retrieval could know the leading Zernike modes of the scene's wavefront
// at its photon budget and detector noise (retrieval/bound.h says how, and
// what the bound leaves out).
#pragma once

#include <string>
#include <vector>

#include "retrieval/bound.h"
#include "scene/scene.h"

namespace nlcs {

struct SceneBound {
  ModalBound bound;
  double photons_per_frame = 0.0;
  double truth_rms_rad = 0.0;         // the true phase's RMS over the pupil mask, piston removed
  std::vector<std::string> warnings;  // the sensor's, for the noiseless planes (light off the grid, ...)
};

// The bound at the scene's truth: the simulator's pupil phase of frame 0
// (turbulence and DM), resampled onto the retrieval grid, and its noiseless
// channel images (the expected photo-electrons at the scene's
// photons_per_frame and QE) through the sensor as a measured frame would go
// (saturated pixels unusable, the stretch onto the retrieval grid, the
// detector's read, quantisation and dark noise as the cells' variance).
// Modes Z_2 .. Z_num_modes over the relay beam's radius. Throws as
// SystemSimulator, Sensor::Stretch (a channel without light above its
// noise) and ZernikeCramerRao do.
SceneBound SceneZernikeBound(const Scene& scene, int num_modes);

}  // namespace nlcs
