// How much memory the calibration commands take, estimated from the scene
// and the poke set's size before anything is loaded (core/resources.h says
// why).
#pragma once

#include "calib/fit.h"
#include "calib/imat.h"
#include "core/resources.h"
#include "scene/scene.h"

namespace nlcs {

// MeasureInteractionMatrices (calib/imat.h) over `num_pokes` pokes of
// `num_actuators` actuators with `scene`'s sensor: one poke's images at a
// time (the pokes are streamed from the file), one retrieval at a time
// (retrieval/estimate.h) with the flat's solution kept, and per measured
// space the poke rows (num_pokes x M doubles), the decoded matrix, its thin
// SVD and the control matrix (M x actuators each), where M is up to the
// retrieval grid's samples (phase) or planes x samples (intensity): an upper
// bound, as the pupil and the beams' support cover part of the grid.
ResourceEstimate EstimateInteractionMatrices(const Scene& scene, int num_pokes, int num_actuators,
                                             const ImatOptions& options);

// FitCalibration (calib/fit.h) with `options`: the model simulator at the
// fit's pupil samples and oversampling (sim/estimate.h), the flat and
// options.max_pokes pokes of the poke file's channel images, and the
// Jacobian (parameters x pixels doubles) at the end.
ResourceEstimate EstimateCalibrationFit(const Scene& scene, const CalibrationFitOptions& options);

}  // namespace nlcs
