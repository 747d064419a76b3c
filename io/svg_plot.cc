#include "io/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "core/format.h"
#include "io/ticks.h"

namespace nlcs {
namespace {

using internal::LinearTicks;
using internal::LogTicks;
using internal::TickLabel;

constexpr double kFont = 12.0, kTitleFont = 14.0;  // SVG units
constexpr double kMargin = 10.0, kTick = 5.0, kGap = 4.0, kRow = 16.0;
constexpr double kSample = 22.0;  // legend line sample length

// matplotlib's tab10 cycle.
constexpr const char* kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

std::size_t CodePoints(const std::string& s) {
  std::size_t n = 0;
  for (const char c : s) n += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  return n;
}

std::string Xml(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else if (c == '"')
      out += "&quot;";
    else
      out += c;
  }
  return out;
}

// A coordinate: 2 decimals are below a print's resolution.
std::string N(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v + 0.0);
  return b;
}

// Round-trip precision, for the ranges readers map points back with.
std::string Exact(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string AxisText(const PlotAxis& a) {
  return a.units.empty() ? a.label : Concat(a.label, " (", a.units, ")");
}

struct Axis {
  double lo = 0.0, hi = 1.0;
  bool log = false;
  // 0 at lo, 1 at hi.
  double Fraction(double v) const {
    return log ? (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo))
               : (v - lo) / (hi - lo);
  }
};

bool Drawable(double v, bool log) { return std::isfinite(v) && (!log || v > 0.0); }

std::string SeriesName(const PlotSeries& s, std::size_t k) {
  return s.label.empty() ? Concat("series ", k) : Concat("series ", k, " (\"", s.label, "\")");
}

void CheckOptions(const SvgPlotOptions& o) {
  const auto size = [](int v, const char* name) {
    if (v < 64 || v > 8192)
      throw InvalidArgument(Concat("SvgPlotOptions.", name, " = ", v, ": must be in [64, 8192]"));
  };
  size(o.plot_width, "plot_width");
  size(o.plot_height, "plot_height");
  for (const auto& [axis, name] : {std::pair{&o.x, "x"}, std::pair{&o.y, "y"}}) {
    for (const auto& [v, which] : {std::pair{&axis->min, "min"}, std::pair{&axis->max, "max"}}) {
      if (*v && !std::isfinite(**v)) {
        throw InvalidArgument(
            Concat("SvgPlotOptions.", name, ".", which, " = ", **v, ": must be finite"));
      }
      if (*v && axis->log && **v <= 0.0) {
        throw InvalidArgument(
            Concat("SvgPlotOptions.", name, ".", which, " = ", **v, ": must be > 0 on a log axis"));
      }
    }
  }
}

// min/max where given, else [lo, hi] widened by `pad` of its span at each
// end (in log10 on a log axis); a single value gets a span of its own.
Axis ChooseAxis(char name, const PlotAxis& given, double data_lo, double data_hi, double pad) {
  const bool log = given.log;
  double lo = log ? std::log10(data_lo) : data_lo;
  double hi = log ? std::log10(data_hi) : data_hi;
  if (lo == hi) {
    const double half = log ? std::log10(2.0) : lo == 0.0 ? 0.5 : 0.5 * std::abs(lo);
    lo -= half;
    hi += half;
  } else {
    const double margin = pad * (hi - lo);
    lo -= margin;
    hi += margin;
  }
  if (log) {
    lo = std::pow(10.0, lo);
    hi = std::pow(10.0, hi);
  }
  const Axis axis{given.min.value_or(lo), given.max.value_or(hi), log};
  if (!std::isfinite(axis.lo) || !std::isfinite(axis.hi) || !std::isfinite(axis.hi - axis.lo)) {
    throw InvalidArgument(Concat("SvgPlotOptions: ", name, " data from ", data_lo, " to ", data_hi,
                                 " is too wide to draw; set ", name, ".min and ", name, ".max"));
  }
  if (!(axis.lo < axis.hi)) {
    throw InvalidArgument(Concat(
        "SvgPlotOptions: ", name, " range min = ", axis.lo, ", max = ", axis.hi,
        ": min must be below max",
        given.min && given.max ? "" : Concat(" (set both ", name, ".min and ", name, ".max)")));
  }
  return axis;
}

void Ticks(const Axis& a, std::vector<double>* major, std::vector<double>* minor) {
  if (a.log) {
    LogTicks(a.lo, a.hi, major, minor);
  } else {
    *major = LinearTicks(a.lo, a.hi);
  }
}

// Clips the segment (x0, y0)-(x1, y1), in axis fractions, to the unit
// square (Cohen & Sutherland); false if none of it is inside. An endpoint
// beyond an edge moves along the segment onto it: precise even when it is
// astronomically far.
bool ClipSegment(double* x0, double* y0, double* x1, double* y1) {
  const auto to_edge = [](double* a, double* a_other, double b, double b_other, double edge,
                          bool beyond_is_above) {
    const auto beyond = [&](double v) { return beyond_is_above ? v > edge : v < edge; };
    if (!beyond(*a)) return true;
    if (beyond(b)) return false;
    *a_other = b_other + (*a_other - b_other) * ((edge - b) / (*a - b));
    *a = edge;
    return true;
  };
  for (int end = 0; end < 2; ++end) {
    double* ax = end == 0 ? x0 : x1;
    double* ay = end == 0 ? y0 : y1;
    const double bx = end == 0 ? *x1 : *x0, by = end == 0 ? *y1 : *y0;
    if (!to_edge(ax, ay, bx, by, 0.0, false) || !to_edge(ax, ay, bx, by, 1.0, true) ||
        !to_edge(ay, ax, by, bx, 0.0, false) || !to_edge(ay, ax, by, bx, 1.0, true)) {
      return false;
    }
  }
  const double slack = 1e-9;  // a segment passing outside a corner stays outside
  const auto inside = [&](double x, double y) {
    return x >= -slack && x <= 1 + slack && y >= -slack && y <= 1 + slack;
  };
  return inside(*x0, *y0) && inside(*x1, *y1);
}

struct Range {
  double x_lo, x_hi, y_lo, y_hi;
};

Range CheckSeries(const std::string& path, const std::vector<PlotSeries>& series,
                  const SvgPlotOptions& o) {
  if (series.empty()) throw InvalidArgument(Concat(path, ": no series to plot"));
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Range r{kInf, -kInf, kInf, -kInf};
  for (std::size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& s = series[k];
    if (s.x.size() != s.y.size()) {
      throw InvalidArgument(Concat(path, ": ", SeriesName(s, k), " has ", s.x.size(),
                                   " x values but ", s.y.size(), " y values"));
    }
    if (!s.y_error.empty() && s.y_error.size() != s.y.size()) {
      throw InvalidArgument(Concat(path, ": ", SeriesName(s, k), " has ", s.y.size(),
                                   " y values but ", s.y_error.size(), " error bars"));
    }
    if (s.x.empty()) throw InvalidArgument(Concat(path, ": ", SeriesName(s, k), " has no points"));
    bool any = false;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!Drawable(s.x[i], o.x.log) || !Drawable(s.y[i], o.y.log)) continue;
      any = true;
      r.x_lo = std::min(r.x_lo, s.x[i]);
      r.x_hi = std::max(r.x_hi, s.x[i]);
      double lo = s.y[i], hi = s.y[i];
      const double e = s.y_error.empty() ? 0.0 : s.y_error[i];
      if (std::isfinite(e) && e > 0.0) {
        hi += e;
        if (Drawable(lo - e, o.y.log)) lo -= e;
      }
      r.y_lo = std::min(r.y_lo, lo);
      r.y_hi = std::max(r.y_hi, hi);
    }
    if (!any) {
      throw InvalidArgument(Concat(path, ": ", SeriesName(s, k), " has no finite point",
                                   o.x.log || o.y.log ? " with values > 0 on its log axes" : ""));
    }
  }
  return r;
}

}  // namespace

double SvgTextWidth(std::size_t chars, double font_size) { return 0.62 * font_size * chars; }

std::string RenderSvgPlot(const std::string& path, const std::vector<PlotSeries>& series,
                          const SvgPlotOptions& o) {
  CheckOptions(o);
  const Range data = CheckSeries(path, series, o);
  // Lines span x exactly; markers and error bars get 5% to spare, so none sits on the frame.
  const bool marked = std::any_of(series.begin(), series.end(), [](const PlotSeries& p) {
    return p.markers || !p.y_error.empty();
  });
  const Axis ax = ChooseAxis('x', o.x, data.x_lo, data.x_hi, marked ? 0.05 : 0.0);
  const Axis ay = ChooseAxis('y', o.y, data.y_lo, data.y_hi, 0.05);
  std::vector<double> x_ticks, x_minor, y_ticks, y_minor;
  Ticks(ax, &x_ticks, &x_minor);
  Ticks(ay, &y_ticks, &y_minor);
  const auto labels = [](const std::vector<double>& ticks, const Axis& a) {
    std::vector<std::string> out;
    // On a log axis no tick is near zero: the span must not snap one to it.
    for (const double v : ticks) out.push_back(TickLabel(v, a.log ? v : a.hi - a.lo));
    return out;
  };
  const std::vector<std::string> x_labels = labels(x_ticks, ax), y_labels = labels(y_ticks, ay);
  const std::string x_text = AxisText(o.x), y_text = AxisText(o.y);

  // Layout, left to right and top to bottom; text boxes from SvgTextWidth.
  double y_tick_width = 0.0;
  for (const std::string& s : y_labels)
    y_tick_width = std::max(y_tick_width, SvgTextWidth(CodePoints(s), kFont));
  const double W = o.plot_width, H = o.plot_height;
  const double y_label_length = SvgTextWidth(CodePoints(y_text), kFont);
  const double left = kMargin + (y_text.empty() ? 0.0 : kFont + kGap) + y_tick_width + kGap + kTick;
  // Room above for the title, and half a line for the top tick label centred on the edge.
  const double below_title = kMargin + (o.title.empty() ? 0.0 : kTitleFont + 2 * kGap);
  // A y label longer than the plot is centred on it and must clear the title.
  const double top = below_title + std::max(kFont / 2, (y_label_length - H) / 2 + kGap);
  const double x_tick_baseline = top + H + kTick + kGap + kFont;
  const double x_label_baseline = x_tick_baseline + kGap + kFont + 2;
  double bottom = (x_text.empty() ? x_tick_baseline : x_label_baseline) + kFont * 0.3;
  bottom = std::max(bottom, top + H / 2 + y_label_length / 2);
  const double last_x_half =
      x_labels.empty() ? 0.0 : SvgTextWidth(CodePoints(x_labels.back()), kFont) / 2;

  std::vector<std::size_t> in_legend;
  double legend_text =
      o.legend_title.empty() ? 0.0 : SvgTextWidth(CodePoints(o.legend_title), kFont);
  for (std::size_t k = 0; k < series.size(); ++k) {
    if (series[k].label.empty()) continue;
    in_legend.push_back(k);
    legend_text =
        std::max(legend_text, kSample + kGap + SvgTextWidth(CodePoints(series[k].label), kFont));
  }
  const bool legend = !in_legend.empty();
  const double legend_x = left + W + std::max(3 * kGap, last_x_half + 2 * kGap);
  const double legend_w = legend_text + 2 * kGap + 4;
  const double legend_rows = static_cast<double>(in_legend.size()) + !o.legend_title.empty();
  const double legend_h = legend_rows * kRow + 2 * kGap;
  double right = std::max(left + W + last_x_half, legend ? legend_x + legend_w : 0.0);
  right = std::max(right, kMargin + SvgTextWidth(CodePoints(o.title), kTitleFont)) + kMargin;
  bottom = std::max(bottom, legend ? top + legend_h : 0.0) + kMargin;

  const auto px = [&](double f) { return left + f * W; };
  const auto py = [&](double f) { return top + (1.0 - f) * H; };
  std::ostringstream s;
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << N(right) << "\" height=\""
    << N(bottom) << "\" viewBox=\"0 0 " << N(right) << " " << N(bottom)
    << "\" font-family=\"DejaVu Sans, Liberation Sans, Arial, sans-serif\" font-size=\"" << kFont
    << "\">\n";
  s << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!o.title.empty()) {
    s << "<text class=\"title\" x=\"" << N(kMargin) << "\" y=\"" << N(kMargin + kTitleFont)
      << "\" font-size=\"" << kTitleFont << "\">" << Xml(o.title) << "</text>\n";
  }
  // Grid, ticks and their labels.
  s << "<g class=\"axes\" stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
  for (const double v : x_ticks) {
    s << "<line x1=\"" << N(px(ax.Fraction(v))) << "\" y1=\"" << N(top) << "\" x2=\""
      << N(px(ax.Fraction(v))) << "\" y2=\"" << N(top + H) << "\"/>\n";
  }
  for (const double v : y_ticks) {
    s << "<line x1=\"" << N(left) << "\" y1=\"" << N(py(ay.Fraction(v))) << "\" x2=\""
      << N(left + W) << "\" y2=\"" << N(py(ay.Fraction(v))) << "\"/>\n";
  }
  s << "</g>\n<g stroke=\"black\" stroke-width=\"1\">\n";
  for (const double v : x_ticks) {
    s << "<line x1=\"" << N(px(ax.Fraction(v))) << "\" y1=\"" << N(top + H) << "\" x2=\""
      << N(px(ax.Fraction(v))) << "\" y2=\"" << N(top + H + kTick) << "\"/>\n";
  }
  for (const double v : x_minor) {
    s << "<line x1=\"" << N(px(ax.Fraction(v))) << "\" y1=\"" << N(top + H) << "\" x2=\""
      << N(px(ax.Fraction(v))) << "\" y2=\"" << N(top + H + kTick / 2) << "\"/>\n";
  }
  for (const double v : y_ticks) {
    s << "<line x1=\"" << N(left - kTick) << "\" y1=\"" << N(py(ay.Fraction(v))) << "\" x2=\""
      << N(left) << "\" y2=\"" << N(py(ay.Fraction(v))) << "\"/>\n";
  }
  for (const double v : y_minor) {
    s << "<line x1=\"" << N(left - kTick / 2) << "\" y1=\"" << N(py(ay.Fraction(v))) << "\" x2=\""
      << N(left) << "\" y2=\"" << N(py(ay.Fraction(v))) << "\"/>\n";
  }
  s << "</g>\n";
  for (std::size_t i = 0; i < x_ticks.size(); ++i) {
    s << "<text class=\"x-tick\" x=\"" << N(px(ax.Fraction(x_ticks[i]))) << "\" y=\""
      << N(x_tick_baseline) << "\" text-anchor=\"middle\">" << x_labels[i] << "</text>\n";
  }
  for (std::size_t i = 0; i < y_ticks.size(); ++i) {
    s << "<text class=\"y-tick\" x=\"" << N(left - kTick - kGap) << "\" y=\""
      << N(py(ay.Fraction(y_ticks[i])) + kFont * 0.35) << "\" text-anchor=\"end\">" << y_labels[i]
      << "</text>\n";
  }
  if (!x_text.empty()) {
    s << "<text class=\"x-label\" x=\"" << N(left + W / 2) << "\" y=\"" << N(x_label_baseline)
      << "\" text-anchor=\"middle\">" << Xml(x_text) << "</text>\n";
  }
  if (!y_text.empty()) {
    const double cx = kMargin + kFont * 0.8, cy = top + H / 2;
    s << "<text class=\"y-label\" x=\"" << N(cx) << "\" y=\"" << N(cy)
      << "\" transform=\"rotate(-90 " << N(cx) << " " << N(cy) << ")\" text-anchor=\"middle\">"
      << Xml(y_text) << "</text>\n";
  }

  // The data, each series clipped to the frame.
  for (std::size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& sr = series[k];
    const char* colour = kColours[k % std::size(kColours)];
    s << "<g class=\"series\" data-label=\"" << Xml(sr.label) << "\" stroke=\"" << colour
      << "\" fill=\"" << colour << "\">\n";
    const auto drawable = [&](std::size_t i) {
      return Drawable(sr.x[i], o.x.log) && Drawable(sr.y[i], o.y.log);
    };
    std::vector<std::pair<double, double>> line;  // the polyline being built, in fractions
    const auto flush = [&] {
      if (line.size() > 1) {
        s << "<polyline fill=\"none\" stroke-width=\"1.5\" points=\"";
        for (std::size_t j = 0; j < line.size(); ++j)
          s << (j ? " " : "") << N(px(line[j].first)) << "," << N(py(line[j].second));
        s << "\"/>\n";
      }
      line.clear();
    };
    const auto dot = [&](double fx, double fy) {
      if (fx >= 0 && fx <= 1 && fy >= 0 && fy <= 1)
        s << "<circle cx=\"" << N(px(fx)) << "\" cy=\"" << N(py(fy))
          << "\" r=\"2.5\" stroke=\"none\"/>\n";
    };
    for (std::size_t i = 0; i < sr.x.size(); ++i) {
      if (!drawable(i)) {
        flush();
        continue;
      }
      const double fx = ax.Fraction(sr.x[i]), fy = ay.Fraction(sr.y[i]);
      const bool prev = i > 0 && drawable(i - 1), next = i + 1 < sr.x.size() && drawable(i + 1);
      if (sr.markers || (!prev && !next)) dot(fx, fy);
      const double e = sr.y_error.empty() ? 0.0 : sr.y_error[i];
      if (std::isfinite(e) && e > 0.0 && fx >= 0 && fx <= 1) {
        const double lo = Drawable(sr.y[i] - e, o.y.log) ? ay.Fraction(sr.y[i] - e) : -1.0;
        const double hi = ay.Fraction(sr.y[i] + e);
        const double a = std::clamp(lo, 0.0, 1.0), b = std::clamp(hi, 0.0, 1.0);
        if (b > a) {
          s << "<line class=\"error\" x1=\"" << N(px(fx)) << "\" y1=\"" << N(py(a)) << "\" x2=\""
            << N(px(fx)) << "\" y2=\"" << N(py(b)) << "\"/>\n";
        }
      }
      if (!next) continue;
      double x0 = fx, y0 = fy, x1 = ax.Fraction(sr.x[i + 1]), y1 = ay.Fraction(sr.y[i + 1]);
      if (!ClipSegment(&x0, &y0, &x1, &y1)) {
        flush();
        continue;
      }
      if (line.empty() || line.back() != std::pair{x0, y0}) {
        flush();
        line.push_back({x0, y0});
      }
      line.push_back({x1, y1});
    }
    flush();
    s << "</g>\n";
  }
  // The frame over the data, carrying the axis ranges for readers.
  s << "<rect class=\"frame\" x=\"" << N(left) << "\" y=\"" << N(top) << "\" width=\"" << N(W)
    << "\" height=\"" << N(H) << "\" fill=\"none\" stroke=\"black\" data-x-min=\"" << Exact(ax.lo)
    << "\" data-x-max=\"" << Exact(ax.hi) << "\" data-y-min=\"" << Exact(ay.lo)
    << "\" data-y-max=\"" << Exact(ay.hi) << "\" data-x-log=\"" << (ax.log ? 1 : 0)
    << "\" data-y-log=\"" << (ay.log ? 1 : 0) << "\"/>\n";
  if (legend) {
    s << "<g class=\"legend\">\n<rect class=\"legend-box\" x=\"" << N(legend_x) << "\" y=\""
      << N(top) << "\" width=\"" << N(legend_w) << "\" height=\"" << N(legend_h)
      << "\" fill=\"white\" stroke=\"#808080\"/>\n";
    double row = top + kGap;
    const double tx = legend_x + kGap + 2;
    if (!o.legend_title.empty()) {
      s << "<text x=\"" << N(tx) << "\" y=\"" << N(row + kFont) << "\" font-weight=\"bold\">"
        << Xml(o.legend_title) << "</text>\n";
      row += kRow;
    }
    for (const std::size_t k : in_legend) {
      const char* colour = kColours[k % std::size(kColours)];
      const double mid = row + kRow / 2;
      s << "<line x1=\"" << N(tx) << "\" y1=\"" << N(mid) << "\" x2=\"" << N(tx + kSample)
        << "\" y2=\"" << N(mid) << "\" stroke=\"" << colour << "\" stroke-width=\"2\"/>";
      if (series[k].markers) {
        s << "<circle cx=\"" << N(tx + kSample / 2) << "\" cy=\"" << N(mid)
          << "\" r=\"2.5\" fill=\"" << colour << "\"/>";
      }
      s << "<text x=\"" << N(tx + kSample + kGap) << "\" y=\"" << N(mid + kFont * 0.35) << "\">"
        << Xml(series[k].label) << "</text>\n";
      row += kRow;
    }
    s << "</g>\n";
  }
  s << "</svg>\n";
  return s.str();
}

void WriteSvgPlot(const OutputTarget& target, const std::vector<PlotSeries>& series,
                  const SvgPlotOptions& options) {
  WriteFileAtomically(target, RenderSvgPlot(target.path, series, options));
}

}  // namespace nlcs
