// The sensor: THE measurement model, built once from a scene and used by
// every consumer of channel images (`nlcs retrieve` / `nlcs run`, the
// interaction matrices, the closed loop's sensors, the real-time path).
//
// One frame through it:
//   detector counts (ADU) --AduToElectrons (bias, gain), or a dark frame--
//   -> electrons above bias; a whole frame is cut at each channel's ROI
//      (CutRoi; the optical axis meets an ROI at the centre of its pixel
//      (n/2, n/2), n/2 integer division)
//   -> minus the dark signal (DetectorConfig::DarkElectrons); pixels at or
//      above SaturationElectrons, or not finite, carry no information
//   -> each channel's calibrated geometry ([calibration], docs/calibration.md):
//      the optical axis at ROI pixel (n/2 + shift_x, n/2 + shift_y), pixels of
//      pitch / pixel_scale, the image turned back by `rotation`; z_eff and S
//      from the layout (z_offset and the focal length enter there)
//   -> stretched by S onto the retrieval grid, flux-conserving
//      (retrieval/stretch.h; one StretchPlan per channel, made here once)
//   -> multi-plane retrieval (retrieval/solver.h or realtime.h) against the
//      pupil TelescopePupil (scene/pupil.h) on the retrieval grid
//   -> unwrapped; piston removed inside PupilMask (optics/aperture.h).
// `flux` of [calibration] does not enter the planes (each is normalised to
// unit power); it enters the expected share of the light each channel
// should hold (flux_fraction x flux), which Stretch checks against the
// measured images.
//
// The sensor never passes on a NaN: images with non-finite pixels are
// refused (Measure) or reported (RealtimeInput::Convert returns false), and
// a non-finite retrieval result is reported as such (SensorPhase::finite).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "optics/grid.h"
#include "retrieval/realtime.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

// One channel as the sensor reads it: the layout's optics with the scene's
// calibrated geometry.
struct SensorChannel {
  std::string name;
  Roi roi;                           // on the detector
  std::optional<double> z_eff;       // m; none at focus
  std::optional<double> scale;       // S; none at focus
  double fraunhofer_distance = 0.0;  // B (m), used at focus
  double pixel_pitch = 0.0;          // m: detector pitch / calibrated pixel_scale
  double axis_x = 0.0, axis_y = 0.0; // pixels: calibrated shift_x, shift_y
  double rotation = 0.0;             // rad: calibrated rotation
  // The fraction of the source's light the scene sends to this channel:
  // flux_fraction x calibrated flux (> 0).
  double expected_share = 0.0;
};

// Whether channel images still hold the detector's mean dark signal
// (electrons above bias: camera frames, datasets, pokes) or have had it
// removed (a dark frame subtracted).
enum class DarkSignal { kInImages, kRemoved };

// A measured channel whose light falls below this many standard deviations
// of its pixels' summed noise (read, quantisation and dark shot noise) holds
// no usable signal: Measure refuses it.
inline constexpr double kNoLightSigmas = 5.0;
// A channel whose measured share of the light, relative to the other
// channels', is off its expected share by more than this factor (either
// way) draws a warning (Stretch).
inline constexpr double kFluxWarningFactor = 2.0;

class Sensor {
 public:
  // Derives the layout, the calibrated channels, the retrieval grid
  // (retrieval.grid samples at retrieval.pitch, or the detector pixel
  // pitch), the pupil and its mask, and one stretch plan per channel.
  // Throws SceneError / LayoutError for an impossible layout, and
  // InvalidArgument naming the channel for one the scene sends no light
  // (flux_fraction x calibration flux = 0): its image would be noise, and a
  // retrieval from it a wrong answer.
  explicit Sensor(const Scene& scene);
  ~Sensor();
  Sensor(Sensor&&) noexcept;
  Sensor& operator=(Sensor&&) noexcept;

  const Scene& scene() const { return scene_; }
  const SensorLayout& layout() const { return layout_; }
  const std::vector<SensorChannel>& channels() const { return channels_; }
  const Grid& grid() const { return grid_; }                    // the retrieval grid
  double wavelength() const { return scene_.source.wavelength; }  // m
  const RealArray<double>& pupil() const { return pupil_; }     // amplitude on grid()
  const RealArray<double>& mask() const { return mask_; }       // PupilMask(pupil())
  double dark_electrons() const { return dark_; }               // e- per pixel per exposure
  double saturation() const { return saturation_; }             // e- above dark

  // ADU -> electrons above bias (the scene's bias and gain), or above the
  // dark frame `dark_adu` (same shape) when one is given.
  RealArray<double> Electrons(const RealArray<double>& adu) const;
  RealArray<double> Electrons(const RealArray<double>& adu, const RealArray<double>& dark_adu) const;
  // A whole detector frame (ny x nx, any zero level) -> each channel's ROI
  // image, in the layout's channel order (off-chip pixels 0). Throws
  // InvalidArgument for a frame of another shape than the detector's.
  std::vector<RealArray<double>> CutChannels(const RealArray<double>& frame) const;

  // Channel images (one per channel, ROI-sized, electrons) -> what the
  // stretch takes: the dark signal removed (unless `dark` says it is), the
  // calibrated geometry and the saturation level attached. Throws
  // InvalidArgument naming the channel for a wrong count or size, a
  // non-finite pixel, or an image holding no light above the noise
  // (kNoLightSigmas).
  std::vector<MeasuredChannel> Measure(const std::vector<RealArray<double>>& electrons,
                                       DarkSignal dark = DarkSignal::kInImages) const;
  // Measure, then each channel onto the retrieval grid with its prepared
  // plan (StretchChannel). Appends to `warnings` (if given) PlaneWarnings
  // and a line per channel whose share of the light is off its expected
  // share by more than kFluxWarningFactor. Throws as Measure and
  // StretchChannel do.
  std::vector<Plane> Stretch(const std::vector<RealArray<double>>& electrons,
                             std::vector<std::string>* warnings = nullptr,
                             DarkSignal dark = DarkSignal::kInImages) const;

  // The channels as the real-time path (retrieval/realtime.h) reads them.
  // Throws InvalidArgument naming a channel at focus.
  std::vector<RealtimeChannel> RealtimeChannels() const;

 private:
  Scene scene_;
  SensorLayout layout_;
  std::vector<SensorChannel> channels_;
  Grid grid_;
  RealArray<double> pupil_, mask_;
  double dark_ = 0.0, saturation_ = 0.0;
  std::vector<std::unique_ptr<StretchPlan>> plans_;  // per channel, onto its PlaneGrid
};

// Channel images (double electrons above bias, one per channel) -> the
// real-time path's float images above dark, into buffers made once, so a
// frame allocates nothing.
class RealtimeInput {
 public:
  explicit RealtimeInput(const Sensor& sensor);
  // Returns the images (channel order) for RealtimeRetrieval::Reconstruct,
  // or nullptr if a pixel is not finite (nothing is passed on). Throws
  // InvalidArgument for a wrong channel count or ROI size.
  const float* const* Convert(const std::vector<RealArray<double>>& electrons);
  // The same from images held elsewhere (a NumPy array's buffer): one
  // row-major rows x cols view per channel, double or float.
  template <typename T>
  struct View {
    const T* data = nullptr;
    Eigen::Index rows = 0, cols = 0;
  };
  const float* const* Convert(const std::vector<View<double>>& electrons);
  const float* const* Convert(const std::vector<View<float>>& electrons);

 private:
  // Convert's one body: `image(c)` gives channel c's View.
  template <typename GetView>
  const float* const* ConvertViews(size_t num_images, const GetView& image);
  float dark_;
  std::vector<int> roi_sizes_;
  std::vector<std::string> names_;
  std::vector<std::vector<float>> images_;
  std::vector<const float*> pointers_;
};

// The accepted values of PhaseSensorOptions::precision and ::unwrap.
inline constexpr const char* kPrecisionChoices[] = {"double", "float"};
inline constexpr const char* kUnwrapChoices[] = {"reliability", "least-squares"};

// A cold retrieval as the scene's [retrieval] table sets it (algorithm,
// misfit, iterations, stage tolerances; GS always on the amplitude misfit);
// the rest at RetrievalOptions' defaults.
RetrievalOptions SceneRetrievalOptions(const Scene& scene);

// How PhaseSensor turns planes into a pupil phase.
struct PhaseSensorOptions {
  RetrievalOptions cold;  // a retrieval from flat
  RetrievalOptions warm;  // a retrieval from a start (the previous frame's, the flat's solution)
  std::string precision = "double";    // solver arithmetic: "double" or "float"
  // A cold GS phase (wrapped) is unwrapped by "reliability" sorting
  // (Herraez et al. 2002) or "least-squares" (weighted DCT/CG, Ghiglia &
  // Romero 1994); a warm one against its start; L-BFGS's needs neither.
  std::string unwrap = "reliability";
  // Throws InvalidArgument naming the field, its value and the choices:
  // 'retrieve precision = "half": must be "double" or "float"'.
  void Validate() const;
};

// One pupil phase from the sensor.
struct SensorPhase {
  // rad on the grid: unwrapped, piston removed inside the mask, 0 outside.
  RealArray<double> phase;
  // rad: unwrapped on the whole grid, piston kept (a warm start for the next call).
  RealArray<double> full;
  // The solver's own phase: wrapped to (-pi, pi] for GS, continuous for L-BFGS.
  RealArray<double> raw;
  bool raw_is_wrapped = true;
  RealArray<double> amplitude;  // at the pupil
  std::string unwrapper;        // how `phase` was unwrapped, in words
  RetrievalSummary summary;
  // False if the retrieval gave a non-finite phase or cost (then do not use it).
  bool finite = true;
};

// The sensor with prepared retrievals: channel images -> planes -> pupil
// phase, with plans and transfer functions built once (on the first call)
// and reused for every later frame or poke.
class PhaseSensor {
 public:
  PhaseSensor(const Scene& scene, PhaseSensorOptions options);
  // Double precision, reliability unwrapping.
  PhaseSensor(const Scene& scene, RetrievalOptions cold, RetrievalOptions warm);
  ~PhaseSensor();

  const Sensor& sensor() const { return sensor_; }
  const Grid& grid() const { return sensor_.grid(); }
  const SensorLayout& layout() const { return sensor_.layout(); }
  const RealArray<double>& pupil() const { return sensor_.pupil(); }  // amplitude on grid()
  const RealArray<double>& mask() const { return sensor_.mask(); }    // PupilMask(pupil())
  const PhaseSensorOptions& options() const { return options_; }

  // Sensor::Stretch.
  std::vector<Plane> Stretch(const std::vector<RealArray<double>>& electrons,
                             std::vector<std::string>* warnings = nullptr,
                             DarkSignal dark = DarkSignal::kInImages) const;
  // The pupil phase of `planes` (as Stretch gives them) from `start` (rad on
  // grid(), unwrapped; empty = flat, the cold options; else the warm ones).
  SensorPhase Retrieve(const std::vector<Plane>& planes, const RealArray<double>& start = {});
  // Retrieve's `phase`; `summary` and `full`, if given, receive the rest.
  // Throws Error if the retrieval gave a non-finite phase.
  RealArray<double> Phase(const std::vector<Plane>& planes, const RealArray<double>& start = {},
                          RetrievalSummary* summary = nullptr, RealArray<double>* full = nullptr);

 private:
  struct Solvers;
  Sensor sensor_;
  PhaseSensorOptions options_;
  std::unique_ptr<Solvers> solvers_;
};

}  // namespace nlcs
