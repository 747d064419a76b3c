#include "sensor/sensor.h"

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "optics/aperture.h"
#include "optics/unwrap.h"
#include "scene/detector.h"
#include "scene/pupil.h"

namespace nlcs {
namespace {

std::string Percent(double fraction) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", 100.0 * fraction);
  return text;
}

}  // namespace

// ------------------------------------------------------------------ Sensor

Sensor::Sensor(const Scene& scene)
    : scene_(scene),
      layout_(DeriveLayout(scene)),
      grid_(Grid::Square(scene.retrieval.grid, scene.retrieval.pitch.value_or(scene.detector.pixel_pitch))),
      pupil_(TelescopePupil(scene.telescope, scene.relay.beam_diameter, grid_)),
      mask_(PupilMask(pupil_)),
      dark_(scene.detector.DarkElectrons()),
      saturation_(SaturationElectrons(scene.detector)) {
  const CalibrationConfig& cal = scene.calibration;
  for (size_t c = 0; c < layout_.channels.size(); ++c) {
    const ChannelLayout& ch = layout_.channels[c];
    SensorChannel s;
    s.name = ch.name;
    s.roi = ch.roi;
    s.z_eff = ch.optics.z_eff;
    s.scale = ch.optics.scale;
    s.fraunhofer_distance = ch.optics.fraunhofer_distance;
    s.pixel_pitch = scene.detector.pixel_pitch / CalibrationConfig::At(cal.pixel_scale, c, 1.0);
    s.axis_x = CalibrationConfig::At(cal.shift_x, c, 0.0);
    s.axis_y = CalibrationConfig::At(cal.shift_y, c, 0.0);
    s.rotation = CalibrationConfig::At(cal.rotation, c, 0.0);
    s.expected_share = ch.flux_fraction * CalibrationConfig::At(cal.flux, c, 1.0);
    if (!(s.expected_share > 0.0)) {
      throw InvalidArgument(Concat("channel ", ch.name, ": the scene sends it no light (flux fraction ",
                                   ch.flux_fraction, " x calibration flux ", CalibrationConfig::At(cal.flux, c, 1.0),
                                   "), so its image would be noise and a retrieval from it a wrong answer; "
                                   "give it a share of the light or remove the channel"));
    }
    channels_.push_back(s);
    // The plan of this channel's geometry onto its plane's grid, made once.
    MeasuredChannel m;
    m.name = s.name;
    m.pixel_pitch = s.pixel_pitch;
    m.z_eff = s.z_eff;
    m.scale = s.scale;
    m.fraunhofer_distance = s.fraunhofer_distance;
    m.axis_x = s.axis_x;
    m.axis_y = s.axis_y;
    m.rotation = s.rotation;
    plans_.push_back(std::make_unique<StretchPlan>(s.roi.size, s.roi.size, GeometryOf(m),
                                                   PlaneGrid(m, grid_, wavelength())));
  }
}

Sensor::~Sensor() = default;
Sensor::Sensor(Sensor&&) noexcept = default;
Sensor& Sensor::operator=(Sensor&&) noexcept = default;

RealArray<double> Sensor::Electrons(const RealArray<double>& adu) const {
  return AduToElectrons(adu, scene_.detector.bias, scene_.detector.gain);
}

RealArray<double> Sensor::Electrons(const RealArray<double>& adu, const RealArray<double>& dark_adu) const {
  return AduToElectrons(adu, dark_adu, scene_.detector.gain);
}

std::vector<RealArray<double>> Sensor::CutChannels(const RealArray<double>& frame) const {
  const DetectorConfig& det = scene_.detector;
  if (frame.rows() != det.ny || frame.cols() != det.nx) {
    throw InvalidArgument(Concat("detector frame: ", frame.cols(), "x", frame.rows(), " pixels, the scene's detector ",
                                 det.nx, "x", det.ny));
  }
  std::vector<RealArray<double>> out;
  for (const SensorChannel& ch : channels_) out.push_back(CutRoi(frame, ch.roi));
  return out;
}

std::vector<MeasuredChannel> Sensor::Measure(const std::vector<RealArray<double>>& electrons,
                                             DarkSignal dark) const {
  if (electrons.size() != channels_.size()) {
    throw InvalidArgument(Concat("channel images: ", electrons.size(), " given, the scene has ", channels_.size(),
                                 " channels"));
  }
  const DetectorConfig& det = scene_.detector;
  // Per pixel: read noise, quantisation (gain^2 / 12) and the dark signal's shot noise.
  const double pixel_variance = det.read_noise * det.read_noise + det.gain * det.gain / 12.0 + dark_;
  std::vector<MeasuredChannel> out;
  out.reserve(electrons.size());
  for (size_t c = 0; c < electrons.size(); ++c) {
    const SensorChannel& ch = channels_[c];
    const RealArray<double>& image = electrons[c];
    if (image.rows() != ch.roi.size || image.cols() != ch.roi.size) {
      throw InvalidArgument(Concat("channel ", ch.name, ": image is ", image.cols(), "x", image.rows(),
                                   " pixels, its ROI ", ch.roi.size, "x", ch.roi.size));
    }
    if (!image.allFinite()) {
      throw InvalidArgument(Concat("channel ", ch.name, ": image holds NaN or infinite pixels"));
    }
    MeasuredChannel m;
    m.name = ch.name;
    m.electrons = dark == DarkSignal::kInImages ? RealArray<double>(image - dark_) : image;
    const double signal = m.electrons.sum();
    const double noise = std::sqrt(static_cast<double>(image.size()) * pixel_variance);
    if (!(signal > kNoLightSigmas * noise)) {
      throw InvalidArgument(Concat("channel ", ch.name, ": the image holds no light above the detector noise (",
                                   signal, " e- in all against ", noise, " e- RMS of noise); check that the "
                                   "channel is lit, its ROI and the exposure"));
    }
    m.pixel_pitch = ch.pixel_pitch;
    m.z_eff = ch.z_eff;
    m.scale = ch.scale;
    m.fraunhofer_distance = ch.fraunhofer_distance;
    m.saturation = saturation_;
    m.pixel_variance = pixel_variance;
    m.axis_x = ch.axis_x;
    m.axis_y = ch.axis_y;
    m.rotation = ch.rotation;
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<Plane> Sensor::Stretch(const std::vector<RealArray<double>>& electrons,
                                   std::vector<std::string>* warnings, DarkSignal dark) const {
  const std::vector<MeasuredChannel> measured = Measure(electrons, dark);
  std::vector<Plane> planes;
  planes.reserve(measured.size());
  for (size_t c = 0; c < measured.size(); ++c) planes.push_back(StretchChannel(measured[c], *plans_[c]));
  if (warnings) {
    for (std::string& w : PlaneWarnings(planes)) warnings->push_back(std::move(w));
    // Each channel's share of the measured light against the share the scene expects.
    double measured_total = 0.0, expected_total = 0.0;
    for (size_t c = 0; c < measured.size(); ++c) {
      measured_total += measured[c].electrons.sum();
      expected_total += channels_[c].expected_share;
    }
    for (size_t c = 0; c < measured.size() && measured.size() > 1; ++c) {
      const double share = measured[c].electrons.sum() / measured_total;
      const double expected = channels_[c].expected_share / expected_total;
      const double ratio = share / expected;
      if (ratio > kFluxWarningFactor || ratio < 1.0 / kFluxWarningFactor) {
        warnings->push_back(Concat("channel ", channels_[c].name, ": holds ", Percent(share),
                                   " % of the measured light where the scene expects ", Percent(expected),
                                   " % (flux_fraction x calibration.flux); check its ROI and optics, or "
                                   "calibrate its flux"));
      }
    }
  }
  return planes;
}

std::vector<RealtimeChannel> Sensor::RealtimeChannels() const {
  std::vector<RealtimeChannel> out;
  for (const SensorChannel& ch : channels_) {
    if (!ch.z_eff || !ch.scale) {
      throw InvalidArgument(Concat("channel ", ch.name, ": at focus; the real-time path takes Fresnel planes only"));
    }
    out.push_back({ch.name, ch.roi.size, ch.pixel_pitch, *ch.z_eff, *ch.scale, ch.axis_x, ch.axis_y, ch.rotation});
  }
  return out;
}

// ------------------------------------------------------------------ RealtimeInput

RealtimeInput::RealtimeInput(const Sensor& sensor) : dark_(static_cast<float>(sensor.dark_electrons())) {
  for (const SensorChannel& ch : sensor.channels()) {
    roi_sizes_.push_back(ch.roi.size);
    names_.push_back(ch.name);
    images_.emplace_back(static_cast<size_t>(ch.roi.size) * ch.roi.size);
    pointers_.push_back(images_.back().data());
  }
}

template <typename GetView>
const float* const* RealtimeInput::ConvertViews(size_t num_images, const GetView& image) {
  if (num_images != images_.size()) {
    throw InvalidArgument(Concat("real-time input: ", num_images, " channel images, the scene has ",
                                 images_.size(), " channels"));
  }
  bool finite = true;
  for (size_t c = 0; c < images_.size(); ++c) {
    const auto in = image(c);
    if (in.rows != roi_sizes_[c] || in.cols != roi_sizes_[c]) {
      throw InvalidArgument(Concat("real-time input: channel ", names_[c], ": image is ", in.cols, "x", in.rows,
                                   " pixels, its ROI ", roi_sizes_[c], "x", roi_sizes_[c]));
    }
    float* out = images_[c].data();
    for (Eigen::Index k = 0; k < in.rows * in.cols; ++k) {
      const auto v = in.data[k];
      finite = finite && std::isfinite(v);
      out[k] = static_cast<float>(v) - dark_;
    }
  }
  return finite ? pointers_.data() : nullptr;
}

const float* const* RealtimeInput::Convert(const std::vector<RealArray<double>>& electrons) {
  return ConvertViews(electrons.size(), [&](size_t c) {
    return View<double>{electrons[c].data(), electrons[c].rows(), electrons[c].cols()};
  });
}

const float* const* RealtimeInput::Convert(const std::vector<View<double>>& electrons) {
  return ConvertViews(electrons.size(), [&](size_t c) { return electrons[c]; });
}

const float* const* RealtimeInput::Convert(const std::vector<View<float>>& electrons) {
  return ConvertViews(electrons.size(), [&](size_t c) { return electrons[c]; });
}

// ------------------------------------------------------------------ PhaseSensor

namespace {

void CheckChoice(const char* field, const std::string& value, const auto& choices) {
  std::string list;
  for (const char* c : choices) {
    if (value == c) return;
    list += list.empty() ? Concat("\"", c, "\"") : Concat(" or \"", c, "\"");
  }
  throw InvalidArgument(Concat(field, " = \"", value, "\": must be ", list));
}

}  // namespace

RetrievalOptions SceneRetrievalOptions(const Scene& scene) {
  RetrievalOptions o;
  o.algorithm = scene.retrieval.algorithm;
  // GS replaces amplitudes: the scene's misfit is L-BFGS's.
  o.misfit = o.algorithm == "gs" ? "amplitude" : scene.retrieval.misfit;
  o.iterations = scene.retrieval.iterations;
  o.stage_tolerance = scene.retrieval.stage_tolerance;
  o.final_stage_tolerance = scene.retrieval.final_stage_tolerance;
  return o;
}

void PhaseSensorOptions::Validate() const {
  CheckChoice("retrieve unwrap", unwrap, kUnwrapChoices);
  CheckChoice("retrieve precision", precision, kPrecisionChoices);
  cold.Validate();
  warm.Validate();
}

struct PhaseSensor::Solvers {
  std::unique_ptr<MultiPlaneRetrieval<double>> cold_double, warm_double;
  std::unique_ptr<MultiPlaneRetrieval<float>> cold_float, warm_float;
};

namespace {

// The prepared retrieval of `solver` (made on the first call) on `planes`.
template <typename T>
RetrievalResult RunPrepared(std::unique_ptr<MultiPlaneRetrieval<T>>& solver, const Sensor& sensor,
                            const RetrievalOptions& options, const std::vector<Plane>& planes,
                            const RealArray<double>& start) {
  if (!solver) {
    solver = std::make_unique<MultiPlaneRetrieval<T>>(sensor.grid(), sensor.wavelength(), planes, sensor.pupil(),
                                                      options);
  } else {
    solver->SetMeasurements(planes);
  }
  return solver->Run(start);
}

}  // namespace

PhaseSensor::PhaseSensor(const Scene& scene, PhaseSensorOptions options)
    : sensor_(scene), options_(std::move(options)), solvers_(std::make_unique<Solvers>()) {
  options_.Validate();
}

PhaseSensor::PhaseSensor(const Scene& scene, RetrievalOptions cold, RetrievalOptions warm)
    : PhaseSensor(scene, PhaseSensorOptions{std::move(cold), std::move(warm)}) {}

PhaseSensor::~PhaseSensor() = default;

std::vector<Plane> PhaseSensor::Stretch(const std::vector<RealArray<double>>& electrons,
                                        std::vector<std::string>* warnings, DarkSignal dark) const {
  return sensor_.Stretch(electrons, warnings, dark);
}

SensorPhase PhaseSensor::Retrieve(const std::vector<Plane>& planes, const RealArray<double>& start) {
  const bool warm = start.size() > 0;
  const RetrievalOptions& options = warm ? options_.warm : options_.cold;
  Solvers& s = *solvers_;
  RetrievalResult result =
      options_.precision == "float"
          ? RunPrepared(warm ? s.warm_float : s.cold_float, sensor_, options, planes, start)
          : RunPrepared(warm ? s.warm_double : s.cold_double, sensor_, options, planes, start);
  const RealArray<double>& mask = sensor_.mask();
  SensorPhase out;
  RealArray<double> phase = result.phase;
  if (!result.phase_is_wrapped) {
    out.unwrapper = "none needed (L-BFGS works on the continuous phase)";
  } else if (warm) {
    // A warm-started result is close to its start: unwrap the difference.
    phase = start + WrapPhase(phase - start);
    out.unwrapper = "against the warm start (valid while no sample moves by pi or more)";
  } else if (options_.unwrap == "least-squares") {
    UnwrapSummary unwrap;
    phase = UnwrapLeastSquares(result.phase, mask, {}, &unwrap);
    out.unwrapper = Concat("Ghiglia & Romero 1994 (weighted least squares, ", unwrap.message, ")");
  } else {
    phase = UnwrapReliability(result.phase, mask);
    out.unwrapper = "Herraez et al. 2002 (reliability sorting)";
  }
  out.finite = phase.allFinite() && std::isfinite(result.summary.final_cost);
  const double piston = (phase * mask).sum() / mask.sum();
  out.phase = (phase - piston) * mask;
  out.full = std::move(phase);
  out.raw = std::move(result.phase);
  out.raw_is_wrapped = result.phase_is_wrapped;
  out.amplitude = std::move(result.amplitude);
  out.summary = std::move(result.summary);
  return out;
}

RealArray<double> PhaseSensor::Phase(const std::vector<Plane>& planes, const RealArray<double>& start,
                                     RetrievalSummary* summary, RealArray<double>* full) {
  SensorPhase p = Retrieve(planes, start);
  if (!p.finite) {
    throw Error(Concat("the retrieval gave a non-finite phase or cost (", p.summary.termination,
                       "); nothing is passed on"));
  }
  if (summary) *summary = std::move(p.summary);
  if (full) *full = std::move(p.full);
  return std::move(p.phase);
}

}  // namespace nlcs
