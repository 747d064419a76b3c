// From a scene's relay, lens and splitter to each channel's path, ray
// matrix, z_eff, S, detector ROI and flux; and the splitter's footprint.
// Channel matrices are always derived from paths (glass of thickness t and
// index n counts as reduced distance t/n), never typed in.
#pragma once

#include <string>
#include <vector>

#include "optics/abcd.h"
#include "core/error.h"
#include "scene/scene.h"

namespace nlcs {

// A geometric problem found while deriving the layout. `key` names the scene
// key responsible (e.g. "splitter.gaps", "detector.roi[2]") so the scene
// parser can point at file:line:column.
class LayoutError : public Error {
 public:
  LayoutError(std::string key, const std::string& message) : Error(message), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

struct Roi {
  int x = 0, y = 0;  // lower-left pixel on the detector
  int size = 0;      // pixels, square
  double CentreX() const { return x + 0.5 * size; }
  double CentreY() const { return y + 0.5 * size; }
};

struct ChannelLayout {
  std::string name;
  ChannelKind kind = ChannelKind::kFresnel;
  std::vector<PathSegment> path;  // after the lens or relay, to the detector
  std::string path_text;          // "air 81.81 mm, glass 20 mm (n 1.5168), air 5 mm"
  double physical_length = 0.0;   // m, lens to detector along the path
  double reduced_length = 0.0;    // m, sum of t/n: the paper's z
  ChannelOptics optics;           // matrix of lens + path, z_eff, S, regime, N_F
  double flux_fraction = 0.0;
  double fold_x = 0.0;            // m, cascade position where the channel meets the detector
  Roi roi;
  double beam_pixels = 0.0;       // geometric beam diameter on the detector, pixels
  double detector_sampling_limit = 0.0;  // m, largest detector pixel: lambda |B| / (2a)
};

struct Footprint {
  // Splitter bounding box (cascade: first cube face to the end of the fold).
  double length = 0.0, height = 0.0, width = 0.0;  // m
  double volume = 0.0;                              // m^3
  double sensor_length = 0.0;  // m, lens to the far end of the splitter
  // A free-space nlCWFS (no lens) of the same cross-section reaching the same
  // largest |z_eff| along a once-folded path.
  double free_space_length = 0.0;  // m
  double free_space_volume = 0.0;  // m^3
};

struct SensorLayout {
  Abcd lens;  // the relay or lens before the splitter
  double pupil_radius = 0.0;
  double wavelength = 0.0;
  std::vector<ChannelLayout> channels;
  Footprint footprint;
  // Derived ROIs that overlap or leave the chip: reported, not thrown, so a
  // designer (or the optimiser) can see and fix them.
  std::vector<std::string> roi_problems;
};

// Throws LayoutError for impossible geometry: a Fresnel channel at focus (or
// a focal one not at focus), a path that ends inside glass, an imaging
// channel (B = 0), flux fractions adding to more than 1, ROI overrides that
// overlap or leave the chip.
SensorLayout DeriveLayout(const Scene& scene);

// Whether actuator (row r, column c) of the n x n grid is active under
// dm.mask ("square", "square-minus-corners", "circle": within n/2 pitches of
// the grid's centre). Active actuators are numbered row-major; that is what
// dm.dead_actuators indexes.
bool DmActuatorActive(const std::string& mask, int n, int r, int c);
int DmActiveActuatorCount(const DmConfig& dm);

// A focal channel tolerates |A| < kFocalTolerance: the Fourier relation then holds to 0.1 %.
inline constexpr double kFocalTolerance = 1e-3;

// One channel's detector plane as the scene puts it, not yet judged: the
// channel's kind and its ray matrix from the pupil (lens, path, z offset).
struct ChannelPlane {
  ChannelKind kind = ChannelKind::kFresnel;
  Abcd matrix;
};
// Every channel's plane, in channel order, as DeriveLayout derives it. Throws
// LayoutError only for what does not depend on the planes: flux fractions
// adding to more than 1, a calibration.z_offset list of the wrong length.
std::vector<ChannelPlane> ChannelPlanes(const Scene& scene);
// Whether DeriveLayout accepts a channel's plane: a finite matrix of
// determinant 1 with B != 0, a Fresnel channel off the focus (|A| >=
// kFocusTolerance), a focal one at it (|A| < kFocalTolerance). Searches over
// the geometry (calib/fit, design/optimize) ask this before deriving a
// candidate's layout.
bool ChannelPlaneAccepted(const ChannelPlane& plane);

// The depth of focus 2 lambda (f/#)^2 of the lens (f = -1/C) at the relay beam.
double DepthOfFocus(const SensorLayout& layout);

}  // namespace nlcs
