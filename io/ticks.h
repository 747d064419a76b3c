// Axis ticks at round values, shared by the PNG pictures' spatial axes and
// colour bars (io/png.h) and the SVG line plots (io/svg_plot.h).
#pragma once

#include <string>
#include <vector>

namespace nlcs::internal {

// Multiples of 1, 2 or 5 x 10^k in [lo, hi] (lo < hi), 4 to 8 of them.
std::vector<double> LinearTicks(double lo, double hi);

// For a log axis over [lo, hi] (0 < lo < hi): decades when there are 3 or
// more (every few when there are many, with unlabelled 2..9 x 10^k between
// them in `minor` otherwise). Else 1-2-5 x 10^k if that gives 3 ticks, or
// 1..9 x 10^k, with the other 1..9 x 10^k in `minor`; over less than two of
// those, linear ticks.
void LogTicks(double lo, double hi, std::vector<double>* major, std::vector<double>* minor);

// "%.3g", with -0 shown as 0 and round-off within 1e-9 * span of zero snapped to it.
std::string TickLabel(double value, double span);

}  // namespace nlcs::internal
