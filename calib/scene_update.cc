#include "calib/scene_update.h"

#include <cmath>
#include <iomanip>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "scene/parse.h"
#include "scene/text_edit.h"
#include "scene/units.h"

namespace nlcs {
namespace {

std::string Number(double v) { return FormatQuantity(v, Dimension::kDimensionless); }

template <typename F>
std::string List(const std::vector<double>& v, F format) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format(v[i]);
  return s + "]";
}

}  // namespace

std::string UpdateSceneText(const std::string& original, const std::string& origin,
                            const std::string& base_dir, const Scene& calibrated,
                            const std::string& header_comment,
                            const std::map<std::string, double>& sigmas) {
  std::vector<std::string> lines = SplitSceneLines(original);
  auto length = [](double v) { return "\"" + FormatQuantity(v, Dimension::kLength) + "\""; };
  auto angle = [](double v) { return "\"" + FormatQuantity(v, Dimension::kAngle) + "\""; };
  // Uncertainties to two significant digits.
  auto significant = [](double v) { return Concat(std::setprecision(2), v); };
  auto bare_length = [&](double v) { return significant(v * 1e6) + " um"; };
  auto bare_angle = [&](double v) { return significant(v * 180.0 / M_PI) + " deg"; };
  // "1-sigma X" for a fitted name, "" without one.
  auto sigma_of = [&](const std::string& name, auto format) -> std::string {
    const auto it = sigmas.find(name);
    return it == sigmas.end() ? std::string() : "1-sigma " + format(it->second);
  };
  // "1-sigma [a, b, held, ...]" over name[1..n], "" if none is fitted.
  auto sigma_list = [&](const std::string& name, size_t n, auto format) -> std::string {
    std::string s;
    bool any = false;
    for (size_t i = 0; i < n; ++i) {
      const auto it = sigmas.find(Concat(name, "[", i + 1, "]"));
      any |= it != sigmas.end();
      s += (i ? ", " : "") + (it == sigmas.end() ? std::string("held") : format(it->second));
    }
    return any ? "1-sigma [" + s + "]" : std::string();
  };
  // `assignment` with `note` joined to its comment (or starting one).
  auto with_note = [](const std::string& assignment, const std::string& comment,
                      const std::string& note) {
    std::string c = comment;
    if (!note.empty()) c += (c.empty() ? "" : "; ") + note;
    return c.empty() ? assignment : assignment + "   # " + c;
  };

  if (calibrated.lens.focal_length) {
    const std::string f = length(*calibrated.lens.focal_length);
    const std::string note = sigma_of("focal_length", bare_length);
    if (ReplaceSceneValue(lines, origin, "lens", "focal_length", f)) {
      if (!note.empty()) {
        // The line as rewritten: its own comment (if any) gains the uncertainty.
        for (std::string& l : lines) {
          if (l.find(f) == std::string::npos || TrimBlanks(l).rfind("focal_length", 0) != 0) continue;
          l += l.find('#') == std::string::npos ? "   # calibrated, " + note : "  (calibrated, " + note + ")";
          break;
        }
      }
    } else {
      AddToSceneTable(lines, "lens", with_note("focal_length = " + f, "calibrated by nlcs calibrate", note));
    }
  }
  if (!calibrated.detector.rois.empty()) {
    std::string rois = "[";
    for (size_t i = 0; i < calibrated.detector.rois.size(); ++i) {
      const RoiOverride& r = calibrated.detector.rois[i];
      rois += Concat(i ? ", " : "", "{channel = ", r.channel, ", x = ", r.x, ", y = ", r.y,
                     ", size = ", r.size, "}");
    }
    rois += "]";
    if (!ReplaceSceneValue(lines, origin, "detector", "roi", rois)) {
      AddToSceneTable(lines, "detector", "roi = " + rois + "   # the ROIs the calibration measured in");
    }
  }
  RemoveSceneTable(lines, "calibration");
  RemoveSceneTable(lines, "dm.registration");
  RemoveSceneInlineTable(lines, origin, "dm.registration");
  while (!lines.empty() && TrimBlanks(lines.back()).empty()) lines.pop_back();

  const CalibrationConfig& c = calibrated.calibration;
  lines.push_back("");
  for (const std::string& l : SplitSceneLines(header_comment)) lines.push_back("# " + l);
  lines.push_back("[calibration]");
  auto add = [&](const std::string& key, const std::vector<double>& v, auto format,
                 const std::string& comment, auto sigma_format) {
    if (v.empty()) return;
    lines.push_back(with_note(key + " = " + List(v, format), comment, sigma_list(key, v.size(), sigma_format)));
  };
  add("z_offset", c.z_offset, length, "detector plane beyond its drawn position", bare_length);
  add("shift_x", c.shift_x, Number, "pixels, channel axis minus ROI centre", significant);
  add("shift_y", c.shift_y, Number, "pixels", significant);
  add("rotation", c.rotation, angle, "relative to channel 1", bare_angle);
  add("pixel_scale", c.pixel_scale, Number, "", significant);
  add("flux", c.flux, Number, "measured over nominal", significant);
  if (calibrated.dm.enabled) {
    const DmRegistration& g = calibrated.dm.registration;
    lines.push_back("");
    lines.push_back("[dm.registration]");
    const std::string sx = sigma_of("dm.shift_x", significant), sy = sigma_of("dm.shift_y", significant);
    lines.push_back(with_note("shift = [" + Number(g.shift_x) + ", " + Number(g.shift_y) + "]", "actuator pitches",
                              sx.empty() && sy.empty() ? std::string()
                                                       : "1-sigma [" + (sx.empty() ? "held" : sx.substr(8)) +
                                                             ", " + (sy.empty() ? "held" : sy.substr(8)) + "]"));
    lines.push_back(with_note("rotation = " + angle(g.rotation), "", sigma_of("dm.rotation", bare_angle)));
    lines.push_back(with_note("magnification = " + Number(g.magnification), "", sigma_of("dm.magnification", significant)));
  }
  const std::string text = JoinSceneLines(lines);

  // Parse it back: the file must say exactly what was fitted.
  const Scene back = ParseSceneText(text, origin, {}, base_dir);
  auto close = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(1.0, std::abs(b)); };
  bool same = back.lens.focal_length.has_value() == calibrated.lens.focal_length.has_value() &&
              (!back.lens.focal_length || close(*back.lens.focal_length, *calibrated.lens.focal_length)) &&
              back.calibration.z_offset.size() == c.z_offset.size() &&
              close(back.dm.registration.rotation, calibrated.dm.registration.rotation);
  for (size_t i = 0; same && i < c.z_offset.size(); ++i) same = close(back.calibration.z_offset[i], c.z_offset[i]);
  if (!same) {
    throw Error(Concat(origin, ": the updated scene does not read back the fitted values (an nlcs "
                               "bug; please report it with the scene file)"));
  }
  return text;
}

}  // namespace nlcs
