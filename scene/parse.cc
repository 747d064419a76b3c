// Scene files to a Scene: the document (files, includes, overrides) read
// row by row of the schema (scene/schema.cc), then the rules that involve
// several keys, each naming the keys and pointing at the one to change.
#include "scene/parse.h"

#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "scene/detector.h"
#include "scene/internal/document.h"
#include "scene/internal/reader.h"
#include "scene/layout.h"
#include "scene/schema.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;
using scene_internal::Fail;
using scene_internal::Origin;
using scene_internal::OriginOf;
using scene_internal::SceneDocument;
using scene_internal::SceneReader;

Scene ReadScene(SceneReader& r) {
  Scene s;
  for (const KeySpec& spec : SceneSchema()) {
    if (spec.InArrayEntry()) continue;  // read by its array's reader
    if (spec.applies != nullptr && !spec.applies(s)) continue;
    if (spec.read != nullptr) {
      spec.read(r, spec, s);
    } else {
      r.ReadField(spec, s);
    }
  }
  r.Finish();
  return s;
}

// The position of the value of `key` ("detector.roi[2]": element 2 of the
// detector.roi array), else of its section, else the top file's start.
Origin Locate(const SceneDocument& doc, const std::string& key) {
  const size_t bracket = key.find('[');
  const std::string base = key.substr(0, bracket);
  auto it = doc.leaves.find(base);
  if (it != doc.leaves.end()) {
    if (bracket != std::string::npos) {
      const int index = std::atoi(key.c_str() + bracket + 1) - 1;
      if (const auto* a = it->second.node->as_array(); a && index >= 0 && index < int(a->size())) {
        return OriginOf((*a)[index], it->second.origin.file);
      }
    }
    return it->second.origin;
  }
  const std::string section = base.substr(0, base.rfind('.'));
  if (auto s = doc.sections.find(section); s != doc.sections.end()) return s->second;
  if (auto s = doc.sections.find(base.substr(0, base.find('.'))); s != doc.sections.end())
    return s->second;
  return Origin{doc.top_file, 1, 1};
}

// The first of `keys` the files (or --set) give, for a rule that involves them all.
std::string Given(const SceneDocument& doc, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    if (doc.leaves.count(k)) return k;
  }
  return *keys.begin();
}

std::string Q(double v, Dimension d) { return DocQuantity(v, d); }

// ----------------------------------------------- rules involving several keys

// Enough of the pupil stays open: the simulator divides by the pupil's power.
void CheckTelescope(const SceneDocument& doc, const Scene& s) {
  const TelescopeConfig& t = s.telescope;
  const double eps = t.central_obstruction;
  // Vanes from the obstruction to the rim, counted as rectangles (overlaps ignored).
  const double vanes = t.num_spiders * t.spider_width * 0.5 * t.diameter * (1.0 - eps);
  const double open = 1.0 - eps * eps - vanes / (M_PI * 0.25 * t.diameter * t.diameter);
  if (open < 0.1) {
    const std::string key = Given(
        doc, {"telescope.spider_width", "telescope.spiders", "telescope.central_obstruction"});
    Fail(Locate(doc, key),
         Concat("telescope.central_obstruction = ", eps, ", telescope.spiders = ", t.num_spiders,
                " and telescope.spider_width = ", Q(t.spider_width, Dimension::kLength), " leave ",
                std::max(0.0, open) * 100, " % of the ", Q(t.diameter, Dimension::kLength),
                " pupil open; at least 10 % must be: thinner or fewer spiders, or a smaller "
                "obstruction"));
  }
}

// The frozen-flow screen: sampled finely enough, and moving no further than
// the simulator can follow (2^40 samples over its largest run of 10^6 frames).
void CheckTurbulence(const SceneDocument& doc, const Scene& s) {
  const TurbulenceConfig& t = s.turbulence;
  if (!t.enabled) return;
  // The screen's sample, in the telescope pupil (sim/system.cc): D / (pupil_samples - 4).
  const double pitch = s.telescope.diameter / (s.simulation.pupil_samples - 4);
  const double r0 = t.r0 * std::pow(s.source.wavelength / t.r0_wavelength, 1.2);
  if (r0 < 2.0 * pitch) {
    Fail(Locate(doc, Given(doc, {"turbulence.r0", "simulation.pupil_samples"})),
         Concat("turbulence.r0 = ", Q(t.r0, Dimension::kLength), " at ",
                Q(t.r0_wavelength, Dimension::kLength), " is ", Q(r0, Dimension::kLength),
                " at the ", Q(s.source.wavelength, Dimension::kLength),
                " source: less than 2 samples of the ", Q(pitch, Dimension::kLength),
                " phase screen (telescope.diameter / "
                "(simulation.pupil_samples - 4)); raise r0 or simulation.pupil_samples"));
  }
  constexpr double kMaxStep = 1099511627776.0 / 1e6;  // samples per frame
  const double step = t.wind_speed / t.frame_rate / pitch;
  if (step > kMaxStep) {
    Fail(Locate(doc, Given(doc, {"turbulence.wind_speed", "turbulence.frame_rate"})),
         Concat("turbulence.wind_speed / turbulence.frame_rate moves the screen ", step,
                " samples per frame; at most ", kMaxStep,
                " (2^40 samples over 10^6 frames): a slower "
                "wind or a higher frame rate"));
  }
}

void CheckDm(const SceneDocument& doc, const Scene& s) {
  if (!s.dm.enabled) return;
  if (s.dm.driver == "plugin" && s.dm.plugin.empty()) {
    Fail(Locate(doc, "dm.driver"),
         "dm.driver = \"plugin\" needs dm.plugin, the plugin's shared library (e.g. dm.plugin = "
         "\"plugins/libmydm.so\", docs/dm-plugin.md)");
  }
  if (s.dm.driver != "plugin") {
    for (const char* key : {"dm.plugin", "dm.plugin_settings"}) {
      const bool given = key == std::string("dm.plugin") ? !s.dm.plugin.empty() : !s.dm.plugin_settings.empty();
      if (given) {
        Fail(Locate(doc, doc.leaves.count(key) ? key : Concat(key, ".", s.dm.plugin_settings.begin()->first)),
             Concat(key, " is used only with dm.driver = \"plugin\" (dm.driver is \"", s.dm.driver,
                    "\"); set dm.driver = \"plugin\" or remove ", key));
      }
    }
  }
  const int active = DmActiveActuatorCount(s.dm);
  for (size_t i = 0; i < s.dm.dead_actuators.size(); ++i) {
    if (s.dm.dead_actuators[i] >= active) {
      Fail(Locate(doc, Concat("dm.dead_actuators[", i + 1, "]")),
           Concat("dm.dead_actuators[", i + 1, "] = ", s.dm.dead_actuators[i],
                  ": must be below the ", active,
                  " active actuators of dm.actuators = ", s.dm.actuators_across,
                  " with dm.mask = \"", s.dm.mask, "\" (indices in the active list, row-major)"));
    }
  }
}


// The ADC leaves room for a signal between the dark level and saturation.
void CheckDetector(const SceneDocument& doc, const Scene& s) {
  const DetectorConfig& d = s.detector;
  if (d.bias >= d.MaxAdu()) {
    Fail(Locate(doc, Given(doc, {"detector.bias", "detector.bit_depth"})),
         Concat("detector.bias = ", d.bias, " ADU: must be below the top code ", d.MaxAdu(),
                " of detector.bit_depth = ", d.bit_depth, " (2^bit_depth - 1)"));
  }
  const double dark = d.DarkElectrons();
  if (dark >= d.full_well) {
    Fail(Locate(doc, Given(doc, {"detector.dark_current", "detector.exposure"})),
         Concat("detector.dark_current x detector.exposure = ", dark,
                " electrons: must be below "
                "detector.full_well = ",
                d.full_well, " (the dark signal alone would saturate)"));
  }
  const double range = SignalRangeElectrons(d);
  if (range < std::max(2.0 * d.gain, 10.0)) {
    Fail(Locate(doc, Given(doc, {"detector.gain", "detector.full_well", "detector.bias"})),
         Concat("detector: from the dark level (", dark,
                " e-) to saturation (the smaller of "
                "detector.full_well = ",
                d.full_well, " e- and (2^bit_depth - 1 - bias) x gain = ",
                (d.MaxAdu() - d.bias) * d.gain, " e-) is ", range,
                " e-, less than 2 ADU of "
                "detector.gain = ",
                d.gain, " e-/ADU or 10 electrons: no signal can be measured"));
  }
  if (d.read_noise >= range) {
    Fail(Locate(doc, "detector.read_noise"),
         Concat("detector.read_noise = ", d.read_noise, " e-: must be below the ", range,
                " e- from the dark level to saturation, or the noise hides any signal"));
  }
}

// Each channel collects light, and not so much that its beam saturates.
void CheckFlux(const SceneDocument& doc, const Scene& s, const SensorLayout& layout) {
  const DetectorConfig& d = s.detector;
  const double range = SignalRangeElectrons(d);
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    const ChannelLayout& ch = layout.channels[c];
    const double electrons = s.source.photons_per_frame * ch.flux_fraction * d.qe *
                             CalibrationConfig::At(s.calibration.flux, c, 1.0);
    const std::string key = Given(doc, {"source.photons_per_frame", "detector.qe"});
    if (electrons < 1.0) {
      Fail(Locate(doc, key),
           Concat("channel ", c + 1, " (", ch.name, ") collects ", electrons,
                  " electrons per frame "
                  "(source.photons_per_frame x its flux fraction ",
                  ch.flux_fraction,
                  " x detector.qe); "
                  "it needs at least 1: more light, or a larger share of it for this channel"));
    }
    // Ten times the range on average: even the dark fringes of a Fresnel
    // pattern saturate, and the retrieval would find no unsaturated pixel.
    const double pixels = std::max(1.0, 0.25 * M_PI * ch.beam_pixels * ch.beam_pixels);
    const double mean = electrons / pixels;
    if (mean >= 10.0 * range) {
      Fail(Locate(doc, key),
           Concat("channel ", c + 1, " (", ch.name, ") saturates: ", std::round(mean),
                  " electrons "
                  "per pixel on average over its ",
                  std::round(pixels),
                  "-pixel beam, more than 10x "
                  "the ",
                  range,
                  " e- the detector holds above its dark level; lower "
                  "source.photons_per_frame"));
    }
  }
}

// The retrieval grid (free-space frame = relay pupil) holds the beam with
// room to diffract, and samples it.
void CheckRetrieval(const SceneDocument& doc, const Scene& s) {
  const double pitch = s.retrieval.pitch.value_or(s.detector.pixel_pitch);
  const double extent = s.retrieval.grid * pitch;
  const std::string key =
      doc.leaves.count("retrieval.pitch") ? "retrieval.pitch" : "retrieval.grid";
  if (extent < 1.5 * s.relay.beam_diameter) {
    Fail(Locate(doc, key),
         Concat("the retrieval grid spans ", s.retrieval.grid, " x ", pitch * 1e6,
                " um = ", extent * 1e3, " mm, less than 1.5x the ", s.relay.beam_diameter * 1e3,
                " mm beam; raise retrieval.pitch (e.g. \"16 um\") or retrieval.grid"));
  }
  if (s.relay.beam_diameter < 8.0 * pitch) {
    Fail(Locate(doc, s.retrieval.pitch ? "retrieval.pitch" : "detector.pixel_pitch"),
         Concat("the ", s.relay.beam_diameter * 1e3, " mm beam spans ",
                s.relay.beam_diameter / pitch, " samples of the ", pitch * 1e6,
                " um retrieval pitch; it needs at least 8: a finer "
                "retrieval.pitch"));
  }
}

// A measured channel axis stays inside its ROI.
void CheckCalibration(const SceneDocument& doc, const Scene& s, const SensorLayout& layout) {
  const CalibrationConfig& c = s.calibration;
  for (const auto& [key, list] :
       {std::pair{"calibration.shift_x", &c.shift_x}, {"calibration.shift_y", &c.shift_y}}) {
    for (size_t i = 0; i < list->size(); ++i) {
      const double half = 0.5 * layout.channels[i].roi.size;
      if (std::abs((*list)[i]) > half) {
        Fail(Locate(doc, Concat(key, "[", i + 1, "]")),
             Concat(key, "[", i + 1, "] = ", (*list)[i], " pixels puts channel ", i + 1,
                    "'s axis outside its ", layout.channels[i].roi.size, "-pixel ROI (at most ",
                    half, " from its centre); re-measure it, or move the ROI with detector.roi"));
      }
    }
  }
}

Scene Finalise(SceneDocument& doc, const std::vector<std::string>& overrides, RoiRule rois) {
  for (const std::string& o : overrides) doc.ApplyOverride(o);
  SceneReader reader(doc);
  Scene scene = ReadScene(reader);
  scene.source_path = doc.top_file;
  if (scene.name.empty()) scene.name = fs::path(doc.top_file).stem().string();
  CheckTelescope(doc, scene);
  CheckTurbulence(doc, scene);
  CheckDm(doc, scene);
  CheckDetector(doc, scene);
  CheckRetrieval(doc, scene);
  SensorLayout layout;
  try {
    layout = DeriveLayout(scene);
  } catch (const LayoutError& e) {
    Fail(Locate(doc, e.key()), e.what());
  }
  if (rois == RoiRule::kMustFit && !layout.roi_problems.empty()) {
    Fail(Locate(doc, "detector.size"),
         Concat(layout.roi_problems.front(),
                "; give the channels room (a larger detector.size, a smaller "
                "detector.roi_margin, or places of their own in detector.roi); `nlcs design` shows "
                "the layout"));
  }
  CheckCalibration(doc, scene, layout);
  // Like the ROIs, the light on the chip matters to the commands that image
  // onto it; `nlcs design` shows the layout of any flux.
  if (rois == RoiRule::kMustFit) CheckFlux(doc, scene, layout);
  return scene;
}

}  // namespace

Scene LoadScene(const std::string& path, const std::vector<std::string>& overrides, RoiRule rois) {
  SceneDocument doc;
  doc.LoadFile(path);
  return Finalise(doc, overrides, rois);
}

Scene ParseSceneText(std::string_view text, const std::string& origin,
                     const std::vector<std::string>& overrides,
                     const std::optional<std::string>& include_dir, RoiRule rois) {
  SceneDocument doc;
  doc.LoadText(text, origin, include_dir);
  return Finalise(doc, overrides, rois);
}

}  // namespace nlcs
