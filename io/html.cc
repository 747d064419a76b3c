// The run report page (io/html.h).
#include "io/html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace nlcs {
namespace {

std::string Num(double v, const char* format = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char b[48];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

std::string Mm(double metres) { return Num(metres * 1e3, "%.2f"); }

// A round tick step (1, 2 or 5 times a power of ten) near `span / 4`.
double TickStep(double span) {
  const double raw = span / 4;
  const double decade = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * decade >= raw) return m * decade;
  }
  return 10 * decade;
}

// The Zernike terms (Noll 2..N, waves RMS) as a bar chart in inline SVG,
// on a range symmetric about zero.
std::string ZernikeChart(const std::vector<double>& z) {
  std::ostringstream s;
  const int first = 2, last = static_cast<int>(z.size());
  if (last < first) return "<p>No Zernike terms in the result.</p>\n";
  double peak = 0.0;
  for (int j = first; j <= last; ++j) {
    if (std::isfinite(z[j - 1])) peak = std::max(peak, std::abs(z[j - 1]));
  }
  if (peak == 0.0) peak = 1e-3;
  const double step = TickStep(2 * peak);
  const double top = std::ceil(peak / step) * step;
  const double width = 960, height = 340, left = 70, right = 20, upper = 20, lower = 50;
  const double plot_w = width - left - right, plot_h = height - upper - lower;
  const int count = last - first + 1;
  const double slot = plot_w / count;
  auto y_of = [&](double v) { return upper + plot_h * (top - v) / (2 * top); };
  s << "<svg xmlns='http://www.w3.org/2000/svg' class='chart' id='zernike-chart' viewBox='0 0 "
    << width << " " << height << "' width='" << width << "' height='" << height
    << "' role='img' aria-label='Zernike terms, waves RMS, Noll index'>\n"
    << "<rect x='0' y='0' width='" << width << "' height='" << height << "' fill='#fff'/>\n";
  for (double v = -top; v <= top + 0.5 * step; v += step) {
    const double y = y_of(v);
    s << "<line x1='" << left << "' y1='" << Num(y) << "' x2='" << width - right << "' y2='"
      << Num(y) << "' stroke='" << (std::abs(v) < 0.5 * step ? "#000" : "#ddd") << "'/>\n"
      << "<text x='" << left - 6 << "' y='" << Num(y + 4) << "' text-anchor='end' font-size='12'>"
      << Num(std::abs(v) < 0.5 * step ? 0.0 : v, "%.3g") << "</text>\n";
  }
  for (int j = first; j <= last; ++j) {
    const double v = z[j - 1];
    const double x = left + (j - first) * slot;
    if (std::isfinite(v)) {
      const double y0 = y_of(std::max(v, 0.0)), y1 = y_of(std::min(v, 0.0));
      s << "<rect class='bar' x='" << Num(x + 0.15 * slot) << "' y='" << Num(y0) << "' width='"
        << Num(0.7 * slot) << "' height='" << Num(std::max(y1 - y0, 0.5)) << "' fill='"
        << (v >= 0 ? "#1f77b4" : "#d62728") << "'><title>Z" << j << ": " << Num(v)
        << " waves RMS</title></rect>\n";
    }
    if (count <= 40 || j % 5 == 0 || j == first) {
      s << "<text x='" << Num(x + 0.5 * slot) << "' y='" << height - lower + 16
        << "' text-anchor='middle' font-size='11'>" << j << "</text>\n";
    }
  }
  s << "<text x='" << left + plot_w / 2 << "' y='" << height - 10
    << "' text-anchor='middle' font-size='13'>Noll index j</text>\n"
    << "<text x='16' y='" << upper + plot_h / 2 << "' text-anchor='middle' font-size='13' "
    << "transform='rotate(-90 16 " << upper + plot_h / 2 << ")'>waves RMS</text>\n"
    << "</svg>\n";
  return s.str();
}

void Row(std::ostringstream& s, std::string_view key, std::string_view value) {
  s << "<tr><th>" << EscapeHtml(key) << "</th><td>" << EscapeHtml(value) << "</td></tr>\n";
}

// Whether the PNG is a strip of planes (wider than 1.6 times its height,
// from its IHDR chunk): it gets a row of its own, while single maps sit two
// side by side.
bool WidePng(std::string_view png) {
  if (png.size() < 24 || png.substr(12, 4) != "IHDR") return false;
  auto be32 = [&](size_t at) {
    unsigned v = 0;
    for (size_t i = at; i < at + 4; ++i) v = v << 8 | static_cast<unsigned char>(png[i]);
    return static_cast<double>(v);
  };
  return be32(16) > 1.6 * be32(20);
}

void Figure(std::ostringstream& s, const HtmlPicture& p) {
  s << "<figure" << (WidePng(p.png) ? " class='wide'" : "") << "><img alt='" << EscapeHtml(p.caption) << "' src='data:image/png;base64,"
    << Base64(p.png) << "'><figcaption>" << EscapeHtml(p.caption) << " (" << EscapeHtml(p.name)
    << ")</figcaption></figure>\n";
}

constexpr const char* kStyle =
    "body{font-family:sans-serif;margin:2em auto;max-width:1200px;padding:0 1em;color:#222}"
    "h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}"
    "table{border-collapse:collapse}th,td{border:1px solid #ccc;padding:.25em .6em;"
    "text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}"
    "pre{background:#f6f6f6;padding:1em;overflow:auto;max-height:30em}"
    "figure{display:inline-block;margin:.5em;vertical-align:top;max-width:calc(50% - 1.5em)}"
    "figure.wide{display:block;max-width:100%}"
    "img{max-width:100%;height:auto;border:1px solid #ddd}"
    "figcaption{font-size:.9em;color:#555}.chart{max-width:100%;height:auto}"
    "ul.warnings li{color:#8a4b00}";

}  // namespace

std::string EscapeHtml(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default:
        if ((static_cast<unsigned char>(c) < 0x20 && c != '\n' && c != '\t') || c == '\x7f') {
          out += "\xEF\xBF\xBD";
        } else {
          out += c;
        }
    }
  }
  return out;
}

std::string Base64(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = static_cast<unsigned char>(bytes[i]) << 16 |
                       static_cast<unsigned char>(bytes[i + 1]) << 8 |
                       static_cast<unsigned char>(bytes[i + 2]);
    for (int k = 18; k >= 0; k -= 6) out += kAlphabet[(v >> k) & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string RunReportHtml(const RunReport& report) {
  const ResultRecord& r = report.result;
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html lang='en'>\n<head>\n<meta charset='utf-8'>\n"
    << "<meta name='generator' content='nlcs " << EscapeHtml(report.report.nlcs_version) << "'>\n"
    << "<title>nlcs report: " << EscapeHtml(r.scene_name) << "</title>\n<style>" << kStyle
    << "</style>\n</head>\n<body>\n"
    << "<h1>nlcs report: " << EscapeHtml(r.scene_name) << "</h1>\n<p>Frame " << r.frame << " of "
    << EscapeHtml(r.input_path) << ", retrieved into " << EscapeHtml(report.result_path) << ".</p>\n";

  s << "<section id='solver'>\n<h2>Solver</h2>\n<table>\n";
  Row(s, "algorithm", r.algorithm + " (" + r.precision + ")");
  Row(s, "unwrapping", r.unwrapper.empty() ? r.unwrap : r.unwrapper);
  Row(s, "iterations", std::to_string(r.iterations));
  Row(s, "cost", Num(r.initial_cost) + " -> " + Num(r.final_cost));
  Row(s, "stopped because", r.termination);
  Row(s, "time", Num(r.seconds, "%.3g") + " s");
  s << "</table>\n</section>\n";

  s << "<section id='residual'>\n<h2>Residual against the truth</h2>\n";
  if (r.residual) {
    s << "<table>\n";
    Row(s, "RMS", Num(r.residual_rms_waves) + " waves");
    Row(s, "RMS without tip and tilt", Num(r.residual_rms_waves_no_tilt) + " waves");
    s << "</table>\n";
  } else {
    s << "<p>The input holds no truth: no residual.</p>\n";
  }
  for (const HtmlPicture& p : report.pictures) {
    if (p.name == "residual.png") Figure(s, p);
  }
  s << "</section>\n";

  s << "<section id='warnings'>\n<h2>Warnings</h2>\n";
  if (r.warnings.empty()) {
    s << "<p>None.</p>\n";
  } else {
    s << "<ul class='warnings'>\n";
    for (const std::string& w : r.warnings) s << "<li>" << EscapeHtml(w) << "</li>\n";
    s << "</ul>\n";
  }
  s << "</section>\n";

  s << "<section id='channels'>\n<h2>Channels</h2>\n<table>\n<tr><th>channel</th><th>z [mm]</th>"
    << "<th>path [mm]</th><th>z_eff [mm]</th><th>S</th><th>regime</th><th>N_F</th>"
    << "<th>ROI x, y, size [px]</th></tr>\n";
  for (const ChannelLayout& c : report.layout.channels) {
    s << "<tr><td>" << EscapeHtml(c.name) << "</td><td class='n'>" << Mm(c.reduced_length)
      << "</td><td class='n'>" << Mm(c.physical_length) << "</td><td class='n'>"
      << (c.optics.z_eff ? Mm(*c.optics.z_eff) : std::string("at focus")) << "</td><td class='n'>"
      << (c.optics.scale ? Num(*c.optics.scale) : std::string("-")) << "</td><td>"
      << RegimeName(c.optics.regime) << "</td><td class='n'>" << Num(c.optics.fresnel_number)
      << "</td><td class='n'>" << c.roi.x << ", " << c.roi.y << ", " << c.roi.size << "</td></tr>\n";
  }
  s << "</table>\n</section>\n";

  s << "<section id='pictures'>\n<h2>Pictures</h2>\n";
  int shown = 0;
  for (const HtmlPicture& p : report.pictures) {
    if (p.name == "residual.png") continue;
    Figure(s, p);
    ++shown;
  }
  if (shown == 0) s << "<p>No pictures were found beside the result.</p>\n";
  s << "</section>\n";

  s << "<section id='zernike'>\n<h2>Zernike terms (Noll, waves RMS)</h2>\n"
    << ZernikeChart(r.zernike_waves) << "<details><summary>values</summary><table>\n"
    << "<tr><th>Noll j</th><th>waves RMS</th></tr>\n";
  for (size_t j = 1; j < r.zernike_waves.size(); ++j) {
    s << "<tr><td class='n'>" << j + 1 << "</td><td class='n'>" << Num(r.zernike_waves[j])
      << "</td></tr>\n";
  }
  s << "</table></details>\n</section>\n";

  s << "<section id='scene'>\n<h2>Scene (fully resolved)</h2>\n<pre>" << EscapeHtml(r.scene_toml)
    << "</pre>\n</section>\n";

  s << "<section id='provenance'>\n<h2>Provenance</h2>\n<table>\n";
  const Provenance& p = r.provenance;
  Row(s, "input", r.input_path + ", frame " + std::to_string(r.frame));
  Row(s, "retrieved by", "nlcs " + p.nlcs_version + " (git " + p.git_commit + ")");
  Row(s, "command line", p.command_line);
  Row(s, "time (UTC)", p.utc_time);
  for (const auto& [name, seed] : p.seeds) Row(s, "seed " + name, std::to_string(seed));
  Row(s, "report made by", "nlcs " + report.report.nlcs_version + " (git " +
                               report.report.git_commit + "), " + report.report.command_line +
                               ", " + report.report.utc_time);
  s << "</table>\n</section>\n</body>\n</html>\n";
  return s.str();
}

}  // namespace nlcs
