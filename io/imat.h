// nlcs interaction-matrix files (HDF5, schema nlcs.imat v1 in
// docs/hdf5-schema.md): each actuator's response in phase space (retrieved
// pupil phase) and/or intensity space (stretched channel images), their
// singular values and condition number, the regularisation chosen and the
// control matrix, the measurement masks on their grid, the scene and
// provenance. Written under a temporary name, then renamed into place.
//
// Measurement vectors. Phase space: the pupil phase (rad) at the samples of
// `pupil_mask` (row-major order), piston removed. Intensity space: each
// plane's stretched intensity (fraction of the plane's power per grid sample)
// at the samples of its `plane_support`, planes in order, each row-major.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/files.h"
#include "io/dataset.h"
#include "optics/grid.h"

namespace nlcs {

inline constexpr const char* kImatSchema = "nlcs.imat";
inline constexpr std::int64_t kImatSchemaVersion = 1;

// One space's interaction matrix and its inverse.
struct InteractionMatrix {
  std::string space;              // "phase" or "intensity"
  std::string measurement_units;  // "rad" (phase) or "1" (fraction of plane power per sample)
  // Response per metre of DM surface command: measurements x actuators.
  Eigen::MatrixXd matrix;
  // The flat's measurement (the intercept of the pattern fit).
  Eigen::VectorXd reference;
  // RMS over the pokes of (measured - reference - matrix * amplitude * pattern),
  // in measurement units: what the linear model leaves.
  double fit_residual_rms = 0.0;
  // SVD matrix = U diag(s) V^T: singular values, descending, and V (actuators x modes).
  Eigen::VectorXd singular_values;
  Eigen::MatrixXd modes;
  double condition_number = 0.0;  // s_max / s_min (infinite if s_min = 0)
  // Control matrix C = V diag(g) U^T (actuators x measurements, m of command
  // per measurement unit); g_i = 1 / s_i for a kept mode, 0 for a dropped
  // one, s_i / (s_i^2 + alpha^2) for Tikhonov.
  std::string regularization;        // "threshold", "modes" or "tikhonov"
  double regularization_value = 0.0; // relative threshold, mode count, or alpha / s_max
  int modes_kept = 0;                // modes with g_i s_i >= 0.5
  Eigen::VectorXd mode_gains;        // g_i
  Eigen::MatrixXd control;
};

struct ImatRecord {
  std::string scene_name;
  std::string scene_toml;  // fully resolved
  std::string input_path;  // the poke file (empty if made in memory)
  std::string pattern;     // "pushpull", "hadamard", ...
  double amplitude = 0.0;  // m of surface per unit pattern value
  int num_pokes = 0;       // including the flat
  int num_actuators = 0;
  std::vector<std::pair<double, double>> actuator_positions;  // (x, y) m in the pupil
  Grid grid;               // retrieval grid (free-space frame = relay pupil)
  double wavelength = 0.0;
  RealArray<double> pupil_mask;                  // 1 = a phase measurement sample
  std::vector<std::string> plane_names;          // one per channel
  std::vector<double> plane_z_eff;               // m
  std::vector<RealArray<double>> plane_support;  // 1 = an intensity measurement sample
  std::optional<InteractionMatrix> phase, intensity;
  // Retrievals (phase space).
  std::string retrieval_algorithm;
  int flat_iterations = 0, poke_iterations = 0;  // evaluations: the flat's, and per poke at most
  double flat_cost = 0.0, worst_poke_cost = 0.0;
  double seconds = 0.0;  // wall time of the whole measurement
  // PlaneWarnings of the flat poke's planes (light leaving an ROI, unusable
  // pixels). Written, not read back.
  std::vector<std::string> warnings;
  Provenance provenance;
};

// Throws IoError naming the path on failure; never leaves a partial `path`.
void WriteImat(const OutputTarget& target, const ImatRecord& record);
// Checks the schema and every dataset and attribute above; refuses a file
// that lacks one with its HDF5 path in the message (IoError).
ImatRecord ReadImat(const std::string& path);

}  // namespace nlcs
