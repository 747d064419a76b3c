// `nlcs calibrate` as a library call: the scene and poke file in, the fit
// (calib/fit.h), and the calibrated scene and its report out, both checked
// before the fit starts (a refused output costs nothing) and written
// atomically.
#pragma once

#include <string>
#include <vector>

#include "calib/fit.h"
#include "io/dataset.h"

namespace nlcs {

struct CalibrateRequest {
  std::string scene_path;              // the drawing's scene (TOML)
  std::vector<std::string> overrides;  // --set on it
  std::string pokes_path;              // the acquisition (io/pokes.h)
  std::string output_path;             // the calibrated scene to write
  std::string report_path;             // empty: output_path with the extension .report.txt
  bool allow_incomplete = false;       // fit an unfinished acquisition's completed pokes
  // Replace existing outputs, and fit even where the memory estimate
  // (calib/estimate.h) exceeds the machine's.
  bool force = false;
  CalibrationFitOptions fit;  // frames_per_poke is taken from the poke file
  Provenance provenance;
};

struct CalibrateOutcome {
  CalibrationSummary summary;
  std::string report;       // as written to report_path
  std::string report_path;  // where it went
};

// Loads the scene and pokes, refuses outputs that exist (without force),
// are not regular files, name one file twice, or are one of the inputs (the
// scene, its includes, the poke file); refuses a fit larger than the machine;
// then fits and writes the scene with only the fitted values changed
// (calib/scene_update.h) and the report. Throws InputError subclasses with
// one line; nothing is written on failure.
CalibrateOutcome Calibrate(const CalibrateRequest& request);

}  // namespace nlcs
