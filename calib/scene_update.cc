#include "calib/scene_update.h"

#include <cmath>
#include <iomanip>
#include <sstream>
#include <toml++/toml.h>
#include <vector>

#include "core/error.h"
#include "scene/parse.h"
#include "scene/units.h"

namespace nlcs {
namespace {

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string JoinLines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

// The table header a line opens ("lens" for "[lens]  # ..."), or "" for none.
std::string HeaderOf(const std::string& line) {
  const std::string t = Trim(line);
  if (t.size() < 3 || t[0] != '[' || t[1] == '[') return "";
  const size_t close = t.find(']');
  if (close == std::string::npos) return "";
  return Trim(t.substr(1, close - 1));
}
bool IsAnyHeader(const std::string& line) { return !Trim(line).empty() && Trim(line)[0] == '['; }

// Removes the [section] table (its header to the next header) if present.
void RemoveSection(std::vector<std::string>& lines, const std::string& section) {
  for (size_t i = 0; i < lines.size(); ++i) {
    if (HeaderOf(lines[i]) != section) continue;
    size_t end = i + 1;
    while (end < lines.size() && !IsAnyHeader(lines[end])) ++end;
    lines.erase(lines.begin() + i, lines.begin() + end);
    return;
  }
}

// Replaces the value of `table.key` where the file sets it; false if it does not.
bool ReplaceValue(std::vector<std::string>& lines, const std::string& origin,
                  const std::string& table, const std::string& key, const std::string& value) {
  const std::string text = JoinLines(lines);
  toml::table doc;
  try {
    doc = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    throw SceneError(Concat(origin, ":", e.source().begin.line, ":", e.source().begin.column,
                            ": ", e.description()));
  }
  const toml::node* node = doc.at_path(table + "." + key).node();
  if (!node) return false;
  const toml::source_region& r = node->source();
  if (r.begin.line == 0 || r.end.line == 0) return false;
  const size_t b_line = r.begin.line - 1, e_line = r.end.line - 1;
  const std::string head = lines[b_line].substr(0, r.begin.column - 1);
  const std::string tail = lines[e_line].substr(std::min<size_t>(r.end.column - 1, lines[e_line].size()));
  lines.erase(lines.begin() + b_line + 1, lines.begin() + e_line + 1);
  lines[b_line] = head + value + tail;
  return true;
}

// Removes an inline `key = {...}` assignment of `path` (a table header form
// is RemoveSection's job).
void RemoveInline(std::vector<std::string>& lines, const std::string& origin, const std::string& path) {
  toml::table doc;
  try {
    doc = toml::parse(JoinLines(lines), origin);
  } catch (const toml::parse_error&) {
    return;  // reported by ReplaceValue / the final parse
  }
  const toml::node* node = doc.at_path(path).node();
  if (!node || !node->is_table() || !node->as_table()->is_inline()) return;
  const toml::source_region& r = node->source();
  if (r.begin.line == 0) return;
  lines.erase(lines.begin() + (r.begin.line - 1), lines.begin() + r.end.line);
}

// Adds `key = value` under [section] (after its header), or a new table at the end.
void AddToSection(std::vector<std::string>& lines, const std::string& section,
                  const std::string& assignment) {
  for (size_t i = 0; i < lines.size(); ++i) {
    if (HeaderOf(lines[i]) == section) {
      lines.insert(lines.begin() + i + 1, assignment);
      return;
    }
  }
  lines.push_back("");
  lines.push_back("[" + section + "]");
  lines.push_back(assignment);
}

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
  std::vector<std::string> lines = SplitLines(original);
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
    if (ReplaceValue(lines, origin, "lens", "focal_length", f)) {
      if (!note.empty()) {
        // The line as rewritten: its own comment (if any) gains the uncertainty.
        for (std::string& l : lines) {
          if (l.find(f) == std::string::npos || Trim(l).rfind("focal_length", 0) != 0) continue;
          l += l.find('#') == std::string::npos ? "   # calibrated, " + note : "  (calibrated, " + note + ")";
          break;
        }
      }
    } else {
      AddToSection(lines, "lens", with_note("focal_length = " + f, "calibrated by nlcs calibrate", note));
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
    if (!ReplaceValue(lines, origin, "detector", "roi", rois)) {
      AddToSection(lines, "detector", "roi = " + rois + "   # the ROIs the calibration measured in");
    }
  }
  RemoveSection(lines, "calibration");
  RemoveSection(lines, "dm.registration");
  RemoveInline(lines, origin, "dm.registration");
  while (!lines.empty() && Trim(lines.back()).empty()) lines.pop_back();

  const CalibrationConfig& c = calibrated.calibration;
  lines.push_back("");
  for (const std::string& l : SplitLines(header_comment)) lines.push_back("# " + l);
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
  const std::string text = JoinLines(lines);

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
