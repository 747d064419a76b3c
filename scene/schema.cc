// The scene schema table (scene/schema.h) and the readers and writers of
// its compound keys.
#include "scene/schema.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include "core/error.h"
#include "core/format.h"
#include "scene/internal/reader.h"

namespace nlcs {
namespace {

using scene_internal::AsArray;
using scene_internal::AsBool;
using scene_internal::AsChoice;
using scene_internal::AsString;
using scene_internal::Element;
using scene_internal::Fail;
using scene_internal::Located;
using scene_internal::ReadInteger;
using scene_internal::ReadQuantity;
using scene_internal::ReadQuantityList;
using scene_internal::SceneReader;
using scene_internal::TableReader;
using scene_internal::TomlWriter;
using D = Dimension;
using V = ValueType;
using P = Presence;

// The Scene field a simple key reads into and writes from.
#define NLCS_FIELD(member) FieldRef(+[](Scene & s) -> auto& { return s.member; })

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

bool IsCascade(const Scene& s) { return s.splitter.layout == SplitterConfig::Layout::kCascade; }
bool IsExplicit(const Scene& s) { return !IsCascade(s); }

// Keys read by another key's reader (named in the row's doc) or by the document.
void ReadNothing(SceneReader&, const KeySpec&, Scene&) {}
void WriteNothing(TomlWriter&, const KeySpec&, const Scene&) {}

// ------------------------------------------------------------ the top level

void ReadInclude(SceneReader& r, const KeySpec& spec, Scene&) {
  // Includes are composed by the document (scene/internal/document.cc); the
  // reader only knows the key, for suggestions.
  r.Get(std::string(spec.key));
}

// ------------------------------------------------------------------- the DM

void ReadShape(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) return;
  const toml::array& a = AsArray(*v, spec.size.min, spec.size.max);
  for (size_t i = 0; i < a.size(); ++i) {
    TableReader t(Element(*v, a, i), "dm.shape[]");
    ZernikeTerm term;
    term.noll = static_cast<int>(ReadInteger(t.Require("noll"), t.Spec("noll")));
    term.pv_waves = ReadQuantity(t.Require("pv_waves"), t.Spec("pv_waves"));
    t.Finish();
    s.dm.shape.push_back(term);
  }
}

void WriteShape(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  w.Value(spec, TomlWriter::List(s.dm.shape, [](const ZernikeTerm& z) {
            return TomlWriter::Inline(
                {{"noll", Concat(z.noll)},
                 {"pv_waves", TomlWriter::Quantity(z.pv_waves, D::kDimensionless)}});
          }));
}

void ReadShift(SceneReader& r, const KeySpec& spec, Scene& s) {
  if (const auto v = r.Get(std::string(spec.key))) {
    const std::vector<double> xy = ReadQuantityList(*v, spec, 2);
    s.dm.registration.shift_x = xy[0];
    s.dm.registration.shift_y = xy[1];
  }
}

void WriteShift(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  w.Value(spec, TomlWriter::List(
                    std::vector<double>{s.dm.registration.shift_x, s.dm.registration.shift_y},
                    [](double x) { return TomlWriter::Quantity(x, D::kDimensionless); }));
}

// dm.plugin: a path resolves like an include, relative to the folder of the
// file that holds it (or, from --set, to the working directory), and is kept
// absolute, so that the resolved scene a run records names the same file.
void ReadPlugin(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) return;
  const std::string text = AsString(*v);
  if (text.empty()) v->Reject("must name the plugin's shared library (e.g. \"plugins/libmydm.so\")");
  std::filesystem::path path(text);
  if (path.is_relative()) {
    if (v->origin.from_override) {
      path = std::filesystem::absolute(path);
    } else if (const auto folder = r.doc().folders.find(v->origin.file);
               folder != r.doc().folders.end()) {
      path = std::filesystem::absolute(std::filesystem::path(folder->second) / path);
    } else {
      v->Reject(Concat("a relative path in a scene read from ", v->origin.file,
                       " has no folder to resolve against; give an absolute path"));
    }
  }
  s.dm.plugin = path.lexically_normal().string();
}

void WritePlugin(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  if (!s.dm.plugin.empty()) w.Value(spec, TomlWriter::String(s.dm.plugin));
}

// dm.plugin_settings: any keys (the plugin's own), each a string, number or
// boolean, kept as text: what the plugin's open call receives.
void ReadPluginSettings(SceneReader& r, const KeySpec& spec, Scene& s) {
  const std::string prefix = Concat(spec.key, ".");
  std::vector<std::string> keys;
  for (const auto& [key, _] : r.doc().leaves) {
    if (key.rfind(prefix, 0) == 0) keys.push_back(key);
  }
  if (const auto v = r.Get(std::string(spec.key))) {
    v->Reject("must be a table of the plugin's settings, e.g. {serial = \"BAX123\", timeout_ms = 100}");
  }
  if (keys.size() > spec.size.max) {
    Fail(r.doc().leaves.at(keys[spec.size.max]).key_origin,
         Concat(spec.key, " holds more than ", spec.size.max, " settings"));
  }
  for (const std::string& key : keys) {
    const Located v = *r.Get(key);
    std::string text;
    if (const auto* str = v.node->as_string()) {
      text = str->get();
    } else if (const auto* i = v.node->as_integer()) {
      text = Concat(i->get());
    } else if (const auto* f = v.node->as_floating_point()) {
      char buffer[32];
      std::snprintf(buffer, sizeof buffer, "%.17g", f->get());
      text = buffer;
    } else if (const auto* b = v.node->as_boolean()) {
      text = b->get() ? "true" : "false";
    } else {
      v.Reject("a plugin setting is a string, a number or a boolean");
    }
    s.dm.plugin_settings[key.substr(prefix.size())] = text;
  }
}

void WritePluginSettings(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  if (s.dm.plugin_settings.empty()) return;
  TomlWriter::Entry entry;
  for (const auto& [key, value] : s.dm.plugin_settings) {
    // A dotted key (from a nested table) is written quoted: one key again.
    const bool bare = !key.empty() && key.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                                                            "0123456789_-") == std::string::npos;
    entry.emplace_back(bare ? key : TomlWriter::String(key), TomlWriter::String(value));
  }
  w.Value(spec, TomlWriter::Inline(entry));
}

// ------------------------------------------------------------ path segments

// {air = L} | {glass = t, index = n} | {thin_lens = f} | {mirror = R}
PathSegment ReadSegment(const Located& v) {
  TableReader t(v, "path[]");
  const std::optional<Located> air = t.Get("air"), glass = t.Get("glass"), index = t.Get("index"),
                               lens = t.Get("thin_lens"), mirror = t.Get("mirror");
  t.Finish();  // a misspelt key is reported as such, with a suggestion
  if ((air ? 1 : 0) + (glass ? 1 : 0) + (lens ? 1 : 0) + (mirror ? 1 : 0) != 1) {
    v.Reject(
        "a path segment has exactly one of air, glass, thin_lens, mirror (e.g. {air = "
        "\"50 mm\"} or {glass = \"20 mm\", index = 1.5168})");
  }
  PathSegment seg;
  if (air) {
    seg.kind = PathSegment::Kind::kAir;
    seg.length = ReadQuantity(*air, t.Spec("air"));
  } else if (glass) {
    seg.kind = PathSegment::Kind::kGlass;
    seg.length = ReadQuantity(*glass, t.Spec("glass"));
  } else if (lens) {
    seg.kind = PathSegment::Kind::kThinLens;
    seg.focal_length = ReadQuantity(*lens, t.Spec("thin_lens"));
    if (std::abs(seg.focal_length) < kMinFocalLength) {
      lens->Reject(Concat("|f| must be >= ", DocQuantity(kMinFocalLength, D::kLength), " (",
                          FormatQuantity(kMinFocalLength, D::kLength), ")"));
    }
  } else {
    seg.kind = PathSegment::Kind::kMirror;
    seg.radius = ReadQuantity(*mirror, t.Spec("mirror"));  // 0 = flat
    if (seg.radius != 0.0 && std::abs(seg.radius) < 2.0 * kMinFocalLength) {
      mirror->Reject(
          Concat("|R| must be 0 (flat) or >= ", DocQuantity(2.0 * kMinFocalLength, D::kLength),
                 " (", FormatQuantity(2.0 * kMinFocalLength, D::kLength), ")"));
    }
  }
  if (index) {
    if (seg.kind != PathSegment::Kind::kGlass) index->Reject("index belongs to a glass segment");
    seg.index = ReadQuantity(*index, t.Spec("index"));
  } else if (seg.kind == PathSegment::Kind::kGlass) {
    t.Require("index");
  }
  return seg;
}

std::vector<PathSegment> ReadPath(const Located& v, const KeySpec& spec) {
  const toml::array& a = AsArray(v, spec.size.min, spec.size.max);
  std::vector<PathSegment> path;
  for (size_t i = 0; i < a.size(); ++i) path.push_back(ReadSegment(Element(v, a, i)));
  return path;
}

std::string SegmentText(const PathSegment& s) {
  const auto q = [](double v) { return TomlWriter::Quantity(v, D::kLength); };
  switch (s.kind) {
    case PathSegment::Kind::kAir:
      return TomlWriter::Inline({{"air", q(s.length)}});
    case PathSegment::Kind::kGlass:
      return TomlWriter::Inline(
          {{"glass", q(s.length)}, {"index", TomlWriter::Quantity(s.index, D::kDimensionless)}});
    case PathSegment::Kind::kThinLens:
      return TomlWriter::Inline({{"thin_lens", q(s.focal_length)}});
    case PathSegment::Kind::kMirror:
      return TomlWriter::Inline({{"mirror", q(s.radius)}});
  }
  return "{}";
}

std::string PathText(const std::vector<PathSegment>& path) {
  return TomlWriter::List(path, SegmentText);
}

// --------------------------------------------------------------------- lens

void ReadElements(SceneReader& r, const KeySpec& spec, Scene& s) {
  if (const auto v = r.Get(std::string(spec.key))) s.lens.elements = ReadPath(*v, spec);
}

void WriteElements(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  if (!s.lens.elements.empty()) w.Value(spec, PathText(s.lens.elements));
}

// lens.none, and the rule of the [lens] table: exactly one of its three keys.
void ReadLensNone(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  const bool none = v && AsBool(*v);
  const int given =
      (s.lens.focal_length ? 1 : 0) + (s.lens.elements.empty() ? 0 : 1) + (none ? 1 : 0);
  if (given != 1) {
    Fail(r.SectionOrigin("lens"),
         "[lens] needs exactly one of focal_length (a thin lens at the pupil), "
         "elements (a general relay) or none = true (free space)");
  }
}

void WriteLensNone(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  if (!s.lens.focal_length && s.lens.elements.empty()) w.Value(spec, "true");
}

// ----------------------------------------------------------------- splitter

ChannelKind ReadKind(const Located& v, const KeySpec& spec) {
  return AsChoice(v, spec.choices) == "focal" ? ChannelKind::kFocal : ChannelKind::kFresnel;
}
std::string KindText(ChannelKind k) {
  return k == ChannelKind::kFocal ? "\"focal\"" : "\"fresnel\"";
}

void ReadLayout(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) r.Missing(spec);
  s.splitter.layout = AsChoice(*v, spec.choices) == "cascade" ? SplitterConfig::Layout::kCascade
                                                              : SplitterConfig::Layout::kExplicit;
}

void WriteLayout(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  w.Value(spec, IsCascade(s) ? "\"cascade\"" : "\"explicit\"");
}

// cube_size (one edge for every cube) or cube_sizes (one per cube).
void ReadCubeSizes(SceneReader& r, const KeySpec& spec, Scene& s) {
  const KeySpec& many_spec = SchemaKey("splitter.cube_sizes");
  const auto one = r.Get(std::string(spec.key));
  const auto many = r.Get(std::string(many_spec.key));
  const size_t cubes = static_cast<size_t>(s.splitter.num_channels - 1);
  if (one && many) many->Reject("give cube_size or cube_sizes, not both");
  if (one) {
    s.splitter.cube_sizes.assign(cubes, ReadQuantity(*one, spec));
  } else if (many) {
    s.splitter.cube_sizes = ReadQuantityList(*many, many_spec, cubes);
  } else {
    r.Missing(spec);
  }
}

void ReadKinds(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) return;
  const size_t n = static_cast<size_t>(s.splitter.num_channels);
  const toml::array& a = AsArray(*v, n, n);
  for (size_t i = 0; i < a.size(); ++i)
    s.splitter.kinds.push_back(ReadKind(Element(*v, a, i), spec));
}

void WriteKinds(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  if (!s.splitter.kinds.empty()) w.Value(spec, TomlWriter::List(s.splitter.kinds, KindText));
}

void ReadChannels(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) r.Missing(spec);
  const toml::array& a = AsArray(*v, spec.size.min, spec.size.max);
  for (size_t i = 0; i < a.size(); ++i) {
    TableReader t(Element(*v, a, i), "splitter.channel[]");
    ExplicitChannel ch;
    ch.name = Concat("ch", i + 1);
    if (auto n = t.Get("name")) ch.name = AsString(*n);
    if (auto k = t.Get("kind")) ch.kind = ReadKind(*k, t.Spec("kind"));
    ch.path = ReadPath(t.Require("path"), t.Spec("path"));
    if (auto ff = t.Get("flux_fraction"))
      ch.flux_fraction = ReadQuantity(*ff, t.Spec("flux_fraction"));
    t.Finish();
    s.splitter.channels.push_back(std::move(ch));
  }
  s.splitter.num_channels = static_cast<int>(s.splitter.channels.size());
}

void WriteChannels(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  std::vector<TomlWriter::Entry> entries;
  for (const ExplicitChannel& ch : s.splitter.channels) {
    TomlWriter::Entry e = {{"name", TomlWriter::String(ch.name)},
                           {"kind", KindText(ch.kind)},
                           {"path", PathText(ch.path)}};
    if (ch.flux_fraction) {
      e.push_back({"flux_fraction", TomlWriter::Quantity(*ch.flux_fraction, D::kDimensionless)});
    }
    entries.push_back(std::move(e));
  }
  w.TableArray(spec, entries);
}

// ----------------------------------------------------------------- detector

void ReadDetectorSize(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) r.Missing(spec);
  const toml::array& a = AsArray(*v, 2, 2);
  s.detector.nx = static_cast<int>(ReadInteger(Element(*v, a, 0), spec));
  s.detector.ny = static_cast<int>(ReadInteger(Element(*v, a, 1), spec));
}

void WriteDetectorSize(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  w.Value(spec, Concat("[", s.detector.nx, ", ", s.detector.ny, "]"));
}

void ReadRois(SceneReader& r, const KeySpec& spec, Scene& s) {
  const auto v = r.Get(std::string(spec.key));
  if (!v) return;
  const DetectorConfig& d = s.detector;
  const toml::array& rois = AsArray(*v, spec.size.min, spec.size.max);
  std::map<int, size_t> seen;  // channel -> 1-based entry
  for (size_t i = 0; i < rois.size(); ++i) {
    TableReader t(Element(*v, rois, i), "detector.roi[]");
    const auto get = [&](const char* name, long long min, long long max) {
      const Located value = t.Require(name);
      return static_cast<int>(scene_internal::AsInteger(value, {min, max}));
    };
    RoiOverride roi;
    const Located channel = t.Require("channel");
    roi.channel = get("channel", 1, s.splitter.num_channels);
    if (const auto it = seen.find(roi.channel); it != seen.end()) {
      channel.Reject(Concat("channel ", roi.channel, " already has its ROI in detector.roi[",
                            it->second, "]; give each channel at most one"));
    }
    seen[roi.channel] = i + 1;
    roi.x = get("x", 0, d.nx - 1);
    roi.y = get("y", 0, d.ny - 1);
    roi.size = get("size", 8, std::min(d.nx, d.ny));
    t.Finish();
    s.detector.rois.push_back(roi);
  }
}

void WriteRois(TomlWriter& w, const KeySpec& spec, const Scene& s) {
  std::vector<TomlWriter::Entry> entries;
  for (const RoiOverride& roi : s.detector.rois) {
    entries.push_back({{"channel", Concat(roi.channel)},
                       {"x", Concat(roi.x)},
                       {"y", Concat(roi.y)},
                       {"size", Concat(roi.size)}});
  }
  w.TableArray(spec, entries);
}

// ---------------------------------------------------------------- the table

const std::vector<KeySpec>& Table() {
  static const std::vector<KeySpec> table = {
      // ---- top level
      {.key = "name",
       .doc_table = "top",
       .type = V::kString,
       .doc = "the scene's name in reports",
       .field = NLCS_FIELD(name),
       .doc_default = "the top-level file's name without folder and extension",
       .doc_allowed = "any string"},
      {.key = "include",
       .doc_table = "top",
       .type = V::kCompound,
       .size = {0, 64},
       .doc = "files composed before this one, relative to its folder (see Includes)",
       .read = ReadInclude,
       .write = WriteNothing,
       .doc_type = "array of strings",
       .doc_default = "`[]`",
       .doc_allowed = "0 to 64 file names"},

      // ---- [source]
      {.key = "source.wavelength",
       .doc_table = "source",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(100e-9, 20e-6),
       .doc = "wavelength of the source",
       .why = "ultraviolet to thermal infrared: the paraxial scalar model and a silicon or HgCdTe "
              "detector",
       .example = "\"633 nm\"",
       .field = NLCS_FIELD(source.wavelength)},
      {.key = "source.photons_per_frame",
       .doc_table = "source",
       .unit = "photons",
       .range = Positive(1e20),
       .doc = "photons entering the sensor per frame",
       .why = "each channel collects at least 1 electron, and its beam does not saturate ten times "
              "over on average (checked when the scene loads)",
       .field = NLCS_FIELD(source.photons_per_frame)},

      // ---- [telescope]
      {.key = "telescope.diameter",
       .doc_table = "telescope",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(1e-4, 100.0),
       .doc = "telescope aperture diameter (or the pupil stop of a lab bench)",
       .why = "from a 0.1 mm lab stop to beyond the largest telescope (39 m)",
       .example = "\"0.5 m\"",
       .field = NLCS_FIELD(telescope.diameter)},
      {.key = "telescope.central_obstruction",
       .doc_table = "telescope",
       .unit = "fraction of the diameter",
       .range = Between(0.0, 0.9),
       .doc = "diameter of the central obstruction over the aperture's",
       .why =
           "beyond 0.9 the annulus is a few pupil samples thin; with the spiders, at least 10 % of "
           "the pupil stays open (checked when the scene loads)",
       .field = NLCS_FIELD(telescope.central_obstruction)},
      {.key = "telescope.spiders",
       .doc_table = "telescope",
       .type = V::kInteger,
       .int_range = {0, 16},
       .doc = "number of spider vanes",
       .why = "more vanes than any telescope has",
       .field = NLCS_FIELD(telescope.num_spiders)},
      {.key = "telescope.spider_width",
       .doc_table = "telescope",
       .dimension = D::kLength,
       .unit = "m",
       .range = NonNegative(10.0),
       .doc = "spider width, in the telescope pupil",
       .why = "at least 10 % of the pupil stays open (checked when the scene loads)",
       .field = NLCS_FIELD(telescope.spider_width)},
      {.key = "telescope.spider_angle",
       .doc_table = "telescope",
       .dimension = D::kAngle,
       .unit = "rad",
       .range = Between(-2 * kPi, 2 * kPi),
       .doc = "angle of the first spider from +x",
       .why = "one turn either way",
       .field = NLCS_FIELD(telescope.spider_angle)},

      // ---- [turbulence]
      {.key = "turbulence.enabled",
       .doc_table = "turbulence",
       .type = V::kBoolean,
       .presence = P::kSectionPresent,
       .doc = "simulate atmospheric turbulence",
       .field = NLCS_FIELD(turbulence.enabled),
       .doc_default =
           "true if the scene or a file it includes has a `[turbulence]` table, else false"},
      {.key = "turbulence.r0",
       .doc_table = "turbulence",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequiredIfEnabled,
       .range = Between(1e-4, 100.0),
       .doc = "Fried parameter at `r0_wavelength`",
       .why =
           "from a lab phase plate to no turbulence at all; at the source wavelength r0 spans at "
           "least 2 samples of the phase screen (checked when the scene loads)",
       .example = "\"15 cm\"",
       .field = NLCS_FIELD(turbulence.r0)},
      {.key = "turbulence.r0_wavelength",
       .doc_table = "turbulence",
       .dimension = D::kLength,
       .unit = "m",
       .range = Between(100e-9, 20e-6),
       .doc = "wavelength at which `r0` is given",
       .why = "as `source.wavelength`",
       .field = NLCS_FIELD(turbulence.r0_wavelength)},
      {.key = "turbulence.outer_scale",
       .doc_table = "turbulence",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kOptional,
       .range = Between(1e-3, 1e4),
       .doc = "outer scale L0",
       .why = "from a lab turbulence plate to beyond any measured L0",
       .field = NLCS_FIELD(turbulence.outer_scale),
       .doc_default = "none: Kolmogorov (infinite L0)"},
      {.key = "turbulence.seed",
       .doc_table = "turbulence",
       .type = V::kInteger,
       .doc = "phase-screen random seed",
       .field = NLCS_FIELD(turbulence.seed)},
      {.key = "turbulence.wind_speed",
       .doc_table = "turbulence",
       .dimension = D::kSpeed,
       .unit = "m/s",
       .range = NonNegative(1e3),
       .doc = "frozen-flow wind speed",
       .why = "ten times the fastest jet stream; the screen moves at most 2^40 / 10^6 samples per "
              "frame (checked when the scene loads)",
       .field = NLCS_FIELD(turbulence.wind_speed)},
      {.key = "turbulence.wind_direction",
       .doc_table = "turbulence",
       .dimension = D::kAngle,
       .unit = "rad",
       .range = Between(-2 * kPi, 2 * kPi),
       .doc = "wind direction from +x",
       .why = "one turn either way",
       .field = NLCS_FIELD(turbulence.wind_direction)},
      {.key = "turbulence.frame_rate",
       .doc_table = "turbulence",
       .dimension = D::kFrequency,
       .unit = "Hz",
       .range = Between(1e-3, 1e6),
       .doc = "frame rate of frozen-flow series",
       .why = "a frame every 17 minutes to a megahertz camera",
       .field = NLCS_FIELD(turbulence.frame_rate)},

      // ---- [relay]
      {.key = "relay.beam_diameter",
       .doc_table = "relay",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(1e-5, 1.0),
       .doc =
           "collimated beam diameter at the sensor (the pupil of radius a = `beam_diameter`/2 in "
           "every formula below)",
       .why = "from a fibre-fed 10 µm beam to a 1 m relay; the retrieval grid samples it (checked "
              "when the scene loads)",
       .example = "\"2 mm\"",
       .field = NLCS_FIELD(relay.beam_diameter)},

      // ---- [dm]
      {.key = "dm.enabled",
       .doc_table = "dm",
       .type = V::kBoolean,
       .presence = P::kSectionPresent,
       .doc = "use a deformable mirror",
       .field = NLCS_FIELD(dm.enabled),
       .doc_default = "true if the scene or a file it includes has a `[dm]` table, else false"},
      {.key = "dm.actuators",
       .doc_table = "dm",
       .type = V::kInteger,
       .int_range = {2, 64},
       .doc = "actuators across the DM",
       .why = "the DM model's Gram matrix over actuator pairs grows as n^4",
       .field = NLCS_FIELD(dm.actuators_across)},
      {.key = "dm.pitch",
       .doc_table = "dm",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequiredIfEnabled,
       .range = Between(1e-6, 0.1),
       .doc = "actuator pitch on the DM",
       .why = "MEMS (tens of µm) to large-format DMs (centimetres)",
       .example = "\"400 um\"",
       .field = NLCS_FIELD(dm.pitch)},
      {.key = "dm.mask",
       .doc_table = "dm",
       .type = V::kChoice,
       .choices = {"square-minus-corners", "square", "circle"},
       .doc = "which actuators of the square grid are active",
       .field = NLCS_FIELD(dm.mask)},
      {.key = "dm.coupling",
       .doc_table = "dm",
       .range = OpenBetween(0.0, 1.0),
       .doc = "influence at the neighbouring actuator",
       .why = "the Gaussian influence function's width is finite and non-zero",
       .field = NLCS_FIELD(dm.coupling)},
      {.key = "dm.stroke",
       .doc_table = "dm",
       .dimension = D::kLength,
       .unit = "m",
       .range = Between(1e-9, 1e-3),
       .doc = "surface stroke, each direction",
       .why = "1 nm to 1 mm: beyond MEMS and bimorph DMs either way",
       .field = NLCS_FIELD(dm.stroke)},
      {.key = "dm.incidence_angle",
       .doc_table = "dm",
       .dimension = D::kAngle,
       .unit = "rad",
       .range = {0.0, 90 * kDeg, false, true},
       .doc = "angle of incidence on the DM",
       .why = "the surface-to-wavefront factor 2 cos(angle) must not vanish",
       .field = NLCS_FIELD(dm.incidence_angle)},
      {.key = "dm.dead_actuators",
       .doc_table = "dm",
       .type = V::kIntegerList,
       .int_range = {0, 4095},
       .size = {0, 4096},
       .doc = "dead actuators, as indices in the active list",
       .why = "an index of the active actuators (checked against `actuators` and `mask` when the "
              "scene loads)",
       .field = NLCS_FIELD(dm.dead_actuators)},
      {.key = "dm.driver",
       .doc_table = "dm",
       .type = V::kChoice,
       .choices = {"simulated", "plugin"},
       .doc = "what drives the mirror in an acquisition: nlcs's DM model in process, or a shared "
              "library of the DM plugin ABI (docs/dm-plugin.md)",
       .field = NLCS_FIELD(dm.driver)},
      {.key = "dm.plugin",
       .doc_table = "dm",
       .type = V::kString,
       .presence = P::kOptional,
       .doc = "the plugin's shared library (`dm.driver = \"plugin\"`), relative to the folder of the "
              "file that sets it",
       .why = "required with `dm.driver = \"plugin\"`, refused without it",
       .example = "\"plugins/libmydm.so\"",
       .read = ReadPlugin,
       .write = WritePlugin,
       .doc_default = "none",
       .doc_allowed = "a path"},
      {.key = "dm.plugin_settings",
       .doc_table = "dm",
       .type = V::kCompound,
       .size = {0, 256},
       .doc = "what the plugin's open call receives: its own keys, each a string, number or boolean, "
              "passed as text",
       .why = "only with `dm.driver = \"plugin\"`",
       .read = ReadPluginSettings,
       .write = WritePluginSettings,
       .doc_type = "table",
       .doc_default = "`{}`",
       .doc_allowed = "0 to 256 entries"},
      {.key = "dm.shape",
       .doc_table = "dm",
       .type = V::kCompound,
       .size = {0, 64},
       .doc = "requested wavefront, fitted by the actuators (entries below)",
       .read = ReadShape,
       .write = WriteShape,
       .doc_type = "array of inline tables",
       .doc_default = "`[]`",
       .doc_allowed = "0 to 64 entries"},
      {.key = "dm.shape[].noll",
       .doc_table = "dm.shape",
       .type = V::kInteger,
       .presence = P::kRequired,
       .int_range = {2, 1000},
       .doc = "Noll index of the Zernike mode (8 = horizontal coma)",
       .why = "piston (1) has no peak-to-valley; 1000 is radial order 44, beyond what 64 x 64 "
              "actuators fit"},
      {.key = "dm.shape[].pv_waves",
       .doc_table = "dm.shape",
       .unit = "waves",
       .presence = P::kRequired,
       .range = Between(-100.0, 100.0),
       .doc = "peak-to-valley of the wavefront, in waves at the source wavelength",
       .why = "far beyond what a DM's stroke reaches"},

      // ---- [dm.registration]
      {.key = "dm.registration.shift",
       .doc_table = "dm.registration",
       .type = V::kCompound,
       .unit = "actuator pitches",
       .range = Between(-20.0, 20.0),
       .size = {2, 2},
       .doc = "shift of the actuator grid along x and y",
       .why = "the grid stays near the pupil",
       .read = ReadShift,
       .write = WriteShift,
       .doc_type = "array of 2 numbers",
       .doc_default = "`[0, 0]`",
       .doc_allowed = "each in [-20, 20]"},
      {.key = "dm.registration.rotation",
       .doc_table = "dm.registration",
       .dimension = D::kAngle,
       .unit = "rad",
       .range = Between(-kPi, kPi),
       .doc = "rotation, counter-clockwise",
       .why = "half a turn either way",
       .field = NLCS_FIELD(dm.registration.rotation)},
      {.key = "dm.registration.magnification",
       .doc_table = "dm.registration",
       .range = Between(0.5, 2.0),
       .doc = "actuator grid size on the pupil over nominal",
       .why = "a registration, not a different DM",
       .field = NLCS_FIELD(dm.registration.magnification)},

      // ---- [lens]
      {.key = "lens.focal_length",
       .doc_table = "lens",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kOptional,
       .range = Between(kMinFocalLength, 1e3),
       .doc = "a thin lens at the pupil",
       .why =
           "a convergent beam (a diverging element goes in `elements`), from a microlens to 1 km",
       .field = NLCS_FIELD(lens.focal_length),
       .doc_default = "-"},
      {.key = "lens.elements",
       .doc_table = "lens",
       .type = V::kCompound,
       .size = {1, 256},
       .doc = "a general relay, in the order light meets the elements",
       .read = ReadElements,
       .write = WriteElements,
       .doc_type = "array of path segments",
       .doc_default = "-",
       .doc_allowed = "1 to 256 segments"},
      {.key = "lens.none",
       .doc_table = "lens",
       .type = V::kCompound,
       .doc = "`true`: no focusing element (free space)",
       .read = ReadLensNone,
       .write = WriteLensNone,
       .doc_type = "boolean",
       .doc_default = "false"},

      // ---- path segments
      {.key = "path[].air",
       .doc_table = "path",
       .dimension = D::kLength,
       .unit = "m",
       .range = NonNegative(kMaxPathLength),
       .doc = "air of length L: [1 L; 0 1]",
       .why = "longer than any optical bench",
       .doc_default = "-"},
      {.key = "path[].glass",
       .doc_table = "path",
       .dimension = D::kLength,
       .unit = "m",
       .range = NonNegative(kMaxPathLength),
       .doc = "glass of thickness t (needs `index`): [1 t/n; 0 1], the reduced distance t/n",
       .why = "as `air`",
       .doc_default = "-"},
      {.key = "path[].index",
       .doc_table = "path",
       .presence = P::kRequired,
       .range = Between(1.0, 4.0),
       .doc = "refractive index n of a glass segment",
       .why = "air to germanium",
       .example = "1.5168",
       .doc_default = "required with `glass`"},
      {.key = "path[].thin_lens",
       .doc_table = "path",
       .dimension = D::kLength,
       .unit = "m",
       .range = Between(-1e3, 1e3),
       .doc = "thin lens of focal length f (f < 0 diverges): [1 0; -1/f 1]",
       .why = "\\|f\\| from a microlens to 1 km",
       .doc_default = "-",
       .doc_allowed = "1 µm <= \\|f\\| <= 1 km"},
      {.key = "path[].mirror",
       .doc_table = "path",
       .dimension = D::kLength,
       .unit = "m",
       .range = Between(-2e3, 2e3),
       .doc = "mirror of radius of curvature R (0 = flat, R > 0 concave): flat, the identity; "
              "else, unfolded, [1 0; -2/R 1]",
       .why = "as `thin_lens`, f = R/2",
       .doc_default = "-",
       .doc_allowed = "0, or 2 µm <= \\|R\\| <= 2 km"},

      // ---- [splitter]
      {.key = "splitter.layout",
       .doc_table = "splitter",
       .type = V::kChoice,
       .presence = P::kRequired,
       .choices = {"cascade", "explicit"},
       .doc = "a cube cascade whose paths follow from its geometry, or any layout as per-channel "
              "paths",
       .example = "\"cascade\"",
       .read = ReadLayout,
       .write = WriteLayout},
      {.key = "splitter.channels",
       .doc_table = "splitter.cascade",
       .type = V::kInteger,
       .int_range = {2, 16},
       .doc = "number of channels N (N - 1 cubes and the last fold)",
       .why = "16 channels: each is one plane of the retrieval",
       .field = NLCS_FIELD(splitter.num_channels),
       .applies = IsCascade},
      {.key = "splitter.glass_index",
       .doc_table = "splitter.cascade",
       .range = Between(1.0, 4.0),
       .doc = "refractive index of the cubes (and of the prism); the default is N-BK7 at 633 nm",
       .why = "air to germanium",
       .field = NLCS_FIELD(splitter.glass_index),
       .applies = IsCascade},
      {.key = "splitter.cube_size",
       .doc_table = "splitter.cascade",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(1e-4, 1.0),
       .doc = "edge of every cube",
       .why = "0.1 mm to 1 m of glass",
       .example = "\"10 mm\"",
       .applies = IsCascade,
       .read = ReadCubeSizes,
       .write = WriteNothing,
       .doc_default = "required: `cube_size` or `cube_sizes`"},
      {.key = "splitter.cube_sizes",
       .doc_table = "splitter.cascade",
       .type = V::kQuantityList,
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(1e-4, 1.0),
       .size = {0, 0, Count::kPerCube},
       .doc = "edge of each cube, in beam order; not together with `cube_size`",
       .why = "as `cube_size`",
       .field = NLCS_FIELD(splitter.cube_sizes),
       .applies = IsCascade,
       .read = ReadNothing,
       .doc_default = "(see `cube_size`)"},
      {.key = "splitter.lens_to_first_cube",
       .doc_table = "splitter.cascade",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = NonNegative(kMaxPathLength),
       .doc = "air from the lens to the first cube's entrance face",
       .why = "as a path's `air`",
       .field = NLCS_FIELD(splitter.lens_to_first_cube),
       .applies = IsCascade},
      {.key = "splitter.gaps",
       .doc_table = "splitter.cascade",
       .type = V::kQuantityList,
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = NonNegative(kMaxPathLength),
       .size = {0, 0, Count::kPerCube},
       .doc = "air after each cube; the last one is from the last cube to the fold",
       .why = "as a path's `air`",
       .field = NLCS_FIELD(splitter.gaps),
       .applies = IsCascade},
      {.key = "splitter.detector_gap",
       .doc_table = "splitter.cascade",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = NonNegative(kMaxPathLength),
       .doc = "air from the cubes' faces to the detector",
       .why = "as a path's `air`",
       .field = NLCS_FIELD(splitter.detector_gap),
       .applies = IsCascade},
      {.key = "splitter.last_fold",
       .doc_table = "splitter.cascade",
       .type = V::kChoice,
       .choices = {"mirror", "prism"},
       .doc = "how the last channel is folded: a flat mirror, or a right-angle glass prism of the "
              "last cube's size",
       .field = NLCS_FIELD(splitter.last_fold),
       .applies = IsCascade},
      {.key = "splitter.split_ratios",
       .doc_table = "splitter.cascade",
       .type = V::kQuantityList,
       .presence = P::kOptional,
       .range = Between(1e-3, 0.999),
       .size = {0, 0, Count::kPerCube},
       .doc = "fraction each cube reflects onto the detector",
       .why = "every channel keeps at least 0.1 % of the light it meets",
       .field = NLCS_FIELD(splitter.split_ratios),
       .applies = IsCascade,
       .doc_default = "equal flux (below)"},
      {.key = "splitter.kinds",
       .doc_table = "splitter.cascade",
       .type = V::kChoiceList,
       .presence = P::kOptional,
       .size = {0, 0, Count::kPerChannel},
       .choices = {"fresnel", "focal"},
       .doc = "kind of each channel, in order",
       .applies = IsCascade,
       .read = ReadKinds,
       .write = WriteKinds,
       .doc_default = "all `\"fresnel\"`"},
      {.key = "splitter.channel",
       .doc_table = "splitter.explicit",
       .type = V::kCompound,
       .presence = P::kRequired,
       .size = {1, 16},
       .doc = "one table per channel (keys below)",
       .why = "16 channels, as a cascade",
       .example = "[[splitter.channel]] tables",
       .applies = IsExplicit,
       .read = ReadChannels,
       .write = WriteChannels,
       .doc_type = "array of tables",
       .doc_allowed = "1 to 16 tables"},
      {.key = "splitter.channel[].name",
       .doc_table = "splitter.channel",
       .type = V::kString,
       .doc = "channel name in reports",
       .doc_default = "`\"chK\"` (K = 1-based position)",
       .doc_allowed = "any"},
      {.key = "splitter.channel[].kind",
       .doc_table = "splitter.channel",
       .type = V::kChoice,
       .choices = {"fresnel", "focal"},
       .doc = "see above",
       .doc_default = "`\"fresnel\"`"},
      {.key = "splitter.channel[].path",
       .doc_table = "splitter.channel",
       .type = V::kCompound,
       .presence = P::kRequired,
       .size = {1, 256},
       .doc = "the path from the lens (or relay) to the detector",
       .example = "[{air = \"100 mm\"}]",
       .doc_type = "array of path segments",
       .doc_allowed = "1 to 256 segments"},
      {.key = "splitter.channel[].flux_fraction",
       .doc_table = "splitter.channel",
       .presence = P::kOptional,
       .range = Between(1e-3, 1.0),
       .doc = "fraction of the light this channel receives",
       .why = "at least 0.1 % of the light, as a cascade's split",
       .doc_default = "the unassigned flux shared equally"},

      // ---- [detector]
      {.key = "detector.pixel_pitch",
       .doc_table = "detector",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kRequired,
       .range = Between(0.1e-6, 1e-3),
       .doc = "pixel pitch",
       .why = "any camera, binned or not",
       .example = "\"3.45 um\"",
       .field = NLCS_FIELD(detector.pixel_pitch)},
      {.key = "detector.size",
       .doc_table = "detector",
       .type = V::kCompound,
       .unit = "pixels",
       .presence = P::kRequired,
       .int_range = {16, 32768},
       .doc = "detector size in pixels (x, y)",
       .why = "the largest sensors; the simulator holds a frame as doubles: 8 GiB at 32768^2",
       .example = "[2448, 2048]",
       .read = ReadDetectorSize,
       .write = WriteDetectorSize,
       .doc_type = "array of 2 integers",
       .doc_allowed = "`[nx, ny]`, each in [16, 32768]"},
      {.key = "detector.qe",
       .doc_table = "detector",
       .range = Between(1e-3, 1.0),
       .doc = "quantum efficiency",
       .why = "a detector that sees the source",
       .field = NLCS_FIELD(detector.qe)},
      {.key = "detector.read_noise",
       .doc_table = "detector",
       .unit = "electrons RMS",
       .range = NonNegative(1e3),
       .doc = "read noise",
       .why = "beyond any scientific camera; below the signal range (checked when the scene loads)",
       .field = NLCS_FIELD(detector.read_noise)},
      {.key = "detector.full_well",
       .doc_table = "detector",
       .unit = "electrons",
       .range = Between(10.0, 1e9),
       .doc = "full-well capacity",
       .why =
           "a tiny pixel to a binned, summed CCD; the dark level and saturation leave at least 2 "
           "ADU and 10 electrons (checked when the scene loads)",
       .field = NLCS_FIELD(detector.full_well)},
      {.key = "detector.bit_depth",
       .doc_table = "detector",
       .type = V::kInteger,
       .unit = "bits",
       .int_range = {1, 16},
       .doc = "ADC bit depth",
       .why = "frames are stored as 16-bit integers (docs/hdf5-schema.md), so deeper ADCs are not "
              "modelled",
       .field = NLCS_FIELD(detector.bit_depth)},
      {.key = "detector.gain",
       .doc_table = "detector",
       .unit = "electrons per ADU",
       .range = Between(0.01, 1e4),
       .doc = "conversion gain",
       .why = "electron-multiplying to summed read-outs; the signal range holds at least 2 ADU "
              "(checked when the scene loads)",
       .field = NLCS_FIELD(detector.gain)},
      {.key = "detector.bias",
       .doc_table = "detector",
       .unit = "ADU",
       .range = NonNegative(65535.0),
       .doc = "bias level",
       .why = "below the top code 2^bit_depth - 1 (checked when the scene loads)",
       .field = NLCS_FIELD(detector.bias)},
      {.key = "detector.dark_current",
       .doc_table = "detector",
       .unit = "electrons per pixel per second",
       .range = NonNegative(1e9),
       .doc = "dark current",
       .why = "the dark signal of one exposure leaves room for a signal (checked when the scene "
              "loads)",
       .field = NLCS_FIELD(detector.dark_current)},
      {.key = "detector.exposure",
       .doc_table = "detector",
       .dimension = D::kTime,
       .unit = "s",
       .range = Between(1e-9, 1e4),
       .doc = "exposure time",
       .why = "a nanosecond gate to hours",
       .field = NLCS_FIELD(detector.exposure)},
      {.key = "detector.roi_margin",
       .doc_table = "detector",
       .range = Between(1.0, 10.0),
       .doc = "ROI side / largest geometric beam diameter",
       .why = "the ROI holds the beam, and not ten times more",
       .field = NLCS_FIELD(detector.roi_margin)},
      {.key = "detector.roi",
       .doc_table = "detector",
       .type = V::kCompound,
       .size = {0, 16},
       .doc = "ROI overrides, `[[detector.roi]]` (keys below)",
       .why = "one per channel",
       .read = ReadRois,
       .write = WriteRois,
       .doc_type = "array of tables",
       .doc_default = "`[]`: derived ROIs",
       .doc_allowed = "0 to 16 tables, one per channel at most"},
      {.key = "detector.roi[].channel",
       .doc_table = "detector.roi",
       .type = V::kInteger,
       .presence = P::kRequired,
       .doc = "1-based channel number",
       .doc_allowed = "[1, number of channels]"},
      {.key = "detector.roi[].x",
       .doc_table = "detector.roi",
       .type = V::kInteger,
       .unit = "pixels",
       .presence = P::kRequired,
       .doc = "lower-left pixel column",
       .doc_allowed = "[0, nx - 1]"},
      {.key = "detector.roi[].y",
       .doc_table = "detector.roi",
       .type = V::kInteger,
       .unit = "pixels",
       .presence = P::kRequired,
       .doc = "lower-left pixel row",
       .doc_allowed = "[0, ny - 1]"},
      {.key = "detector.roi[].size",
       .doc_table = "detector.roi",
       .type = V::kInteger,
       .unit = "pixels",
       .presence = P::kRequired,
       .doc = "side of the square ROI",
       .why = "8 pixels hold the smallest image worth retrieving",
       .doc_allowed = "[8, min(nx, ny)]"},

      // ---- [camera]
      {.key = "camera.driver",
       .doc_table = "camera",
       .type = V::kChoice,
       .choices = {"simulated", "aravis"},
       .doc = "`simulated`: the [detector] through the simulator; `aravis`: a GenICam / GigE "
              "Vision camera through Aravis (the keys below), for `nlcs acquire`",
       .field = NLCS_FIELD(camera.driver)},
      {.key = "camera.device",
       .doc_table = "camera",
       .type = V::kString,
       .doc = "the camera: its Aravis id (`arv-tool-0.8` lists them, e.g. "
              "`\"Aravis-Fake-GV01\"`), serial number or IP address",
       .field = NLCS_FIELD(camera.device),
       .doc_default = "`\"\"`: the only camera Aravis finds",
       .doc_allowed = "any"},
      {.key = "camera.pixel_format",
       .doc_table = "camera",
       .type = V::kChoice,
       .choices = {"Mono8", "Mono12", "Mono16"},
       .doc = "the GenICam pixel format the camera sends; it must hold `detector.bit_depth` "
              "bits (checked when the camera opens)",
       .field = NLCS_FIELD(camera.pixel_format)},
      {.key = "camera.exposure",
       .doc_table = "camera",
       .dimension = D::kTime,
       .unit = "s",
       .presence = P::kOptional,
       .range = Between(1e-9, 1e4),
       .doc = "exposure time set on the camera",
       .why = "as `detector.exposure`; the camera's own bounds are checked when it opens",
       .field = NLCS_FIELD(camera.exposure),
       .doc_default = "none: `detector.exposure`"},
      {.key = "camera.gain",
       .doc_table = "camera",
       .presence = P::kOptional,
       .range = Between(-1e3, 1e3),
       .doc = "the camera's analog gain in its own unit (GenICam `Gain`, often dB); "
              "`detector.gain` stays the conversion gain in electrons per ADU at this setting",
       .why = "any camera's range; its own bounds are checked when it opens",
       .field = NLCS_FIELD(camera.gain),
       .doc_default = "none: left as the camera has it"},
      {.key = "camera.offset_x",
       .doc_table = "camera",
       .type = V::kInteger,
       .unit = "pixels",
       .int_range = {0, 32767},
       .doc = "column of the window's lower-left pixel on the sensor; the window is "
              "`detector.size` (checked against the sensor when the camera opens)",
       .why = "the largest sensors",
       .field = NLCS_FIELD(camera.offset_x)},
      {.key = "camera.offset_y",
       .doc_table = "camera",
       .type = V::kInteger,
       .unit = "pixels",
       .int_range = {0, 32767},
       .doc = "row of the window's lower-left pixel on the sensor",
       .why = "the largest sensors",
       .field = NLCS_FIELD(camera.offset_y)},

      // ---- [retrieval]
      {.key = "retrieval.grid",
       .doc_table = "retrieval",
       .type = V::kInteger,
       .unit = "samples",
       .int_range = {16, 8192},
       .doc = "samples per side of the retrieval grid (free-space frame, the relay pupil)",
       .why = "a plane of 8192^2 complex doubles is 1 GiB; the retrieval holds a few per channel",
       .field = NLCS_FIELD(retrieval.grid)},
      {.key = "retrieval.pitch",
       .doc_table = "retrieval",
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kOptional,
       .range = Between(0.1e-6, 1e-2),
       .doc = "retrieval grid pitch; `grid` x `pitch` must be at least 1.5x the relay beam, which "
              "must span at least 8 samples (checked when the scene loads)",
       .why = "as `detector.pixel_pitch`, and up to 1 cm for large beams",
       .field = NLCS_FIELD(retrieval.pitch),
       .doc_default = "none: the detector pixel pitch"},
      {.key = "retrieval.algorithm",
       .doc_table = "retrieval",
       .type = V::kChoice,
       .choices = {"lbfgs", "gs"},
       .doc = "`lbfgs`: coarse-to-fine L-BFGS on `misfit`; `gs`: multi-plane "
              "Gerchberg-Saxton",
       .field = NLCS_FIELD(retrieval.algorithm)},
      {.key = "retrieval.misfit",
       .doc_table = "retrieval",
       .type = V::kChoice,
       .choices = {"amplitude", "likelihood"},
       .doc = "what `lbfgs` minimises: `likelihood`, the detector's negative log-likelihood (photon "
              "shot noise plus read, quantisation and dark noise, shifted-Poisson); `amplitude`, the "
              "squared amplitude difference, every pixel alike. `gs` replaces amplitudes: it uses "
              "the amplitude misfit whatever this says (`--misfit likelihood --algorithm gs` is "
              "refused)",
       .field = NLCS_FIELD(retrieval.misfit)},
      {.key = "retrieval.iterations",
       .doc_table = "retrieval",
       .type = V::kInteger,
       .int_range = {1, 100000},
       .doc = "GS iterations, or L-BFGS evaluations per frequency stage (at most: a stage ends "
              "sooner once converged)",
       .why = "converged retrievals take hundreds",
       .field = NLCS_FIELD(retrieval.iterations)},
      {.key = "retrieval.stage_tolerance",
       .doc_table = "retrieval",
       .unit = "fraction of the cost",
       .range = Between(0.0, 1.0),
       .doc = "an L-BFGS stage below the full band ends once its best cost fell by less than this "
              "fraction of itself over its last 5 evaluations; 0: only `iterations` ends it",
       .why = "a fraction of the cost: 1 ends a stage after 5 evaluations",
       .field = NLCS_FIELD(retrieval.stage_tolerance)},
      {.key = "retrieval.final_stage_tolerance",
       .doc_table = "retrieval",
       .unit = "fraction of the cost",
       .range = Between(0.0, 1.0),
       .doc = "the same rule for the last (full-band) L-BFGS stage; 0: it runs to `iterations` or "
              "to the cost's round-off",
       .why = "a fraction of the cost: 1 ends a stage after 5 evaluations",
       .field = NLCS_FIELD(retrieval.final_stage_tolerance)},

      // ---- [simulation]
      {.key = "simulation.pupil_samples",
       .doc_table = "simulation",
       .type = V::kInteger,
       .unit = "samples",
       .int_range = {32, 4096},
       .doc = "samples across the pupil grid; the beam spans `pupil_samples - 4`",
       .why = "the beam spans at least 28 samples; with `pixel_oversample` 8, 4096 samples make "
              "channel operators of hundreds of MiB each",
       .field = NLCS_FIELD(simulation.pupil_samples)},
      {.key = "simulation.pixel_oversample",
       .doc_table = "simulation",
       .type = V::kInteger,
       .int_range = {1, 8},
       .doc = "each detector pixel integrates `m x m` sub-samples of the intensity",
       .why = "8 x 8 sub-samples resolve any pixel's response",
       .field = NLCS_FIELD(simulation.pixel_oversample)},
      {.key = "simulation.noise_seed",
       .doc_table = "simulation",
       .type = V::kInteger,
       .doc = "seed of the detector noise generator",
       .field = NLCS_FIELD(simulation.noise_seed)},

      // ---- [calibration]
      {.key = "calibration.z_offset",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kOptional,
       .range = Between(-0.1, 0.1),
       .size = {0, 0, Count::kPerChannel},
       .doc = "air added after the channel's drawn path: where its detector plane really is",
       .why = "a measured error of the drawing, not a new design",
       .field = NLCS_FIELD(calibration.z_offset),
       .doc_default = "none (0)"},
      {.key = "calibration.shift_x",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .unit = "pixels",
       .presence = P::kOptional,
       .range = Between(-1e4, 1e4),
       .size = {0, 0, Count::kPerChannel},
       .doc = "the channel's optical axis on the detector minus its ROI centre, the centre of ROI "
              "pixel (n/2, n/2) (0-based, n/2 rounded down), along x",
       .why = "the axis stays within its ROI, at most half its side from the centre (checked when "
              "the scene loads)",
       .field = NLCS_FIELD(calibration.shift_x),
       .doc_default = "none (0)"},
      {.key = "calibration.shift_y",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .unit = "pixels",
       .presence = P::kOptional,
       .range = Between(-1e4, 1e4),
       .size = {0, 0, Count::kPerChannel},
       .doc = "as `shift_x`, along y",
       .why = "as `shift_x`",
       .field = NLCS_FIELD(calibration.shift_y),
       .doc_default = "none (0)"},
      {.key = "calibration.rotation",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .dimension = D::kAngle,
       .unit = "rad",
       .presence = P::kOptional,
       .range = Between(-kPi, kPi),
       .size = {0, 0, Count::kPerChannel},
       .doc = "the channel's rotation about its axis, counter-clockwise, relative to channel 1: its "
              "detector image is the unrotated pattern turned by -rotation (the simulator turns the "
              "pupil field by -rotation; the retrieval turns the image back)",
       .why = "half a turn either way",
       .field = NLCS_FIELD(calibration.rotation),
       .doc_default = "none (0)"},
      {.key = "calibration.pixel_scale",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .presence = P::kOptional,
       .range = Between(0.5, 2.0),
       .size = {0, 0, Count::kPerChannel},
       .doc = "true over nominal magnification onto the detector",
       .why = "a measured error, not a new design",
       .field = NLCS_FIELD(calibration.pixel_scale),
       .doc_default = "none (1)"},
      {.key = "calibration.flux",
       .doc_table = "calibration",
       .type = V::kQuantityList,
       .presence = P::kOptional,
       .range = Between(0.01, 100.0),
       .size = {0, 0, Count::kPerChannel},
       .doc = "measured over nominal channel flux",
       .why = "a measured error, not a new design",
       .field = NLCS_FIELD(calibration.flux),
       .doc_default = "none (1)"},

      // ---- [design]
      {.key = "design.max_scale",
       .doc_table = "design",
       .range = Between(1.0, 1e3),
       .doc = "warn when a channel's \\|S\\| exceeds this; a constraint of the optimiser",
       .why = "\\|S\\| = 1 is free space",
       .field = NLCS_FIELD(design.max_scale)},
      {.key = "design.target_z_eff",
       .doc_table = "design",
       .type = V::kQuantityList,
       .dimension = D::kLength,
       .unit = "m",
       .presence = P::kOptional,
       .range = Between(-kMaxPathLength, kMaxPathLength),
       .size = {1, 16},
       .doc = "target z_eff of each channel, in order; `--optimize` needs exactly one per channel",
       .why = "planes on either side of the focus, as far as a path reaches",
       .field = NLCS_FIELD(design.target_z_eff),
       .doc_default = "none"},
      {.key = "design.target_tolerance",
       .doc_table = "design",
       .unit = "relative",
       .range = {0.0, 0.5, true, false},
       .doc = "relative tolerance on each target z_eff",
       .why = "a target, not a range",
       .field = NLCS_FIELD(design.target_tolerance)},
      {.key = "design.glass_choices",
       .doc_table = "design",
       .type = V::kQuantityList,
       .presence = P::kOptional,
       .range = Between(1.0, 4.0),
       .size = {1, 16},
       .doc = "glass indices the optimiser tries",
       .why = "as `splitter.glass_index`",
       .field = NLCS_FIELD(design.glass_choices),
       .doc_default = "none: only `splitter.glass_index`"},
      {.key = "design.min_cube_size",
       .doc_table = "design",
       .dimension = D::kLength,
       .unit = "m",
       .range = NonNegative(1.0),
       .doc =
           "lower bound on the cube edge in `--optimize` (which never goes below 0.5 mm); 0 = no "
           "bound besides the optimiser's constraint that the beam fits through every cube",
       .why = "as `splitter.cube_size`",
       .field = NLCS_FIELD(design.min_cube_size)},
  };
  return table;
}

// ------------------------------------------------------------ documentation

std::string CleanNumber(std::string s) {
  // "1e+08" -> "1e8", "1e-07" -> "1e-7".
  const size_t e = s.find('e');
  if (e == std::string::npos) return s;
  std::string mantissa = s.substr(0, e), exponent = s.substr(e + 1);
  std::string sign;
  if (!exponent.empty() && (exponent[0] == '+' || exponent[0] == '-')) {
    if (exponent[0] == '-') sign = "-";
    exponent.erase(0, 1);
  }
  exponent.erase(0, std::min(exponent.find_first_not_of('0'), exponent.size() - 1));
  return mantissa + "e" + sign + exponent;
}

// Plain between 1e-4 and 1e6, else the shortest exponent form ("1e8").
std::string DocNumber(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.10g", v);
  const double a = std::abs(v);
  if (a == 0.0 || (a >= 1e-4 && a < 1e6)) return buffer;
  const double target = std::strtod(buffer, nullptr);
  for (int precision = 1; precision <= 10; ++precision) {
    char shorter[64];
    std::snprintf(shorter, sizeof shorter, "%.*e", precision - 1, v);
    if (std::strtod(shorter, nullptr) == target) return CleanNumber(shorter);
  }
  return CleanNumber(buffer);
}

std::string DocInteger(long long v) {
  if (v == std::numeric_limits<long long>::max()) return "2^63 - 1";
  return Concat(v);
}

std::string DocRange(const Range& r, Dimension d) {
  const bool low = std::isfinite(r.min), high = std::isfinite(r.max);
  if (!low && !high) return "any";
  if (!high) return Concat(r.min_open ? "> " : ">= ", DocQuantity(r.min, d));
  if (!low) return Concat(r.max_open ? "< " : "<= ", DocQuantity(r.max, d));
  return Concat(r.min_open ? "(" : "[", DocQuantity(r.min, d), ", ", DocQuantity(r.max, d),
                r.max_open ? ")" : "]");
}

std::string DocChoices(const std::vector<std::string_view>& choices) {
  std::string out;
  for (std::string_view c : choices) out += Concat(out.empty() ? "" : ", ", "`\"", c, "\"`");
  return out;
}

std::string DocType(const KeySpec& s) {
  if (!s.doc_type.empty()) return std::string(s.doc_type);
  const std::string dim = s.dimension == D::kDimensionless ? "number" : DimensionName(s.dimension);
  switch (s.type) {
    case V::kQuantity:
      return dim;
    case V::kInteger:
      return "integer";
    case V::kBoolean:
      return "boolean";
    case V::kString:
      return "string";
    case V::kChoice:
      return "choice";
    case V::kQuantityList:
      return Concat("array of ", dim, "s");
    case V::kIntegerList:
      return "array of integers";
    case V::kChoiceList:
      return "array of choices";
    case V::kCompound:
      break;
  }
  NLCS_CHECK(false, s.key, ": a compound key needs doc_type");
}

std::string DocSize(const KeySpec& s) {
  switch (s.size.count) {
    case Count::kPerCube:
      return "exactly N - 1 entries";
    case Count::kPerChannel:
      return "one entry per channel";
    case Count::kRange:
      break;
  }
  return Concat(s.size.min, " to ", s.size.max, " entries");
}

std::string DocAllowed(const KeySpec& s) {
  if (!s.doc_allowed.empty()) return std::string(s.doc_allowed);
  const std::string range = DocRange(s.range, s.dimension);
  const std::string ints =
      Concat("[", DocInteger(s.int_range.min), ", ", DocInteger(s.int_range.max), "]");
  switch (s.type) {
    case V::kQuantity:
      return range;
    case V::kInteger:
      return ints;
    case V::kBoolean:
      return "";
    case V::kString:
      return "any";
    case V::kChoice:
      return DocChoices(s.choices);
    case V::kQuantityList: {
      if (range == "any") return DocSize(s);
      const bool interval = range[0] == '[' || range[0] == '(';
      return Concat(DocSize(s), ", each ", interval ? "in " : "", range);
    }
    case V::kIntegerList:
      return Concat(DocSize(s), ", each in ", ints);
    case V::kChoiceList:
      return Concat(DocSize(s), ", each ", DocChoices(s.choices));
    case V::kCompound:
      break;
  }
  return "";
}

std::string DocDefault(const KeySpec& s) {
  if (!s.doc_default.empty()) return std::string(s.doc_default);
  switch (s.presence) {
    case P::kRequired:
      return "required";
    case P::kRequiredIfEnabled:
      return "required if enabled";
    case P::kSectionPresent:
    case P::kOptional:
      NLCS_CHECK(false, s.key, ": the row needs doc_default");
    case P::kDefault:
      break;
  }
  Scene defaults;
  return std::visit(
      [&](auto ref) -> std::string {
        using Ref = decltype(ref);
        if constexpr (std::is_same_v<Ref, std::monostate>) {
          NLCS_CHECK(false, s.key, ": a key without a field needs doc_default");
        } else {
          const auto& v = ref(defaults);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, double>) return DocQuantity(v, s.dimension);
          if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::uint64_t>)
            return Concat(v);
          if constexpr (std::is_same_v<T, bool>) return v ? "true" : "false";
          if constexpr (std::is_same_v<T, std::string>) return Concat("`\"", v, "\"`");
          if constexpr (std::is_same_v<T, std::vector<double>> ||
                        std::is_same_v<T, std::vector<int>>) {
            NLCS_CHECK(v.empty(), s.key, ": a list default other than [] needs doc_default");
            return "`[]`";
          }
          NLCS_CHECK(false, s.key, ": the row needs doc_default");
        }
      },
      s.field);
}

}  // namespace

std::string Range::Rule(Dimension dimension) const {
  const std::string unit =
      dimension == Dimension::kDimensionless ? "" : Concat(" ", SiUnit(dimension));
  const bool low = std::isfinite(min), high = std::isfinite(max);
  if (!low && !high) return "";
  if (!high) return Concat("must be ", min_open ? "> " : ">= ", min, unit);
  if (!low) return Concat("must be ", max_open ? "< " : "<= ", max, unit);
  return Concat("must be in ", min_open ? "(" : "[", min, ", ", max, max_open ? ")" : "]", unit);
}

std::string_view KeySpec::name() const {
  const size_t dot = key.rfind('.');
  return dot == std::string_view::npos ? key : key.substr(dot + 1);
}

std::string_view KeySpec::table() const {
  const size_t dot = key.rfind('.');
  return dot == std::string_view::npos ? std::string_view() : key.substr(0, dot);
}

const std::vector<KeySpec>& SceneSchema() { return Table(); }

const KeySpec& SchemaKey(std::string_view key) {
  static const std::map<std::string_view, const KeySpec*> index = [] {
    std::map<std::string_view, const KeySpec*> m;
    for (const KeySpec& s : Table()) m[s.key] = &s;
    return m;
  }();
  const auto it = index.find(key);
  NLCS_CHECK(it != index.end(), "no scene schema row for ", key);
  return *it->second;
}

std::string DocQuantity(double v, Dimension d) {
  if (v == 0.0) return "0";
  const double a = std::abs(v);
  switch (d) {
    case D::kLength:
      if (a >= 1e3) return DocNumber(v / 1e3) + " km";
      if (a >= 1.0) return DocNumber(v) + " m";
      if (a >= 1e-3) return DocNumber(v / 1e-3) + " mm";
      if (a >= 1e-6) return DocNumber(v / 1e-6) + " µm";
      return DocNumber(v / 1e-9) + " nm";
    case D::kAngle:
      return DocNumber(v / kDeg) + "°";
    case D::kTime:
      if (a >= 1.0) return DocNumber(v) + " s";
      if (a >= 1e-3) return DocNumber(v / 1e-3) + " ms";
      if (a >= 1e-6) return DocNumber(v / 1e-6) + " µs";
      return DocNumber(v / 1e-9) + " ns";
    case D::kSpeed:
      return DocNumber(v) + " m/s";
    case D::kFrequency:
      if (a >= 1e6) return DocNumber(v / 1e6) + " MHz";
      if (a >= 1e3) return DocNumber(v / 1e3) + " kHz";
      return DocNumber(v) + " Hz";
    case D::kDimensionless:
      return DocNumber(v);
  }
  return DocNumber(v);
}

std::vector<std::string_view> SchemaDocTables() {
  std::vector<std::string_view> ids;
  for (const KeySpec& s : Table()) {
    if (std::find(ids.begin(), ids.end(), s.doc_table) == ids.end()) ids.push_back(s.doc_table);
  }
  return ids;
}

std::vector<std::array<std::string, 7>> SchemaDocRows(std::string_view doc_table) {
  std::vector<std::array<std::string, 7>> rows;
  for (const KeySpec& s : Table()) {
    if (s.doc_table != doc_table) continue;
    rows.push_back({Concat("`", s.name(), "`"), DocType(s), std::string(s.unit), DocDefault(s),
                    DocAllowed(s), std::string(s.doc), std::string(s.why)});
  }
  return rows;
}

std::string SchemaDocMarkdown(std::string_view doc_table) {
  const auto line = [](const auto& cells) {
    std::string out = "|";
    for (const auto& c : cells) out += Concat(" ", c, " |");
    return out + "\n";
  };
  std::string out = line(kDocColumns);
  out += "|";
  for (size_t i = 0; i < kDocColumns.size(); ++i) out += " --- |";
  out += "\n";
  for (const auto& row : SchemaDocRows(doc_table)) out += line(row);
  return out;
}

}  // namespace nlcs
