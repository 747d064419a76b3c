// How much memory the full-system simulator (sim/system.h) takes for a
// scene, estimated from the sizes that drive it before anything is built
// (core/resources.h says why).
#pragma once

#include "core/resources.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

// Peak memory of SystemSimulator(scene, ...) plus one Frame(): per channel
// the four matrix-Collins kernels (roi.size * pixel_oversample output
// samples x pupil_samples, complex float) and one channel's fine image;
// the pupil arrays (pupil_samples^2 doubles, a few copies); the frozen-flow
// screen (about (2 pupil_samples)^2 complex doubles while it is drawn); the
// DM's factors; the detector frame (detector.size doubles, twice, and the
// ADU frame). The frame count does not enter: frames are made one at a
// time. An upper bound: 1.4-1.6x the measured peak for the lab scene
// (tests/unit/resources_test.cc measures it); `layout` is DeriveLayout(scene).
ResourceEstimate EstimateSimulation(const Scene& scene, const SensorLayout& layout);

}  // namespace nlcs
