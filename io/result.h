// nlcs retrieval results (HDF5, schema nlcs.result v1, docs/hdf5-schema.md):
// wrapped and unwrapped pupil phase, amplitude, mask, Zernike coefficients,
// the solver's Summary, the residual against truth when the input had it,
// the scene and provenance. Written under a temporary name, then renamed.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "io/dataset.h"
#include "optics/grid.h"

namespace nlcs {

inline constexpr const char* kResultSchema = "nlcs.result";
inline constexpr std::int64_t kResultSchemaVersion = 1;

// One plane as the solver saw it: the measured image stretched by S onto the
// retrieval grid (retrieval/stretch.h's Plane), in the free-space frame.
struct SolverPlane {
  std::string name;            // the channel
  bool focal = false;          // at focus (A = 0): a Fraunhofer relation over focal_distance
  double z_eff = 0.0;          // m: free-space distance from the pupil (0 at focus)
  double scale = 0.0;          // S = 1/A, the lateral stretch applied (0 at focus)
  double focal_distance = 0.0; // m: B, at focus only (else 0)
  RealArray<double> amplitude; // sqrt of intensity on the grid, unit power (sum of squares 1)
  RealArray<double> weight;    // 0..1: the fraction of each cell valid pixels cover
  // e- per cell, read noise of either sign kept (Plane::electrons): what the
  // likelihood misfit compares with; empty in files written before it.
  RealArray<double> electrons;
  double cell_variance = 0.0;  // e-^2: each cell's non-signal variance (Plane::cell_variance)
};

struct ResultRecord {
  std::string scene_name;
  std::string scene_toml;
  std::string input_path;
  int frame = 0;
  Grid grid;                       // retrieval grid (free-space frame = relay pupil)
  double wavelength = 0.0;
  RealArray<double> phase_wrapped;    // rad
  RealArray<double> phase_unwrapped;  // rad
  RealArray<double> amplitude;
  RealArray<double> mask;             // 1 inside the pupil used for metrics
  std::vector<double> zernike_waves;  // Noll 1.. (waves)
  std::string unwrapper;               // what unwrapped the phase (free text)
  std::string unwrap = "reliability";  // the requested unwrapper: "reliability" or "least-squares"
  std::string precision = "double";    // the solver's arithmetic: "double" or "float"
  // Solver summary.
  std::string algorithm, termination;
  std::string misfit = "amplitude";  // what the solver minimised: "amplitude" or "likelihood"
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0, seconds = 0.0;
  std::vector<double> cost_history;
  // The measured planes: per channel (scene order) the unusable pixels and
  // the ROI-border signal (Plane::edge_light), and PlaneWarnings' lines.
  std::vector<std::string> plane_names;
  std::vector<std::int64_t> unusable_pixels;
  std::vector<double> edge_light;
  std::vector<std::string> warnings;
  // What the solver saw, on `grid` (group /entry/solver_input): each plane
  // in channel order, and the pupil amplitude it imposed (scene/pupil.h's
  // TelescopePupil). Empty in a file written before they were stored, and
  // when ReadResult is asked for no images (then only the names, z_eff,
  // scale and focal_distance are read).
  std::vector<SolverPlane> solver_planes;
  RealArray<double> pupil_amplitude;
  // Against truth, when the input held it.
  std::optional<RealArray<double>> residual;  // rad, piston removed
  double residual_rms_waves = 0.0, residual_rms_waves_no_tilt = 0.0;
  Provenance provenance;
};

// Throws IoError naming the path on failure; never leaves a partial file.
void WriteResult(const OutputTarget& target, const ResultRecord& record);
// What WriteResult wrote. Checks the schema and every dataset and attribute
// above (images on one grid with their sampling attributes, finite values)
// and refuses a file that lacks one with its HDF5 path (IoError). Without
// `images` (nlcs info) the phase, amplitude, mask and residual images are
// not read: `grid` stays default and `residual`, when the file has one, is
// an empty array beside its RMS figures.
ResultRecord ReadResult(const std::string& path, bool images = true);

// What `nlcs retrieve --json` and `nlcs run --json` print: the solver's
// summary, the residual against truth (when there is one), the Zernike terms
// (waves, Noll from 1) and the warnings. Print it with DumpJson (io/json.h),
// which writes a non-finite number as null and adds its name to "warnings".
nlohmann::json ResultSummaryJson(const ResultRecord& record);

}  // namespace nlcs
