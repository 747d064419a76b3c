// A continuous-facesheet deformable mirror (DM) with Gaussian influence
// functions, and the Zernike wavefronts it is asked to reproduce.
//
// Geometry. Actuators sit on a square grid of actuators_across x
// actuators_across at `pitch` (m, on the DM), centred on the optical axis:
// actuator (row r, column c) is at x_dm = (c - (n - 1) / 2) pitch,
// y_dm = (r - (n - 1) / 2) pitch, row r along y like the arrays (grid.h).
// The mask selects the active ones: "square" keeps all, "square-minus-corners"
// drops the 4 corners (12 x 12 -> 140, the Boston Micromachines Multi-DM),
// "circle" keeps those within n / 2 pitches of the centre. Active actuators
// are numbered in row-major order of the grid; commands, dead_actuators and
// influence columns use that numbering.
//
// Pupil mapping. The beam of `pupil_diameter` (m) is imaged onto the DM's
// active aperture of (n - 1) pitches, so the pupil edge passes through the
// outermost actuator centres along the axes:
//   x_dm = x_pupil * (n - 1) * pitch / pupil_diameter.
// config.registration then moves the actuator grid on the pupil: positions
// (and influence widths) magnified, rotated about the axis, shifted by
// (shift_x, shift_y) pupil-plane actuator pitches.
// The pupil disk is the set of grid samples with r <= pupil_diameter / 2
// (the same samples ZernikeOnGrid treats as inside).
//
// Surface. A command is the surface height (m) at each active actuator. The
// surface is sum_k c_k exp(ln(coupling) (r_k / pitch)^2), r_k measured on the
// DM, so an actuator one pitch away sees `coupling` of a poke. A Gaussian on
// a square actuator grid is separable, exp(a dx^2) exp(a dy^2), so the surface
// on the pupil grid is Gy^T C Gx with C the n x n command matrix and Gx, Gy
// the 1-D factors sampled once in the constructor: O(n nx ny) per command and
// no per-actuator images stored.
//
// Reflection. At angle of incidence theta the reflected wavefront (optical
// path, m) is 2 cos(theta) surface (ReflectionFactor) and the phase
// 2 (2 pi / lambda) cos(theta) surface, applied as exp(+i phase) (the
// propagators' sign: a wavefront W = x sin(t) tilts the beam towards +x).
#pragma once

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "optics/field.h"
#include "optics/grid.h"
#include "scene/scene.h"

namespace nlcs {

// Optical path of the reflected wavefront per metre of DM surface at angle of
// incidence `incidence_angle` (rad): 2 cos(theta). The one place this rule
// lives; everything that turns a DM surface into a wavefront or back uses it.
double ReflectionFactor(double incidence_angle);

// Options of DeformableMirror::FitWavefront.
struct DmFitOptions {
  // Tikhonov weight relative to the mean in-pupil energy of one influence
  // function (the mean diagonal of the normal matrix). Actuators whose centre
  // lies outside the pupil disk (the 12 x 12 array has some near its corners)
  // reach the disk only with their tails, down to ~1e-5 of the mean energy;
  // undamped they take microns of command to fit the last edge pixels
  // (2 waves of coma: 2.9 um at 0, 0.4 um at 1e-4, for 0.04 % more residual).
  // 1e-4 damps only those. 0 = plain least squares.
  double regularization = 1e-4;
  // Cap on active-set iterations (each adds or frees one bound); 0 = 4 K + 10
  // for K actuators.
  int max_iterations = 0;

  // Throws InvalidArgument "dm fit.<field> = <value>: <rule>" if bad.
  void Validate() const;
};

class DeformableMirror {
 public:
  // Validates `config` (actuators_across in [2, 64], pitch > 0, coupling in (0, 1),
  // stroke > 0, incidence_angle in [0, pi/2), known mask, dead actuators in
  // the active list), the grid and the diameter; throws InvalidArgument
  // naming the field, its value and the rule. config.enabled and config.shape
  // are not used here (see ZernikeWavefront for the shape).
  DeformableMirror(const DmConfig& config, const Grid& pupil_grid, double pupil_diameter);

  const DmConfig& config() const { return config_; }
  const Grid& pupil_grid() const { return pupil_grid_; }
  double pupil_diameter() const { return pupil_diameter_; }  // m
  // x_dm / x_pupil = (n - 1) pitch / pupil_diameter.
  double pupil_to_dm_scale() const { return pupil_to_dm_; }

  int num_actuators() const { return static_cast<int>(positions_.size()); }
  // (x, y) of each active actuator in pupil coordinates (m).
  const std::vector<std::pair<double, double>>& actuator_positions() const { return positions_; }
  // (row, column) of each active actuator on the n x n actuator grid.
  const std::vector<std::pair<int, int>>& actuator_indices() const { return indices_; }
  // 1 on the pupil-disk samples, 0 elsewhere (ny x nx).
  const RealArray<double>& pupil_mask() const { return pupil_mask_; }
  int num_pupil_samples() const { return num_pupil_samples_; }

  // Applies surface heights (m), one per active actuator: values beyond
  // +-stroke are clipped to it, dead actuators are held at 0. Returns the
  // number clipped (dead ones not counted). Throws InvalidArgument on a
  // wrong length or a non-finite value, leaving the mirror unchanged.
  int SetCommand(const Eigen::VectorXd& command);
  // The command as applied (after clipping and dead actuators); starts at 0.
  const Eigen::VectorXd& command() const { return command_; }

  // Surface height (m) on the pupil grid for the applied command. Computed on
  // first use after a SetCommand and cached; the reference stays valid until
  // the next SetCommand. Not safe to call concurrently with itself.
  const RealArray<double>& Surface() const;
  // The surface an arbitrary command would give, unclipped and ignoring dead
  // actuators, without applying it. Same checks as SetCommand.
  RealArray<double> SurfaceOf(const Eigen::VectorXd& command) const;
  // Reflected wavefront (m of optical path): ReflectionFactor x Surface().
  RealArray<double> Wavefront() const;
  // Reflected phase (rad) at `wavelength` (m): (2 pi / lambda) ReflectionFactor Surface().
  RealArray<double> Phase(double wavelength) const;
  // The reflected phase (rad) an arbitrary command would give (SurfaceOf),
  // without applying it.
  RealArray<double> PhaseOf(const Eigen::VectorXd& command, double wavelength) const;
  // The field after reflection: in * exp(i Phase(in.wavelength)). Throws
  // InvalidArgument unless in.grid is the pupil grid.
  Field Forward(const Field& in) const;

  // Surface influence matrix (m of surface per m of command): one row per
  // pupil-disk sample in row-major grid order, one column per active
  // actuator. Built on demand (num_pupil_samples x num_actuators doubles);
  // FitWavefront does not need it.
  Eigen::MatrixXd InfluenceMatrix() const;
  // Its Gram matrix A^T A (a sum over pupil-disk samples): precomputed in the
  // constructor from the separable factors, or (a rotated registration) formed
  // from A on first use. Not safe to call concurrently with itself.
  const Eigen::MatrixXd& NormalMatrix() const;

  struct Fit {
    Eigen::VectorXd command;    // m of surface, within +-stroke, dead ones 0
    double residual_rms = 0.0;  // m, RMS of (fitted wavefront - target) over the pupil disk
    double target_rms = 0.0;    // m, RMS of the target over the pupil disk
    int clipped = 0;            // actuators ending at +-stroke
    int iterations = 0;         // active-set solves
    bool converged = false;     // false if max_iterations stopped it
  };
  // Least-squares command whose reflected wavefront 2 cos(theta) A c best
  // matches `target_wavefront` (m of optical path, on the pupil grid; only the
  // pupil-disk samples are used, others may hold anything) subject to
  // |c_k| <= stroke and dead actuators at 0:
  //   min |2 cos(theta) A c - t|^2 + lambda |c|^2
  // on the normal equations (the K x K Gram matrix, never A itself) by a
  // primal active-set method: solve the free actuators by LDLT, pin every one
  // beyond +-stroke at its bound, free the pinned one whose cost gradient
  // points inward most, repeat until the KKT conditions hold (for this convex
  // problem, the optimum; `converged` says whether that was reached). Piston
  // is fitted like any other mode. Does not apply the command. Throws
  // InvalidArgument on a wrong-sized or non-finite (inside the disk) target.
  Fit FitWavefront(const RealArray<double>& target_wavefront,
                   const DmFitOptions& options = {}) const;

 private:
  DmConfig config_;
  Grid pupil_grid_;
  double pupil_diameter_ = 0.0;
  double pupil_to_dm_ = 0.0;
  int n_ = 0;  // actuators across
  std::vector<std::pair<double, double>> positions_;
  std::vector<std::pair<int, int>> indices_;
  std::vector<bool> dead_;  // per active actuator
  bool rotated_ = false;    // registration rotation != 0: no tensor grid of centres
  Eigen::MatrixXd gx_;      // n x nx: exp(ln(coupling) ((x - x_c) / pupil pitch)^2); unrotated only
  Eigen::MatrixXd gy_;      // n x ny; unrotated only
  Eigen::MatrixXd gxk_;     // K x nx: the same factor about each actuator's own centre
  Eigen::MatrixXd gyk_;     // K x ny
  RealArray<double> pupil_mask_;
  int num_pupil_samples_ = 0;
  mutable Eigen::MatrixXd normal_;  // K x K, sum over the disk of g_k g_l
  mutable bool normal_valid_ = false;
  Eigen::VectorXd command_;
  mutable RealArray<double> surface_;
  mutable bool surface_valid_ = false;
};

// The wavefront (m) of a sum of Zernike terms on `grid` over the disk of
// `pupil_diameter` (m) centred on the origin, zero outside: term i is
// Z_{noll} (optics/zernike.h) scaled so that its own peak-to-valley over the
// sampled disk equals pv_waves * wavelength; a negative pv_waves flips its
// sign. Throws InvalidArgument for noll < 1, a non-finite pv_waves, a piston
// term (noll 1, which has no peak-to-valley) with pv_waves != 0, or a disk
// of fewer than 2 samples.
RealArray<double> ZernikeWavefront(const std::vector<ZernikeTerm>& terms, const Grid& grid,
                                   double pupil_diameter, double wavelength);

}  // namespace nlcs
