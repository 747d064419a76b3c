// Line plots as SVG (vector, for talks and papers): the one line-plot writer
// of nlcs, used by `nlcs loop --png` (residual and Strehl against time) and
// `nlcs sweep --plot` (a metric against an axis, with error bars over seeds).
// Images (phase maps) stay PNG (io/png.h).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/files.h"

namespace nlcs {

// One curve: points (x[i], y[i]) joined in the order given. A point with a
// non-finite x or y (or a value <= 0 on a log axis) is skipped and leaves a
// gap; a drawable point with no drawable neighbour is drawn as a dot.
struct PlotSeries {
  PlotSeries() = default;
  PlotSeries(std::string label_, std::vector<double> x_, std::vector<double> y_,
             std::vector<double> y_error_ = {}, bool markers_ = false)
      : label(std::move(label_)),
        x(std::move(x_)),
        y(std::move(y_)),
        y_error(std::move(y_error_)),
        markers(markers_) {}

  std::string label;  // legend entry; empty = not in the legend
  std::vector<double> x, y;
  // Empty, or one half-length per point: a bar from y - e to y + e (none
  // where e is 0 or not finite). Part of the data range.
  std::vector<double> y_error;
  bool markers = false;  // a dot at every drawable point
};

struct PlotAxis {
  PlotAxis() = default;
  PlotAxis(std::string label_, std::string units_, bool log_ = false)
      : label(std::move(label_)), units(std::move(units_)), log(log_) {}

  std::string label;  // e.g. "time"
  std::string units;  // e.g. "ms", shown as "time (ms)"; empty for a pure number
  bool log = false;   // decades; values <= 0 are then skipped like NaN
  // The range; lines leaving it are clipped at the frame. By default the
  // drawable data's range with 5% to spare at each end (in log10 on a log
  // axis), except x of plots without markers or error bars, which spans the
  // data exactly; a single value gets a range about it. Finite, min < max, > 0 on a
  // log axis.
  std::optional<double> min, max;
};

struct SvgPlotOptions {
  std::string title;  // above the plot
  PlotAxis x, y;
  std::string legend_title;  // first line of the legend (e.g. the key the lines differ in)
  // The data area in SVG units (px at 100%), each in [64, 8192]; the axes,
  // labels and legend are laid out around it, and the viewBox holds all.
  int plot_width = 560, plot_height = 340;
};

// The SVG text of the plot: every series in its own colour (matplotlib's
// tab10), a frame with ticks at 1, 2 or 5 x 10^k (decades on a log axis,
// 1-2-5 x 10^k within less than two), grid lines, tick labels ("%.3g"),
// axis labels with units, the title, and a legend of the labelled series to
// the right of the plot, clear of the data and of every label. Elements
// carry classes for readers: rect.frame (with data-x-min, data-x-max,
// data-y-min, data-y-max: the axis ranges), g.series (data-label),
// text.x-tick, text.y-tick, text.x-label, text.y-label, text.title,
// g.legend with rect.legend-box. `path` only names errors.
// Throws InvalidArgument for no series, a series with no points, lengths
// that differ, no drawable point, bad options, or a range too wide to draw.
std::string RenderSvgPlot(const std::string& path, const std::vector<PlotSeries>& series,
                          const SvgPlotOptions& options);

// RenderSvgPlot written to target through an AtomicFile (core/files.h).
void WriteSvgPlot(const OutputTarget& target, const std::vector<PlotSeries>& series,
                  const SvgPlotOptions& options);

// Width in SVG units that text of `chars` code points at `font_size` is laid
// out with (0.62 em each: above the mean advance of DejaVu Sans and Liberation
// Sans for digits and lower case), exposed so tests check overlaps with it.
double SvgTextWidth(std::size_t chars, double font_size);

}  // namespace nlcs
