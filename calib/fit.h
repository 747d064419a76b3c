// Calibration of a built sensor against DM pokes: where its planes really
// are, what its lens really does, and where the DM lands on the pupil.
//
// The forward model is the full-system simulator (sim/system.h) run on the
// nominal scene with the fitted values written into it: the lens focal
// length, [calibration] per-channel corrections (detector-plane offset z,
// centre shift, rotation, pixel scale) and [dm.registration] (shift,
// rotation, magnification). Each channel's flux enters linearly, so it is
// solved in closed form at every evaluation (a weighted least-squares scale)
// rather than searched.
//
// Misfit: chi^2 = sum over the flat and the chosen pokes, channels and pixels
// of (model - data)^2 / var, var = (max(data, 0) + read^2 + gain^2 / 12) / N
// for N averaged frames (shot, read and quantisation noise of a mean).
//
// Stages: (1) centre shifts from the flat's centroids; (2) a global search
// (NLopt CRS2-LM, seeded) over f and the z offsets on the flat alone, where
// the beam size and Fresnel ringing fix A and z_eff of every channel;
// (3) a local search (BOBYQA) over everything fitted on the flat and pokes;
// (4) 1-sigma uncertainties from the Jacobian of the whitened residuals,
// cov = (J^T J)^-1 chi^2 / dof.
//
// Degeneracies, by physics, not by code: rotating the DM is the same as
// rotating every channel for a round pupil, so channel 1's rotation is the
// reference (held at its nominal value); a free per-channel pixel scale is
// degenerate with f (each channel then only measures z_eff and S * scale),
// so it is off by default and, when on, shows as a large sigma on f.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "io/pokes.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

struct CalibrationFitOptions {
  // Search bounds around the nominal scene.
  double z_range = 10e-3;              // m, each z offset
  double focal_range = 0.05;           // fraction of f, < 0.5
  double shift_range = 10.0;           // pixels
  double rotation_range = 0.035;       // rad (2 deg), channels 2..n
  double pixel_scale_range = 0.02;     // fraction, < 0.5
  double dm_shift_range = 1.0;         // actuator pitches
  double dm_rotation_range = 0.05;     // rad (~3 deg)
  double dm_magnification_range = 0.05;  // fraction, < 0.5
  // What is fitted (z offsets and flux always are).
  bool fit_focal_length = true;        // needs a [lens] focal_length
  bool fit_shift = true;
  bool fit_rotation = true;
  bool fit_pixel_scale = false;        // degenerate with f: see above
  bool fit_registration = true;        // needs a [dm] and pokes
  // Work.
  int max_pokes = 8;                   // pokes used besides the flat, spread over the set
  int global_evaluations = 300;        // CRS2 evaluations (0 = skip the global stage)
  int local_evaluations = 2000;        // BOBYQA evaluations
  double local_tolerance = 1e-7;       // relative change of chi^2 that ends BOBYQA (Gauss-Newton finishes)
  int model_pupil_samples = 0;         // 0 = the scene's simulation.pupil_samples
  int model_oversample = 0;            // 0 = the scene's simulation.pixel_oversample
  int frames_per_poke = 1;             // frames averaged into each poke image
  std::uint64_t seed = 1;              // CRS2's random generator
  // Called after each evaluation with (stage, evaluations so far, chi^2).
  std::function<void(const std::string&, int, double)> progress;

  // Throws InvalidArgument "calibration fit.<field> = <value>: <rule>".
  void Validate() const;
};

// One fitted (or held) quantity of the calibration.
struct FitParameter {
  std::string name;   // "focal_length", "z_offset[2]", "shift_x[1]", "dm.rotation", "flux[3]", ...
  std::string unit;   // "m", "px", "rad", ""
  double nominal = 0.0;
  double value = 0.0;
  double lower = 0.0, upper = 0.0;
  double sigma = std::numeric_limits<double>::quiet_NaN();  // 1-sigma; NaN if not fitted
  bool fitted = false;
  bool at_bound = false;  // within 0.1 % of the range of a bound: widen it
};

struct CalibrationSummary {
  std::vector<FitParameter> parameters;
  std::vector<int> pokes_used;  // poke indices besides the flat (0)
  double initial_chi2 = 0.0;    // at the nominal scene (fluxes solved)
  double final_chi2 = 0.0;
  long long degrees_of_freedom = 0;
  double reduced_chi2 = 0.0;
  int global_evaluations = 0, local_evaluations = 0;
  std::string termination;      // the local stage's NLopt result, in words
  double seconds = 0.0;
  Scene calibrated;             // the nominal scene with the fitted values (ROIs pinned)

  const FitParameter& Get(const std::string& name) const;  // throws InvalidArgument if absent
};

// Fits `nominal` to `pokes` (row 0 the flat; images in electrons above bias)
// measured in the detector `rois` (one per channel, as acquired). Throws
// InvalidArgument for pokes that do not match the scene (channel count, ROI
// sizes, actuator count), SceneError for a scene without what a fitted
// quantity needs.
CalibrationSummary FitCalibration(const Scene& nominal, const PokeSet& pokes,
                                  const std::vector<Roi>& rois,
                                  const CalibrationFitOptions& options = {});

// A plain-text report: parameters (nominal, fitted, 1-sigma, bounds), chi^2,
// evaluations, warnings for parameters at a bound.
std::string CalibrationReport(const CalibrationSummary& summary);

}  // namespace nlcs
