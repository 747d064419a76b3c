#include "io/ticks.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <initializer_list>

namespace nlcs::internal {

std::string TickLabel(double value, double span) {
  if (std::abs(value) < 1e-9 * span) value = 0.0;
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", value + 0.0);
  return b;
}

std::vector<double> LinearTicks(double lo, double hi) {
  const double raw = (hi - lo) / 5.0;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / magnitude;
  const double step = (r < 1.5 ? 1.0 : r < 3.0 ? 2.0 : r < 7.0 ? 5.0 : 10.0) * magnitude;
  const double slack = 1e-9 * (hi - lo);  // round-off must not drop a tick at an end
  std::vector<double> ticks;
  const double first = std::ceil((lo - slack) / step);
  // The cap stops a range too narrow for its magnitude (k + 1 == k) looping.
  for (int k = 0; k < 10 && (first + k) * step <= hi + slack; ++k)
    ticks.push_back((first + k) * step);
  return ticks;
}

void LogTicks(double lo, double hi, std::vector<double>* major, std::vector<double>* minor) {
  const double a = std::log10(lo), b = std::log10(hi);
  const double slack = 1e-9 * (b - a);
  const auto inside = [&](double v) {
    const double l = std::log10(v);
    return l >= a - slack && l <= b + slack;
  };
  const auto multiples = [&](std::initializer_list<int> mantissas) {
    std::vector<double> out;
    for (int k = static_cast<int>(std::floor(a)); k <= static_cast<int>(std::ceil(b)); ++k) {
      for (const int m : mantissas) {
        const double v = m * std::pow(10.0, k);
        if (inside(v)) out.push_back(v);
      }
    }
    return out;
  };
  const int first = static_cast<int>(std::ceil(a - slack));
  const int last = static_cast<int>(std::floor(b + slack));
  if (last - first >= 2) {
    const int step = std::max(1, (last - first + 5) / 6);  // at most 7 labels
    for (int k = first; k <= last; k += step) major->push_back(std::pow(10.0, k));
    if (step == 1) *minor = multiples({2, 3, 4, 5, 6, 7, 8, 9});
    return;
  }
  *major = multiples({1, 2, 5});
  if (major->size() < 3) *major = multiples({1, 2, 3, 4, 5, 6, 7, 8, 9});
  if (major->size() < 2) {
    *major = LinearTicks(lo, hi);
    return;
  }
  for (const double v : multiples({1, 2, 3, 4, 5, 6, 7, 8, 9})) {
    if (std::find(major->begin(), major->end(), v) == major->end()) minor->push_back(v);
  }
}

}  // namespace nlcs::internal
