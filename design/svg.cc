// DesignSvg: a to-scale side view (one SVG user unit = 1 mm) of lens,
// splitter, the converging beams and the detector with its ROIs, a scale
// bar, and one label per channel placed where it meets no beam, optic or
// other label (a leader line joins it to its channel's detector end). The
// viewBox is the bounding box of everything drawn plus a margin, so nothing
// is clipped.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <sstream>
#include <vector>

#include "design/report.h"

namespace nlcs {
namespace {

const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
                          "#e377c2", "#17becf"};

// Text boxes are estimated, as no font metrics are at hand: an average
// sans-serif glyph is about 0.55 em wide, so 0.6 em per character is a
// bound; ascent 0.8 em above the baseline, descent 0.25 em below.
// tests/cli/check_svg_layout.py checks the drawings with the same estimate.
constexpr double kCharWidthEm = 0.6, kAscentEm = 0.8, kDescentEm = 0.25;

std::string F(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4f", v);
  return b;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else if (c == '\'') out += "&apos;";
    else out += c;
  }
  return out;
}

std::string Label(const ChannelLayout& c) {
  std::string s = c.name;
  char b[96];
  if (c.optics.z_eff) {
    std::snprintf(b, sizeof b, ": z_eff %.1f mm, S %.3g", *c.optics.z_eff * 1e3, *c.optics.scale);
  } else {
    std::snprintf(b, sizeof b, ": at focus, B %.1f mm", c.optics.fraunhofer_distance * 1e3);
  }
  return s + b;
}

// Beam radius (mm) after reduced distance t (m) from the lens.
double Radius(const SensorLayout& L, double t) {
  const Abcd m = FreeSpace(t) * L.lens;
  return 1e3 * L.pupil_radius * std::abs(m.a);
}

// The drawing's elements as SVG text, and the box (mm) that holds them all.
class Canvas {
 public:
  void Extend(double x, double y, double margin = 0.0) {
    min_x_ = std::min(min_x_, x - margin);
    max_x_ = std::max(max_x_, x + margin);
    min_y_ = std::min(min_y_, y - margin);
    max_y_ = std::max(max_y_, y + margin);
  }
  void Rect(double x, double y, double w, double h, const std::string& style,
            const char* cls = "optic") {
    out_ << "<rect class='" << cls << "' x='" << F(x) << "' y='" << F(y) << "' width='" << F(w)
         << "' height='" << F(h) << "' " << style << "/>\n";
    Extend(x, y);
    Extend(x + w, y + h);
  }
  void Line(double x1, double y1, double x2, double y2, const std::string& style,
            const char* cls = "optic") {
    out_ << "<line class='" << cls << "' x1='" << F(x1) << "' y1='" << F(y1) << "' x2='" << F(x2)
         << "' y2='" << F(y2) << "' " << style << "/>\n";
    Extend(x1, y1);
    Extend(x2, y2);
  }
  void Polygon(const std::vector<std::pair<double, double>>& points, const std::string& style,
               const char* cls) {
    out_ << "<polygon class='" << cls << "' points='";
    for (size_t i = 0; i < points.size(); ++i) {
      out_ << (i ? " " : "") << F(points[i].first) << "," << F(points[i].second);
      Extend(points[i].first, points[i].second);
    }
    out_ << "' " << style << "/>\n";
  }
  void Polyline(const std::vector<std::pair<double, double>>& points, const std::string& style,
                const char* cls) {
    out_ << "<polyline class='" << cls << "' points='";
    for (size_t i = 0; i < points.size(); ++i) {
      out_ << (i ? " " : "") << F(points[i].first) << "," << F(points[i].second);
      Extend(points[i].first, points[i].second);
    }
    out_ << "' fill='none' " << style << "/>\n";
  }
  void Ellipse(double cx, double cy, double rx, double ry, const std::string& style) {
    out_ << "<ellipse class='optic' cx='" << F(cx) << "' cy='" << F(cy) << "' rx='" << F(rx)
         << "' ry='" << F(ry) << "' " << style << "/>\n";
    Extend(cx - rx, cy - ry);
    Extend(cx + rx, cy + ry);
  }
  // Left-anchored text with its baseline at y.
  void Text(double x, double y, double font, const std::string& text, const std::string& colour,
            const char* cls = "label") {
    out_ << "<text class='" << cls << "' x='" << F(x) << "' y='" << F(y) << "' font-size='"
         << F(font) << "' fill='" << colour << "'>" << Escape(text) << "</text>\n";
    Extend(x, y - kAscentEm * font);
    Extend(x + TextWidth(font, text), y + kDescentEm * font);
  }
  static double TextWidth(double font, const std::string& text) {
    return kCharWidthEm * font * static_cast<double>(text.size());
  }
  void Raw(const std::string& s) { out_ << s; }

  double min_x() const { return min_x_; }
  double max_x() const { return max_x_; }
  double min_y() const { return min_y_; }
  double max_y() const { return max_y_; }
  std::string str() const { return out_.str(); }

 private:
  std::ostringstream out_;
  double min_x_ = std::numeric_limits<double>::infinity(), max_x_ = -min_x_;
  double min_y_ = min_x_, max_y_ = -min_x_;
};

// The round length (1, 2 or 5 times a power of ten, mm) nearest below a
// fifth of the drawing's width.
double ScaleBarLength(double width_mm) {
  const double target = std::max(width_mm / 5, 1e-3);
  const double decade = std::pow(10.0, std::floor(std::log10(target)));
  for (double m : {5.0, 2.0, 1.0}) {
    if (m * decade <= target) return m * decade;
  }
  return decade;
}

std::string LengthText(double mm) {
  char b[32];
  std::snprintf(b, sizeof b, "%g mm", mm);
  return b;
}

}  // namespace

std::string DesignSvg(const Scene& scene, const DesignReport& report) {
  const SensorLayout& L = report.layout;
  const SplitterConfig& sp = scene.splitter;
  const bool cascade = sp.layout == SplitterConfig::Layout::kCascade;
  Canvas c;
  const double a = 1e3 * L.pupil_radius;
  const double pitch_mm = scene.detector.pixel_pitch * 1e3;
  const size_t n = L.channels.size();
  double font = 1.0;
  double axis_end = 0.0;
  auto thin = [&](double w) { return "stroke-width='" + F(w) + "'"; };

  if (cascade) {
    const double s_max = 1e3 * *std::max_element(sp.cube_sizes.begin(), sp.cube_sizes.end());
    const double det_y = 0.5 * s_max + 1e3 * sp.detector_gap;
    double mean_fold = 0;
    for (const ChannelLayout& ch : L.channels) mean_fold += 1e3 * ch.fold_x / n;
    const double chip_w = scene.detector.nx * pitch_mm;
    const double min_x = std::min(-2.0, mean_fold - 0.5 * chip_w);
    const double max_x = std::max(1e3 * L.footprint.sensor_length, mean_fold + 0.5 * chip_w);
    font = std::max(0.4, (max_x - min_x) / 80);
    axis_end = max_x;
    // Cubes with their diagonal splitting surface; then the fold.
    double x = 1e3 * sp.lens_to_first_cube;
    const std::string optic = "fill='#dde8f5' stroke='#555' " + thin(font / 20);
    for (size_t i = 0; i < sp.cube_sizes.size(); ++i) {
      const double s = 1e3 * sp.cube_sizes[i];
      c.Rect(x, -0.5 * s, s, s, optic);
      c.Line(x, -0.5 * s, x + s, 0.5 * s, "stroke='#555' " + thin(font / 20));
      x += s + 1e3 * sp.gaps[i];
    }
    const double s_fold = 1e3 * sp.cube_sizes.back();
    if (sp.last_fold == "prism") {
      c.Polygon({{x, -0.5 * s_fold}, {x + s_fold, -0.5 * s_fold}, {x, 0.5 * s_fold}}, optic, "optic");
    }
    c.Line(x, -0.5 * s_fold, x + s_fold, 0.5 * s_fold, "stroke='#222' " + thin(font / 8));
    // Beams: along the cascade to the fold point, then down to the detector.
    for (size_t k = 0; k < n; ++k) {
      const ChannelLayout& ch = L.channels[k];
      const std::string colour = kColours[k % 8];
      const double fx = 1e3 * ch.fold_x;
      // Reduced distance at the fold point: the path minus the vertical leg.
      const double t_det = ch.reduced_length;
      const double vertical_reduced = 1e-3 * det_y;  // mostly air; drawn geometrically
      const double t_fold = std::max(0.0, t_det - vertical_reduced);
      const double rf = Radius(L, t_fold), rd = Radius(L, t_det);
      const std::string style = "fill='" + colour + "' stroke='" + colour + "' " + thin(font / 25);
      c.Polygon({{0, -a}, {fx, -rf}, {fx, rf}, {0, a}}, style + " fill-opacity='0.12'", "beam");
      c.Polygon({{fx - rf, 0}, {fx + rf, 0}, {fx + rd, det_y}, {fx - rd, det_y}},
                style + " fill-opacity='0.3'", "beam");
    }
    // Detector and ROIs.
    c.Rect(mean_fold - 0.5 * chip_w, det_y, chip_w, font / 2, "fill='#333'", "detector");
    std::vector<double> roi_mid(n);
    for (size_t k = 0; k < n; ++k) {
      const ChannelLayout& ch = L.channels[k];
      const double rx = mean_fold + (ch.roi.x - 0.5 * scene.detector.nx) * pitch_mm;
      const double rw = ch.roi.size * pitch_mm;
      roi_mid[k] = rx + 0.5 * rw;
      c.Rect(rx, det_y - font / 4, rw, font,
             std::string("fill='none' stroke='") + kColours[k % 8] + "' " + thin(font / 10), "roi");
    }
    // Labels in a staircase below the detector: the rightmost ROI's label in
    // the top row, each label starting just right of its own leader, so that
    // a leader reaching a lower row passes left of every label above it.
    std::vector<size_t> order(n);
    std::iota(order.begin(), order.end(), size_t{0});
    std::sort(order.begin(), order.end(), [&](size_t i, size_t j) { return roi_mid[i] > roi_mid[j]; });
    const double roi_bottom = det_y + 0.75 * font;
    for (size_t row = 0; row < n; ++row) {
      const size_t k = order[row];
      const double baseline = det_y + font * (2.6 + 1.6 * row);
      c.Line(roi_mid[k], roi_bottom, roi_mid[k], baseline,
             std::string("stroke='") + kColours[k % 8] + "' " + thin(font / 15), "leader");
      c.Text(roi_mid[k] + 0.4 * font, baseline, font, Label(L.channels[k]), kColours[k % 8]);
    }
  } else {
    // Explicit paths: each channel unfolded on its own line, lens at x = 0.
    const double spacing = 3.0 * a;
    double max_x = 0;
    for (const ChannelLayout& ch : L.channels) max_x = std::max(max_x, 1e3 * ch.physical_length);
    font = std::max(0.4, max_x / 80);
    const double det_w = font / 3;
    axis_end = max_x + det_w;
    for (size_t k = 0; k < n; ++k) {
      const ChannelLayout& ch = L.channels[k];
      const double y0 = k * spacing;
      const double xe = 1e3 * ch.physical_length;
      const double rd = Radius(L, ch.reduced_length);
      const std::string colour = kColours[k % 8];
      c.Polygon({{0, y0 - a}, {xe, y0 - rd}, {xe, y0 + rd}, {0, y0 + a}},
                "fill='" + colour + "' fill-opacity='0.2' stroke='" + colour + "' " + thin(font / 25),
                "beam");
      c.Rect(xe, y0 - 1.2 * a, det_w, 2.4 * a, "fill='#333'", "detector");
    }
    // Labels in a column right of every detector, in channel order (their
    // lines' order), pushed apart where the lines are closer than a text row.
    const double column_x = axis_end + 3 * font, bend_x = axis_end + font;
    double previous = -std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < n; ++k) {
      const ChannelLayout& ch = L.channels[k];
      const double y0 = k * spacing;
      const double baseline = std::max(y0 + 0.3 * font, previous + 1.6 * font);
      previous = baseline;
      const double xe = 1e3 * ch.physical_length + det_w;
      c.Polyline({{xe, y0}, {bend_x, y0}, {column_x - 0.4 * font, baseline - 0.3 * font}},
                 std::string("stroke='") + kColours[k % 8] + "' " + thin(font / 15), "leader");
      c.Text(column_x, baseline, font, Label(ch), kColours[k % 8]);
    }
  }
  // The lens at x = 0, and the optical axis along the optics.
  if (L.lens.c != 0.0) {
    c.Ellipse(0, 0, std::max(0.2, a / 6), 1.3 * a,
              "fill='#bfe3ff' stroke='#036' " + thin(font / 20));
  }
  c.Line(std::min(c.min_x(), 0.0), 0, axis_end, 0,
         "stroke='#999' stroke-dasharray='" + F(font / 2) + "' " + thin(font / 30), "axis");

  // Scale bar below everything, at the left: a round length with end ticks
  // and its length written to its right.
  const double bar = ScaleBarLength(c.max_x() - c.min_x());
  const double bar_x = c.min_x(), bar_y = c.max_y() + 2.5 * font;
  const std::string bar_style = "stroke='#000' " + thin(font / 8);
  c.Raw("<g id='scale-bar' data-length-mm='" + F(bar) + "'>\n");
  c.Line(bar_x, bar_y, bar_x + bar, bar_y, bar_style, "scale-bar");
  c.Line(bar_x, bar_y - 0.4 * font, bar_x, bar_y + 0.4 * font, bar_style, "scale-tick");
  c.Line(bar_x + bar, bar_y - 0.4 * font, bar_x + bar, bar_y + 0.4 * font, bar_style, "scale-tick");
  c.Text(bar_x + bar + 0.8 * font, bar_y + 0.35 * font, font, LengthText(bar), "#000",
         "scale-label");
  c.Raw("</g>\n");
  // The title above everything.
  const std::string title = scene.name + " (to scale, mm)";
  c.Text(c.min_x(), c.min_y() - 1.5 * font, font, title, "#000", "title");

  const double pad = 2 * font;
  const double x0 = c.min_x() - pad, y0 = c.min_y() - pad;
  const double w = c.max_x() - c.min_x() + 2 * pad, h = c.max_y() - c.min_y() + 2 * pad;
  std::ostringstream svg;
  svg << "<?xml version='1.0' encoding='UTF-8'?>\n"
      << "<svg xmlns='http://www.w3.org/2000/svg' viewBox='" << F(x0) << " " << F(y0) << " " << F(w)
      << " " << F(h) << "' width='" << F(1200) << "' height='" << F(1200 * h / w)
      << "' font-family='sans-serif'>\n"
      << "<title>" << Escape(scene.name) << ": nlcs sensor layout (units: mm)</title>\n"
      << "<rect class='background' x='" << F(x0) << "' y='" << F(y0) << "' width='" << F(w)
      << "' height='" << F(h) << "' fill='#fff'/>\n"
      << c.str() << "</svg>\n";
  return svg.str();
}

}  // namespace nlcs
