// A scene: the typed, validated description of a sensor and its input, in SI
// units. Plain data; parsing (scene/parse.h) and physics live elsewhere.
// The initial values below are the scene files' defaults: the schema
// (scene/schema.cc) reads them from a default Scene, and docs/scene-format.md
// lists every key with its unit, range and default.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace nlcs {

struct SourceConfig {
  double wavelength = 0.0;          // m (required)
  double photons_per_frame = 1e8;   // photons entering the sensor per frame

  bool operator==(const SourceConfig&) const = default;
};

struct TelescopeConfig {
  double diameter = 0.0;             // m (required)
  double central_obstruction = 0.0;  // fraction of the diameter, [0, 1)
  int num_spiders = 0;
  double spider_width = 0.0;         // m, in the telescope pupil
  double spider_angle = 0.0;         // rad, of the first spider from +x

  bool operator==(const TelescopeConfig&) const = default;
};

struct TurbulenceConfig {
  bool enabled = false;
  double r0 = 0.0;                        // m at r0_wavelength (required if enabled)
  double r0_wavelength = 500e-9;          // m
  std::optional<double> outer_scale;      // m; none = Kolmogorov (infinite L0)
  std::uint64_t seed = 1;
  double wind_speed = 0.0;                // m/s
  double wind_direction = 0.0;            // rad from +x
  double frame_rate = 1000.0;             // Hz, for frozen-flow series

  bool operator==(const TurbulenceConfig&) const = default;
};

struct RelayConfig {
  double beam_diameter = 0.0;  // m, the collimated beam at the sensor (required)

  bool operator==(const RelayConfig&) const = default;
};

struct ZernikeTerm {
  int noll = 0;
  double pv_waves = 0.0;  // peak-to-valley of the wavefront, in waves at the source wavelength

  bool operator==(const ZernikeTerm&) const = default;
};

// Where the DM lands on the pupil, beyond the nominal mapping (dm.h): actuator
// positions are magnified, rotated about the axis, then shifted. Measured by
// `nlcs calibrate`.
struct DmRegistration {
  double shift_x = 0.0, shift_y = 0.0;  // actuator pitches
  double rotation = 0.0;                // rad, counter-clockwise
  double magnification = 1.0;           // pupil size of the actuator grid over nominal
  bool IsIdentity() const {
    return shift_x == 0.0 && shift_y == 0.0 && rotation == 0.0 && magnification == 1.0;
  }

  bool operator==(const DmRegistration&) const = default;
};

struct DmConfig {
  bool enabled = false;
  int actuators_across = 12;
  double pitch = 0.0;               // m on the DM (required if enabled)
  std::string mask = "square-minus-corners";  // or "square", "circle"
  double coupling = 0.15;           // influence at the neighbouring actuator
  double stroke = 3.5e-6;           // m, surface, each direction
  double incidence_angle = 0.0;     // rad
  std::vector<int> dead_actuators;  // indices in the active list
  std::vector<ZernikeTerm> shape;   // requested wavefront, fitted by the actuators
  DmRegistration registration;
  // What drives the mirror on a bench: "simulated" (nlcs's model, in
  // process) or "plugin" (a shared library of the DM plugin ABI,
  // hw/dm_plugin_abi.h).
  std::string driver = "simulated";
  std::string plugin;  // the library (driver "plugin"): absolute once loaded
  std::map<std::string, std::string> plugin_settings;  // passed to its open call, as text

  bool operator==(const DmConfig&) const = default;
};

// One element of a general relay or of an explicit channel path.
struct PathSegment {
  enum class Kind { kAir, kGlass, kThinLens, kMirror };
  Kind kind = Kind::kAir;
  double length = 0.0;        // m (air, glass)
  double index = 1.0;         // glass
  double focal_length = 0.0;  // m (thin lens)
  double radius = 0.0;        // m (mirror; 0 = flat)

  bool operator==(const PathSegment&) const = default;
};

struct LensConfig {
  std::optional<double> focal_length;  // m: a thin lens at the pupil
  std::vector<PathSegment> elements;   // or a general relay, in order

  bool operator==(const LensConfig&) const = default;
};

// A Fresnel channel relates to the pupil through z_eff and S; a focal one
// sits at the focus (A = 0) and relates through a Fourier transform.
enum class ChannelKind { kFresnel, kFocal };

struct ExplicitChannel {
  std::string name;
  ChannelKind kind = ChannelKind::kFresnel;
  std::vector<PathSegment> path;  // from the lens (or relay) to the detector
  std::optional<double> flux_fraction;

  bool operator==(const ExplicitChannel&) const = default;
};

struct SplitterConfig {
  enum class Layout { kCascade, kExplicit };
  Layout layout = Layout::kCascade;
  // Cascade: cubes along the beam, each folding part of the light 90 degrees
  // onto a detector parallel to the cascade; the last channel by a fold.
  int num_channels = 4;
  double glass_index = 1.5168;          // N-BK7 at 633 nm
  std::vector<double> cube_sizes;       // m, one per cube (num_channels - 1)
  double lens_to_first_cube = 0.0;      // m, air from the lens to cube 1's entrance face
  std::vector<double> gaps;             // m, air after each cube (the last: to the fold)
  double detector_gap = 0.0;            // m, air from the cubes' faces to the detector
  std::string last_fold = "mirror";     // or "prism" (a right-angle glass prism of cube size)
  std::vector<double> split_ratios;     // reflected fraction per cube; empty = equal flux
  std::vector<ChannelKind> kinds;       // per channel; empty = all Fresnel
  // Explicit: any layout as per-channel paths.
  std::vector<ExplicitChannel> channels;

  bool operator==(const SplitterConfig&) const = default;
};

struct RoiOverride {
  int channel = 0;  // 1-based
  int x = 0, y = 0;  // lower-left pixel
  int size = 0;      // pixels (square)

  bool operator==(const RoiOverride&) const = default;
};

struct DetectorConfig {
  double pixel_pitch = 0.0;  // m (required)
  int nx = 0, ny = 0;        // pixels (required)
  double qe = 0.7;
  double read_noise = 2.0;    // electrons RMS
  double full_well = 1e4;     // electrons
  int bit_depth = 12;
  double gain = 1.0;          // electrons per ADU
  double bias = 100.0;        // ADU
  double dark_current = 0.0;  // electrons per pixel per second
  double exposure = 1e-3;     // s
  double roi_margin = 1.5;    // ROI side / largest geometric beam diameter
  std::vector<RoiOverride> rois;

  // Electrons a pixel collects in the dark during one exposure.
  double DarkElectrons() const { return dark_current * exposure; }
  // The top ADU code.
  double MaxAdu() const { return std::ldexp(1.0, bit_depth) - 1.0; }

  bool operator==(const DetectorConfig&) const = default;
};

// The camera that takes the frames in `nlcs acquire`: the simulated one
// (the scene's [detector] through the simulator) or a GenICam / GigE Vision
// camera through Aravis (hw/aravis_camera.h). A real camera reads a window
// of detector.size pixels at (offset_x, offset_y) on its sensor: that window
// is the scene's detector.
struct CameraConfig {
  std::string driver = "simulated";  // or "aravis"
  std::string device;                // Aravis id, serial or address; empty: the only camera found
  std::string pixel_format = "Mono16";  // "Mono8", "Mono12" or "Mono16"
  std::optional<double> exposure;    // s; none: detector.exposure
  std::optional<double> gain;        // the camera's own gain (its unit, often dB); none: as it is
  int offset_x = 0, offset_y = 0;    // pixels: the window's lower-left corner on the sensor

  bool operator==(const CameraConfig&) const = default;
};

struct RetrievalConfig {
  int grid = 256;
  std::optional<double> pitch;  // m; none = the detector pixel pitch
  std::string algorithm = "lbfgs";  // or "gs"
  std::string misfit = "likelihood";  // or "amplitude" (retrieval/solver.h); L-BFGS's: GS replaces amplitudes
  int iterations = 300;
  double stage_tolerance = 0.1;         // RetrievalOptions::stage_tolerance
  double final_stage_tolerance = 1e-3;  // RetrievalOptions::final_stage_tolerance

  bool operator==(const RetrievalConfig&) const = default;
};

// How `nlcs simulate` samples the system (not properties of the sensor).
struct SimulationConfig {
  int pupil_samples = 256;    // samples across the pupil grid (the beam fills ~95 % of it)
  int pixel_oversample = 2;   // detector pixels integrated over m x m sub-samples
  std::uint64_t noise_seed = 1;  // detector noise generator seed

  bool operator==(const SimulationConfig&) const = default;
};

// Per-channel corrections measured by `nlcs calibrate` (all empty = none).
// Each list, when given, has one entry per channel.
struct CalibrationConfig {
  std::vector<double> z_offset;      // m of air added after each channel's path (detector plane error)
  std::vector<double> shift_x, shift_y;  // pixels: the channel's axis on the detector minus the ROI centre
  std::vector<double> rotation;      // rad, image rotation about the channel's axis (measured, not simulated)
  std::vector<double> pixel_scale;   // true over nominal magnification of the channel onto the detector
  std::vector<double> flux;          // measured over nominal flux
  bool Empty() const {
    return z_offset.empty() && shift_x.empty() && shift_y.empty() && rotation.empty() &&
           pixel_scale.empty() && flux.empty();
  }
  // Entry c of a list, or the neutral value when the list is empty.
  static double At(const std::vector<double>& v, size_t c, double neutral) {
    return v.empty() ? neutral : v[c];
  }

  bool operator==(const CalibrationConfig&) const = default;
};

struct DesignConfig {
  double max_scale = 5.0;  // warn when |S| exceeds this
  // Optimiser: target z_eff values (m) and relative tolerance; glasses to try.
  std::vector<double> target_z_eff;
  double target_tolerance = 0.01;
  std::vector<double> glass_choices;
  double min_cube_size = 0.0;  // m; 0 = derived from the largest beam

  bool operator==(const DesignConfig&) const = default;
};

struct Scene {
  std::string name;
  std::string source_path;  // the top-level file it came from
  SourceConfig source;
  TelescopeConfig telescope;
  TurbulenceConfig turbulence;
  RelayConfig relay;
  DmConfig dm;
  LensConfig lens;
  SplitterConfig splitter;
  DetectorConfig detector;
  CameraConfig camera;
  RetrievalConfig retrieval;
  SimulationConfig simulation;
  CalibrationConfig calibration;
  DesignConfig design;

  bool operator==(const Scene&) const = default;
};

}  // namespace nlcs
