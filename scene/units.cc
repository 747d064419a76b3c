#include "scene/units.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "core/error.h"

namespace nlcs {
namespace {

struct Unit {
  const char* name;
  double factor;  // SI per unit
};

const std::vector<Unit>& Units(Dimension dimension) {
  static const std::vector<Unit> length = {{"m", 1.0},     {"cm", 1e-2},   {"mm", 1e-3},
                                           {"um", 1e-6},   {"µm", 1e-6},   {"μm", 1e-6},   {"nm", 1e-9},
                                           {"km", 1e3},    {"in", 0.0254}};
  static const std::vector<Unit> angle = {{"rad", 1.0},
                                          {"mrad", 1e-3},
                                          {"urad", 1e-6},
                                          {"deg", M_PI / 180.0},
                                          {"arcmin", M_PI / (180.0 * 60.0)},
                                          {"arcsec", M_PI / (180.0 * 3600.0)}};
  static const std::vector<Unit> time = {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"ns", 1e-9}};
  static const std::vector<Unit> speed = {{"m/s", 1.0}, {"km/s", 1e3}, {"mm/s", 1e-3}};
  static const std::vector<Unit> frequency = {{"Hz", 1.0}, {"kHz", 1e3}, {"MHz", 1e6}};
  static const std::vector<Unit> none = {};
  switch (dimension) {
    case Dimension::kLength: return length;
    case Dimension::kAngle: return angle;
    case Dimension::kTime: return time;
    case Dimension::kSpeed: return speed;
    case Dimension::kFrequency: return frequency;
    case Dimension::kDimensionless: return none;
  }
  return none;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

const char* DimensionName(Dimension dimension) {
  switch (dimension) {
    case Dimension::kLength: return "length";
    case Dimension::kAngle: return "angle";
    case Dimension::kTime: return "time";
    case Dimension::kSpeed: return "speed";
    case Dimension::kFrequency: return "frequency";
    case Dimension::kDimensionless: return "dimensionless";
  }
  return "?";
}

const char* SiUnit(Dimension dimension) {
  switch (dimension) {
    case Dimension::kLength: return "m";
    case Dimension::kAngle: return "rad";
    case Dimension::kTime: return "s";
    case Dimension::kSpeed: return "m/s";
    case Dimension::kFrequency: return "Hz";
    case Dimension::kDimensionless: return "";
  }
  return "";
}

std::string UnitList(Dimension dimension) {
  std::string list;
  for (const Unit& u : Units(dimension)) {
    if (std::string_view(u.name) == "µm" || std::string_view(u.name) == "μm") continue;  // = um
    if (!list.empty()) list += ", ";
    list += u.name;
  }
  return list.empty() ? "none: a plain number" : list;
}

double ParseQuantity(std::string_view text, Dimension dimension) {
  std::string_view trimmed = Trim(text);
  // from_chars takes no leading '+', which TOML numbers may have.
  if (!trimmed.empty() && trimmed.front() == '+') trimmed.remove_prefix(1);
  double value = 0.0;
  const char* begin = trimmed.data();
  const char* end = trimmed.data() + trimmed.size();
  auto [ptr, ec] = std::from_chars(begin, end, value);
  if (ec != std::errc() || ptr == begin) {
    throw InvalidArgument(Concat("'", text, "' is not a ", DimensionName(dimension),
                                 ": expected a number and a unit (", UnitList(dimension), ")"));
  }
  if (!std::isfinite(value)) {
    throw InvalidArgument(Concat("'", text, "' is not finite"));
  }
  const std::string_view unit = Trim(std::string_view(ptr, end - ptr));
  if (unit.empty()) return value;  // plain SI number
  for (const Unit& u : Units(dimension)) {
    if (unit != u.name) continue;
    // "1e308 km" is finite as written but not in SI.
    if (!std::isfinite(value * u.factor)) {
      throw InvalidArgument(Concat("'", text, "' is not finite in ", SiUnit(dimension)));
    }
    return value * u.factor;
  }
  if (dimension == Dimension::kDimensionless) {
    throw InvalidArgument(Concat("'", text, "': this quantity takes a plain number, no unit"));
  }
  throw InvalidArgument(Concat("'", text, "': unknown ", DimensionName(dimension), " unit '", unit,
                               "' (use ", UnitList(dimension), ")"));
}

std::string FormatQuantity(double si_value, Dimension dimension) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.17g", si_value);
  // Shortest form that round-trips, for readability.
  for (int precision = 6; precision <= 17; ++precision) {
    char shorter[64];
    std::snprintf(shorter, sizeof shorter, "%.*g", precision, si_value);
    if (std::strtod(shorter, nullptr) == si_value) {
      std::snprintf(buffer, sizeof buffer, "%s", shorter);
      break;
    }
  }
  std::string out = buffer;
  const char* unit = SiUnit(dimension);
  if (*unit != '\0') out += std::string(" ") + unit;
  return out;
}

}  // namespace nlcs
