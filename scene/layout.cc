#include "scene/layout.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "optics/grid.h"
#include "scene/units.h"

namespace nlcs {
namespace {

using Kind = PathSegment::Kind;

PathSegment Air(double length) { return {Kind::kAir, length}; }
PathSegment Glass(double length, double index) { return {Kind::kGlass, length, index}; }
PathSegment FlatMirror() { return {Kind::kMirror}; }

Abcd SegmentMatrix(const PathSegment& s) {
  switch (s.kind) {
    case Kind::kAir: return FreeSpace(s.length);
    case Kind::kGlass: return GlassPlate(s.length, s.index);
    case Kind::kThinLens: return ThinLens(s.focal_length);
    case Kind::kMirror: return s.radius == 0.0 ? Abcd{} : SphericalMirror(s.radius);
  }
  return {};
}

Abcd PathMatrix(const std::vector<PathSegment>& path) {
  Abcd m;
  for (const PathSegment& s : path) m = SegmentMatrix(s) * m;
  return m;
}

std::string Mm(double metres) { return Concat(std::round(metres * 1e7) / 1e4, " mm"); }

std::string PathText(const std::vector<PathSegment>& path) {
  std::string text;
  for (const PathSegment& s : path) {
    if (!text.empty()) text += ", ";
    switch (s.kind) {
      case Kind::kAir: text += "air " + Mm(s.length); break;
      case Kind::kGlass: text += Concat("glass ", Mm(s.length), " (n ", s.index, ")"); break;
      case Kind::kThinLens: text += "lens f " + Mm(s.focal_length); break;
      case Kind::kMirror: text += s.radius == 0.0 ? "fold mirror" : "mirror R " + Mm(s.radius); break;
    }
  }
  return text;
}

Abcd LensMatrix(const LensConfig& lens) {
  if (lens.focal_length) return ThinLens(*lens.focal_length);
  return PathMatrix(lens.elements);
}

struct PlannedChannel {
  std::string name;
  ChannelKind kind;
  std::vector<PathSegment> path;
  double flux;
  double fold_x;
  std::string key;  // scene key responsible for the path
};

std::vector<PlannedChannel> CascadeChannels(const SplitterConfig& sp) {
  const int cubes = sp.num_channels - 1;
  const double n = sp.glass_index;
  const double s_max = *std::max_element(sp.cube_sizes.begin(), sp.cube_sizes.end());
  const double axis_to_detector = 0.5 * s_max + sp.detector_gap;
  std::vector<double> ratios = sp.split_ratios;
  if (ratios.empty()) {
    for (int i = 0; i < cubes; ++i) ratios.push_back(1.0 / (sp.num_channels - i));  // equal flux
  }
  std::vector<PlannedChannel> out;
  std::vector<PathSegment> through = {Air(sp.lens_to_first_cube)};  // path up to the next cube
  double x = sp.lens_to_first_cube;  // entrance face of the next cube
  double transmitted = 1.0;
  for (int i = 0; i < cubes; ++i) {
    const double s = sp.cube_sizes[i];
    PlannedChannel ch;
    ch.name = Concat("ch", i + 1);
    ch.kind = sp.kinds.empty() ? ChannelKind::kFresnel : sp.kinds[i];
    ch.path = through;
    // In to the diagonal, folded down, out through the bottom face: s of glass.
    ch.path.push_back(Glass(s, n));
    ch.path.push_back(Air(axis_to_detector - 0.5 * s));
    ch.flux = transmitted * ratios[i];
    ch.fold_x = x + 0.5 * s;
    ch.key = i == 0 ? "splitter.lens_to_first_cube" : "splitter.gaps";
    out.push_back(std::move(ch));
    transmitted *= 1.0 - ratios[i];
    through.push_back(Glass(s, n));
    through.push_back(Air(sp.gaps[i]));
    x += s + sp.gaps[i];
  }
  // The last channel: a fold (mirror or right-angle prism) of the last cube's size.
  const double s_fold = sp.cube_sizes.back();
  PlannedChannel last;
  last.name = Concat("ch", sp.num_channels);
  last.kind = sp.kinds.empty() ? ChannelKind::kFresnel : sp.kinds.back();
  last.path = through;
  if (sp.last_fold == "prism") {
    last.path.push_back(Glass(s_fold, n));
    last.path.push_back(Air(axis_to_detector - 0.5 * s_fold));
  } else {
    last.path.push_back(Air(0.5 * s_fold));
    last.path.push_back(FlatMirror());
    last.path.push_back(Air(axis_to_detector));
  }
  last.flux = transmitted;
  last.fold_x = x + 0.5 * s_fold;
  last.key = "splitter.gaps";
  out.push_back(std::move(last));
  return out;
}

std::vector<PlannedChannel> ExplicitChannels(const SplitterConfig& sp) {
  std::vector<PlannedChannel> out;
  double given = 0.0;
  int unspecified = 0;
  for (const ExplicitChannel& ch : sp.channels) {
    if (ch.flux_fraction) given += *ch.flux_fraction;
    else ++unspecified;
  }
  if (given > 1.0 + 1e-9) {
    throw LayoutError("splitter.channel", Concat("flux fractions add to ", given,
                                                 ": they must add to at most 1"));
  }
  const double share = unspecified > 0 ? (1.0 - given) / unspecified : 0.0;
  for (size_t i = 0; i < sp.channels.size(); ++i) {
    const ExplicitChannel& ch = sp.channels[i];
    out.push_back({ch.name, ch.kind, ch.path, ch.flux_fraction.value_or(share), 0.0,
                   Concat("splitter.channel[", i + 1, "]")});
  }
  return out;
}

std::vector<PlannedChannel> PlannedChannels(const SplitterConfig& sp) {
  return sp.layout == SplitterConfig::Layout::kCascade ? CascadeChannels(sp) : ExplicitChannels(sp);
}

// Channel i's path to the detector: the drawn path, then a measured
// detector-plane error as air after it.
std::vector<PathSegment> DetectorPath(const PlannedChannel& p, const CalibrationConfig& cal, size_t i) {
  std::vector<PathSegment> path = p.path;
  if (const double dz = CalibrationConfig::At(cal.z_offset, i, 0.0); dz != 0.0) path.push_back(Air(dz));
  return path;
}

bool Overlap(const Roi& a, const Roi& b) {
  return a.x < b.x + b.size && b.x < a.x + a.size && a.y < b.y + b.size && b.y < a.y + a.size;
}

std::string Describe(const Roi& r) {
  return Concat("x ", r.x, "..", r.x + r.size - 1, ", y ", r.y, "..", r.y + r.size - 1);
}

}  // namespace

bool DmActuatorActive(const std::string& mask, int n, int r, int c) {
  if (mask == "square") return true;
  if (mask == "square-minus-corners") {
    const bool edge_r = r == 0 || r == n - 1;
    const bool edge_c = c == 0 || c == n - 1;
    return !(edge_r && edge_c);
  }
  // "circle": distances in pitches from the array centre.
  const double dr = r - 0.5 * (n - 1);
  const double dc = c - 0.5 * (n - 1);
  return std::hypot(dr, dc) <= 0.5 * n;
}

int DmActiveActuatorCount(const DmConfig& dm) {
  int count = 0;
  for (int r = 0; r < dm.actuators_across; ++r) {
    for (int c = 0; c < dm.actuators_across; ++c) count += DmActuatorActive(dm.mask, dm.actuators_across, r, c);
  }
  return count;
}

std::vector<ChannelPlane> ChannelPlanes(const Scene& scene) {
  const Abcd lens = LensMatrix(scene.lens);
  const std::vector<PlannedChannel> planned = PlannedChannels(scene.splitter);
  const std::vector<double>& z_offset = scene.calibration.z_offset;
  if (!z_offset.empty() && z_offset.size() != planned.size()) {
    throw LayoutError("calibration.z_offset", Concat("calibration.z_offset has ", z_offset.size(),
                                                     " entries: give one per channel (", planned.size(), ")"));
  }
  std::vector<ChannelPlane> planes;
  for (size_t i = 0; i < planned.size(); ++i) {
    planes.push_back({planned[i].kind, PathMatrix(DetectorPath(planned[i], scene.calibration, i)) * lens});
  }
  return planes;
}

bool ChannelPlaneAccepted(const ChannelPlane& plane) {
  const Abcd& m = plane.matrix;
  if (!m.AllFinite() || std::abs(m.Determinant() - 1.0) > 1e-9 || m.b == 0.0) return false;
  return plane.kind == ChannelKind::kFresnel ? std::abs(m.a) >= kFocusTolerance
                                             : std::abs(m.a) < kFocalTolerance;
}

double DepthOfFocus(const SensorLayout& layout) {
  if (layout.lens.c == 0.0) return 0.0;  // no focusing power: no focus to be near
  const double f_number = std::abs(-1.0 / layout.lens.c) / (2.0 * layout.pupil_radius);
  return 2.0 * layout.wavelength * f_number * f_number;
}

SensorLayout DeriveLayout(const Scene& scene) {
  SensorLayout layout;
  layout.lens = LensMatrix(scene.lens);
  layout.pupil_radius = 0.5 * scene.relay.beam_diameter;
  layout.wavelength = scene.source.wavelength;
  const SplitterConfig& sp = scene.splitter;
  const std::vector<PlannedChannel> planned = PlannedChannels(sp);

  const DetectorConfig& det = scene.detector;
  const CalibrationConfig& cal = scene.calibration;
  for (const auto& [key, list] : {std::pair{"calibration.z_offset", &cal.z_offset},
                                  {"calibration.shift_x", &cal.shift_x},
                                  {"calibration.shift_y", &cal.shift_y},
                                  {"calibration.rotation", &cal.rotation},
                                  {"calibration.pixel_scale", &cal.pixel_scale},
                                  {"calibration.flux", &cal.flux}}) {
    if (!list->empty() && list->size() != planned.size()) {
      throw LayoutError(key, Concat(key, " has ", list->size(), " entries: give one per channel (",
                                    planned.size(), ")"));
    }
  }
  double max_beam = 0.0;
  size_t widest = 0;  // the channel with the largest beam
  for (size_t i = 0; i < planned.size(); ++i) {
    PlannedChannel p = planned[i];
    if (!p.path.empty() && p.path.back().kind == Kind::kGlass) {
      throw LayoutError(p.key, Concat("channel ", i + 1, " (", p.name, ") ends inside glass: the "
                                      "detector must sit in air after the last segment"));
    }
    p.path = DetectorPath(p, cal, i);
    ChannelLayout ch;
    ch.name = p.name;
    ch.kind = p.kind;
    ch.path = p.path;
    ch.path_text = PathText(p.path);
    for (const PathSegment& s : p.path) {
      if (s.kind == Kind::kAir || s.kind == Kind::kGlass) {
        ch.physical_length += s.length;
        ch.reduced_length += s.kind == Kind::kGlass ? s.length / s.index : s.length;
      }
    }
    const Abcd m = PathMatrix(p.path) * layout.lens;
    try {
      ch.optics = AnalyseChannel(m, ch.reduced_length, layout.wavelength, layout.pupil_radius);
    } catch (const InvalidArgument& e) {
      throw LayoutError(p.key, Concat("channel ", i + 1, " (", p.name, "): ", e.what()));
    }
    const double a = m.a;
    if (!ChannelPlaneAccepted({p.kind, m})) {
      // AnalyseChannel has refused a matrix of the wrong form: only the regime is left.
      throw LayoutError(p.key, p.kind == ChannelKind::kFresnel
                                   ? Concat("channel ", i + 1, " (", p.name, ") is at the focus (A = ", a,
                                            "): a Fresnel channel needs its plane away from focus; "
                                            "move it or declare kind = \"focal\"")
                                   : Concat("channel ", i + 1, " (", p.name, ") is declared focal but "
                                            "A = ", a, " (not at the focus; |A| must be < 1e-3)"));
    }
    if (p.kind == ChannelKind::kFocal) {
      ch.optics.regime = Regime::kAtFocus;
      ch.optics.z_eff.reset();
      ch.optics.scale.reset();
      ch.optics.sampling_limit.reset();
      ch.optics.fresnel_number = 0.0;
    }
    ch.flux_fraction = p.flux;
    ch.fold_x = p.fold_x;
    ch.detector_sampling_limit = layout.wavelength * std::abs(m.b) / (2.0 * layout.pupil_radius);
    // A focal spot is a few lambda f/# across; 20 Airy radii bound the ROI it needs.
    const double focal_spot = 20.0 * 1.22 * layout.wavelength * std::abs(m.b) /
                              (2.0 * layout.pupil_radius);
    const double beam = ch.optics.regime == Regime::kAtFocus ? focal_spot : ch.optics.beam_diameter;
    ch.beam_pixels = beam / det.pixel_pitch;
    if (beam > max_beam) widest = i;
    max_beam = std::max(max_beam, beam);
    layout.channels.push_back(std::move(ch));
  }

  // ROIs: one size for all channels (the retrieval's common grid wants it).
  // No detector comes near a million pixels across: such a beam (or a ROI
  // that far from the chip) is a mistake in the paths, reported at them.
  constexpr double kMaxPixels = 1 << 20;
  const double side = det.roi_margin * max_beam / det.pixel_pitch;
  if (!(side <= kMaxPixels)) {
    throw LayoutError(planned[widest].key,
                      Concat("channel ", widest + 1, " (", planned[widest].name, "): its beam is ",
                             max_beam, " m across on the detector, a ROI of ", side,
                             " pixels (detector.roi_margin x beam / detector.pixel_pitch); no "
                             "detector is that large: check the lens and the paths"));
  }
  int size = static_cast<int>(std::ceil(side));
  size = std::max(16, size + (size % 2));
  const int count = static_cast<int>(layout.channels.size());
  double mean_fold = 0.0;
  for (const ChannelLayout& ch : layout.channels) mean_fold += ch.fold_x / count;
  // Explicit paths: side by side with a 10 % gap, as many to a row as fit
  // across the chip (at least one), rows stacked; all centred on the chip.
  const double spacing = 1.1 * size;
  const int per_row = std::clamp(static_cast<int>(det.nx / spacing), 1, std::max(count, 1));
  const int rows = (count + per_row - 1) / per_row;
  for (int i = 0; i < count; ++i) {
    ChannelLayout& ch = layout.channels[i];
    double cx = 0.0, cy = det.ny / 2.0;
    if (sp.layout == SplitterConfig::Layout::kCascade) {
      cx = det.nx / 2.0 + (ch.fold_x - mean_fold) / det.pixel_pitch;
    } else {
      const int row = i / per_row, column = i % per_row;
      const int in_row = std::min(per_row, count - row * per_row);
      cx = det.nx / 2.0 + (column - 0.5 * (in_row - 1)) * spacing;
      cy = det.ny / 2.0 + (row - 0.5 * (rows - 1)) * spacing;
    }
    if (!(std::abs(cx) <= kMaxPixels && std::abs(cy) <= kMaxPixels)) {
      throw LayoutError(planned[i].key, Concat("channel ", i + 1, " (", ch.name, ") meets the detector ",
                                               std::abs(cx - det.nx / 2.0), " pixels from the chip's "
                                               "centre; no detector is that large: check the gaps"));
    }
    ch.roi = {static_cast<int>(std::lround(cx - 0.5 * size)),
              static_cast<int>(std::lround(cy - 0.5 * size)), size};
  }
  std::vector<bool> overridden(count, false);
  for (size_t k = 0; k < det.rois.size(); ++k) {
    const RoiOverride& o = det.rois[k];
    layout.channels[o.channel - 1].roi = {o.x, o.y, o.size};
    overridden[o.channel - 1] = true;
  }
  auto roi_key = [&](int channel) {
    for (size_t k = 0; k < det.rois.size(); ++k) {
      if (det.rois[k].channel == channel + 1) return Concat("detector.roi[", k + 1, "]");
    }
    return std::string("detector.size");
  };
  for (int i = 0; i < count; ++i) {
    const Roi& r = layout.channels[i].roi;
    if (r.x < 0 || r.y < 0 || r.x + r.size > det.nx || r.y + r.size > det.ny) {
      const std::string problem = Concat("channel ", i + 1, " ROI (", Describe(r), ") leaves the ",
                                         det.nx, "x", det.ny, " detector");
      if (overridden[i]) throw LayoutError(roi_key(i), problem + ": move or shrink it");
      layout.roi_problems.push_back(problem);
    }
    for (int j = 0; j < i; ++j) {
      if (!Overlap(r, layout.channels[j].roi)) continue;
      const std::string problem = Concat("channel ", j + 1, " and ", i + 1, " ROIs overlap (",
                                         Describe(layout.channels[j].roi), " and ", Describe(r), ")");
      if (overridden[i] || overridden[j]) {
        throw LayoutError(roi_key(overridden[i] ? i : j), problem + ": move one of them");
      }
      layout.roi_problems.push_back(problem);
    }
  }

  // Footprint.
  Footprint& fp = layout.footprint;
  double max_z_eff = 0.0;
  for (const ChannelLayout& ch : layout.channels) {
    if (ch.optics.z_eff) max_z_eff = std::max(max_z_eff, std::abs(*ch.optics.z_eff));
  }
  if (sp.layout == SplitterConfig::Layout::kCascade) {
    const double s_max = *std::max_element(sp.cube_sizes.begin(), sp.cube_sizes.end());
    const double total = std::accumulate(sp.cube_sizes.begin(), sp.cube_sizes.end(), 0.0) +
                         std::accumulate(sp.gaps.begin(), sp.gaps.end(), 0.0) + sp.cube_sizes.back();
    fp.length = total;
    fp.height = s_max + sp.detector_gap;
    fp.width = s_max;
    fp.sensor_length = sp.lens_to_first_cube + total;
  } else {
    // No geometry given: the beam envelope along the longest path.
    double longest = 0.0;
    for (const ChannelLayout& ch : layout.channels) longest = std::max(longest, ch.physical_length);
    fp.length = longest;
    fp.height = fp.width = scene.relay.beam_diameter;
    fp.sensor_length = longest;
  }
  fp.volume = fp.length * fp.height * fp.width;
  fp.free_space_length = max_z_eff;
  fp.free_space_volume = max_z_eff * fp.height * fp.width;
  return layout;
}

}  // namespace nlcs
