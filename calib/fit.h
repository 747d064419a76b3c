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
// Misfit: chi^2 = sum over the flat and the chosen pokes, channels and model
// pixels of (model - data)^2 / var. A model pixel is b x b camera pixels
// summed (b = model_binning): var = (model + b^2 (read^2 + gain^2 / 12)) / N
// for N averaged frames (shot, read and quantisation noise of a mean of
// sums), the model's expected electrons from the current stage's start
// (the data's own, clipped at 0, before any model exists).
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

#include "core/progress.h"
#include "io/pokes.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

// The model's pupil samples unless asked for more: the matrix-Collins model
// needs the pupil phase and the Fresnel chirp resolved (a 2 mm beam at
// 16 um), not the scene's simulation sampling; the lab fit at 128 lands
// within 10 um of 256-sample truth data (docs/calibration.md, figures).
inline constexpr int kCalibrationPupilSamples = 128;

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
  int max_pokes = 4;                   // pokes used besides the flat (CalibrationPokes)
  int global_evaluations = 300;        // CRS2 evaluations (0 = skip the global stage)
  int local_evaluations = 2000;        // BOBYQA evaluations
  double local_tolerance = 1e-7;       // relative change of chi^2 that ends BOBYQA (Gauss-Newton finishes)
  // 0 = the scene's simulation.pupil_samples, at most kCalibrationPupilSamples.
  int model_pupil_samples = 0;
  int model_oversample = 0;            // 0 = the scene's simulation.pixel_oversample
  // Camera pixels summed b x b into one model pixel (0 = automatic: the
  // largest b that divides every ROI side, keeps >= 64 model pixels across,
  // keeps b x pitch within half of every plane's sampling limit
  // lambda |B| / (2a) (the intensity's Nyquist pitch) and the model's
  // sub-samples b x pitch / oversample within a sixth of it). The model's
  // cost falls as b^2: 870-pixel lab ROIs at b = 6 are 145 model pixels.
  int model_binning = 0;
  int frames_per_poke = 1;             // frames averaged into each poke image
  std::uint64_t seed = 1;              // CRS2's random generator
  // Threads that compute the model images (pokes and finite-difference steps
  // in parallel); the result does not depend on it.
  int threads = 2;
  // Stages "calibrate: global", "calibrate: local", "calibrate: uncertainties",
  // done/total model evaluations (total = the stage's budget; a stage that
  // converges early ends with done = total), detail = best chi^2 per dof.
  // A sink that throws (the Python module's, on Ctrl-C) stops the fit at
  // the report it throws from: inside an NLopt stage NLopt is force-stopped
  // within that evaluation and the exception leaves FitCalibration as thrown.
  ProgressSink progress;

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

// One channel's misfit at the nominal and the fitted values (same weights, pixels, pokes).
struct ChannelMisfit {
  long long pixels = 0;          // model pixels over the used pokes
  double initial_chi2 = 0.0;     // nominal values, flux solved
  double final_chi2 = 0.0;       // fitted values
  double residual_rms = 0.0;     // electrons per model pixel, fitted: RMS of model - data
  double signal_rms = 0.0;       // electrons per model pixel: RMS of the data, for scale
};

struct CalibrationSummary {
  std::vector<FitParameter> parameters;
  std::vector<int> pokes_used;  // poke indices besides the flat (0)
  // chi^2 at the nominal and the fitted values: the same quantity (the final
  // weights, from the fitted model; the same pokes and model pixels), so
  // fitted <= nominal for any fit that moved towards the data.
  double initial_chi2 = 0.0;    // at the nominal scene (fluxes solved)
  double final_chi2 = 0.0;
  long long degrees_of_freedom = 0;      // residuals minus fitted parameters (fluxes included)
  double initial_reduced_chi2 = 0.0;     // initial_chi2 / dof
  double reduced_chi2 = 0.0;             // final_chi2 / dof: ~1 when the model fits to the noise
  std::vector<ChannelMisfit> channels;
  int binning = 1;                       // camera pixels per model pixel, per side
  std::string noise_model;               // the variance the chi^2 divides by, in words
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

// The scene FitCalibration models before binning: `nominal` with the ROIs
// pinned to `rois`, turbulence off, no DM shape (the pokes carry the
// commands), the model's pupil samples and oversampling.
Scene CalibrationModelScene(const Scene& nominal, const std::vector<Roi>& rois,
                            const CalibrationFitOptions& options);

// `model` (a CalibrationModelScene, fitted values written in or not) on b x b
// binned camera pixels, as FitCalibration's simulator runs it: pixel pitch
// x b, the chip and the ROIs in binned pixels, the centre shifts converted
// so each channel's axis stays where it is on the camera. b = 1 returns
// `model`; b must divide every ROI side (CalibrationBinning's choice does).
Scene CalibrationBinnedScene(Scene model, int b);

// The model binning FitCalibration uses for `options` on `rois` (see
// CalibrationFitOptions::model_binning); throws InvalidArgument for an
// explicit binning that does not divide every ROI side.
int CalibrationBinning(const Scene& nominal, const std::vector<Roi>& rois,
                       const CalibrationFitOptions& options);

// The pokes FitCalibration uses besides the flat (row 0) of a set with
// these `patterns` (row p = poke p's pattern): up to options.max_pokes
// spread evenly over those whose pattern weight lies mostly on actuators
// inside the pupil (over all pokes if too few do); none without a DM. A
// caller may load only these and the flat.
std::vector<int> CalibrationPokes(const Scene& nominal, const Eigen::MatrixXd& patterns,
                                  const CalibrationFitOptions& options);

// A plain-text report: the fit's quality (chi^2 per dof at the nominal and
// fitted values, the noise model, per-channel chi^2 and residuals),
// parameters (nominal, fitted, 1-sigma, bounds), evaluations, warnings for
// parameters at a bound.
std::string CalibrationReport(const CalibrationSummary& summary);

}  // namespace nlcs
