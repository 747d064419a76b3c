#include "sweep/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"

namespace nlcs {
namespace {

using nlohmann::json;

// RFC 4180 rows (summary.csv as sweep/summary.cc writes it).
std::vector<std::vector<std::string>> ParseCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows(1);
  std::string field;
  bool quoted = false, any = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      rows.back().push_back(field);
      field.clear();
    } else if (c == '\n') {
      rows.back().push_back(field);
      field.clear();
      rows.emplace_back();
    } else {
      field += c;
    }
    any = true;
  }
  if (!rows.back().empty() || !field.empty()) {
    rows.back().push_back(field);
  } else {
    rows.pop_back();
  }
  if (!any) rows.clear();
  return rows;
}

std::string Xml(const std::string& s) {
  std::string out;
  for (char c : s) {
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

std::string G(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

struct Stat {
  double x = 0, mean = 0, sd = 0;
  int n = 0;
};

// "Nice" ticks over [lo, hi]: 1, 2 or 5 times a power of ten.
std::vector<double> Ticks(double lo, double hi) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / 5.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double step = raw / p < 1.5 ? p : raw / p < 3.5 ? 2 * p : raw / p < 7.5 ? 5 * p : 10 * p;
  std::vector<double> t;
  for (long k = std::lround(std::ceil(lo / step)); k * step <= hi + 1e-9 * step; ++k) {
    t.push_back(k == 0 ? 0.0 : k * step);  // whole multiples: no "-0" or 0.30000000000000004
  }
  return t;
}

}  // namespace

std::string PlotSweep(const PlotRequest& request) {
  const std::string& dir = request.out_dir;
  const json study =
      json::parse(ReadRegularFile(dir + "/study.json", "study record", 1u << 20), nullptr, false);
  if (!study.is_object() || !study.contains("axes") || !study.contains("metrics")) {
    throw IoError(Concat(dir, "/study.json: not a study record of nlcs sweep"));
  }
  const auto rows = ParseCsv(ReadRegularFile(dir + "/summary.csv", "sweep summary", 256u << 20));
  if (rows.size() < 2) throw IoError(Concat(dir, "/summary.csv: no rows; run the sweep first"));
  const std::vector<std::string>& header = rows[0];
  auto column = [&](const std::string& name) -> int {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : int(it - header.begin());
  };
  std::vector<std::string> axes;
  std::map<std::string, json> axis_info;
  for (const json& a : study["axes"]) {
    axes.push_back(a["key"]);
    axis_info[a["key"]] = a;
  }
  if (axes.empty()) throw InvalidArgument("the study has no axis to plot against");
  const std::string metric =
      request.metric.empty() ? study["metrics"][0]["name"].get<std::string>() : request.metric;
  std::string units;
  std::string metric_list;
  bool known_metric = false;
  for (const json& m : study["metrics"]) {
    metric_list += (metric_list.empty() ? "" : ", ") + m["name"].get<std::string>();
    if (m["name"] == metric) {
      known_metric = true;
      units = m["units"];
    }
  }
  if (!known_metric) {
    throw InvalidArgument(Concat("metric '", metric, "' is not one of the study's: ", metric_list));
  }
  const std::string x = request.x_key.empty() ? axes[0] : request.x_key;
  std::string line = request.line_key;
  if (line.empty() && axes.size() > 1) line = axes[0] == x ? axes[1] : axes[0];
  for (const std::string& k : {x, line}) {
    if (!k.empty() && !axis_info.count(k)) {
      std::string list;
      for (const std::string& a : axes) list += (list.empty() ? "" : ", ") + a;
      throw InvalidArgument(Concat("axis '", k, "' is not one of the study's: ", list));
    }
  }
  if (!line.empty() && line == x)
    throw InvalidArgument("the line axis must differ from the x axis");
  const int cx = column(x), cl = line.empty() ? -1 : column(line), cm = column(metric),
            cs = column("status");
  if (cx < 0 || cm < 0 || cs < 0 || (!line.empty() && cl < 0)) {
    throw IoError(Concat(dir, "/summary.csv lacks the columns of study.json; rerun the sweep"));
  }
  for (const std::string& a : axes) {
    if (a == x || a == line) continue;
    std::set<std::string> seen;
    for (size_t r = 1; r < rows.size(); ++r) seen.insert(rows[r][column(a)]);
    if (seen.size() > 1) {
      throw InvalidArgument(Concat(
          "axis ", a, " has ", seen.size(), " values; the plot shows two axes (x ", x,
          line.empty() ? "" : Concat(", lines ", line), "): choose them with --x and --lines"));
    }
  }
  for (size_t r = 1; r < rows.size(); ++r) {
    const std::string& v = rows[r][cx];
    char* end = nullptr;
    std::strtod(v.c_str(), &end);
    if (v.empty() || end != v.c_str() + v.size()) {
      throw InvalidArgument(
          Concat("axis ", x, " has values that are not numbers (", v,
                 "); plot against a numeric axis (--x) and give this one as --lines"));
    }
  }
  const bool log_x = axis_info[x].value("log", false);
  // line value -> x value -> samples.
  std::map<std::string, std::map<double, std::vector<double>>> groups;
  std::vector<std::string> line_order;
  for (size_t r = 1; r < rows.size(); ++r) {
    const auto& row = rows[r];
    if (row.size() != header.size() || row[cs] != "ok" || row[cm].empty() || row[cx].empty())
      continue;
    const double xv = std::strtod(row[cx].c_str(), nullptr),
                 yv = std::strtod(row[cm].c_str(), nullptr);
    if (!std::isfinite(xv) || !std::isfinite(yv) || (log_x && xv <= 0)) continue;
    const std::string lv = cl >= 0 ? row[cl] : "";
    if (!groups.count(lv)) line_order.push_back(lv);
    groups[lv][xv].push_back(yv);
  }
  if (groups.empty())
    throw InvalidArgument(Concat("no point with status ok has a number for ", metric, " and ", x));
  std::vector<std::vector<Stat>> lines;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const std::string& lv : line_order) {
    std::vector<Stat> s;
    for (const auto& [xv, ys] : groups[lv]) {
      Stat st;
      st.x = xv;
      st.n = int(ys.size());
      for (double y : ys) st.mean += y / st.n;
      if (st.n > 1) {
        for (double y : ys) st.sd += (y - st.mean) * (y - st.mean);
        st.sd = std::sqrt(st.sd / (st.n - 1));
      }
      s.push_back(st);
      const double tx = log_x ? std::log10(xv) : xv;
      x0 = std::min(x0, tx);
      x1 = std::max(x1, tx);
      y0 = std::min(y0, st.mean - st.sd);
      y1 = std::max(y1, st.mean + st.sd);
    }
    lines.push_back(s);
  }
  if (x1 == x0) {
    x0 -= 0.5;
    x1 += 0.5;
  }
  if (y1 == y0) {
    y0 -= 0.5 * std::max(1e-12, std::abs(y0));
    y1 += 0.5 * std::max(1e-12, std::abs(y1));
  }
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  const double W = 640, H = 420, L = 80, R = 170, T = 30, B = 60;
  auto px = [&](double v) {
    return L + ((log_x ? std::log10(v) : v) - x0) / (x1 - x0) * (W - L - R);
  };
  auto py = [&](double v) { return H - B - (v - y0) / (y1 - y0) * (H - T - B); };
  static const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                   "#9467bd", "#8c564b", "#e377c2", "#17becf"};
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
      << "\" viewBox=\"0 0 " << W << " " << H
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\""
      << H - T - B << "\" fill=\"none\" stroke=\"black\"/>\n";
  // Ticks: decades on a log axis, nice numbers otherwise.
  std::vector<double> xt;
  if (log_x) {
    for (double d = std::ceil(x0 - 1e-9); d <= x1 + 1e-9; d += 1) xt.push_back(std::pow(10.0, d));
  } else {
    xt = Ticks(x0, x1);
  }
  for (double t : xt) {
    svg << "<line x1=\"" << px(t) << "\" y1=\"" << H - B << "\" x2=\"" << px(t) << "\" y2=\""
        << H - B + 5 << "\" stroke=\"black\"/><text x=\"" << px(t) << "\" y=\"" << H - B + 18
        << "\" text-anchor=\"middle\">" << G(t) << "</text>\n";
  }
  for (double t : Ticks(y0, y1)) {
    svg << "<line x1=\"" << L - 5 << "\" y1=\"" << py(t) << "\" x2=\"" << L << "\" y2=\"" << py(t)
        << "\" stroke=\"black\"/><text x=\"" << L - 8 << "\" y=\"" << py(t) + 4
        << "\" text-anchor=\"end\">" << G(t) << "</text>\n";
  }
  const std::string x_unit = axis_info[x].value("unit", "");
  svg << "<text x=\"" << L + (W - L - R) / 2 << "\" y=\"" << H - 15 << "\" text-anchor=\"middle\">"
      << Xml(x) << (x_unit.empty() ? "" : " (" + x_unit + ")") << (log_x ? ", log scale" : "")
      << "</text>\n";
  svg << "<text transform=\"translate(18," << T + (H - T - B) / 2
      << ") rotate(-90)\" text-anchor=\"middle\">" << Xml(metric)
      << (units.empty() ? "" : " (" + units + ")") << "</text>\n";
  svg << "<text x=\"" << L << "\" y=\"" << T - 10 << "\">" << Xml(metric)
      << ": mean over seeds, bars +/- 1 standard deviation</text>\n";
  for (size_t k = 0; k < lines.size(); ++k) {
    const char* colour = kColours[k % 8];
    svg << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1.5\" points=\"";
    for (const Stat& s : lines[k]) svg << px(s.x) << "," << py(s.mean) << " ";
    svg << "\"/>\n";
    for (const Stat& s : lines[k]) {
      if (s.n > 1) {
        svg << "<line x1=\"" << px(s.x) << "\" y1=\"" << py(s.mean - s.sd) << "\" x2=\"" << px(s.x)
            << "\" y2=\"" << py(s.mean + s.sd) << "\" stroke=\"" << colour << "\"/>\n";
      }
      svg << "<circle cx=\"" << px(s.x) << "\" cy=\"" << py(s.mean) << "\" r=\"3\" fill=\""
          << colour << "\"><title>" << Xml(x) << " = " << G(s.x) << ": " << G(s.mean) << " +/- "
          << G(s.sd) << " (" << s.n << " seeds)</title></circle>\n";
    }
    if (!line.empty()) {
      const double ly = T + 15 + 18 * k;
      svg << "<line x1=\"" << W - R + 10 << "\" y1=\"" << ly << "\" x2=\"" << W - R + 30
          << "\" y2=\"" << ly << "\" stroke=\"" << colour << "\" stroke-width=\"2\"/><text x=\""
          << W - R + 35 << "\" y=\"" << ly + 4 << "\">" << Xml(line_order[k]) << "</text>\n";
    }
  }
  if (!line.empty()) {
    svg << "<text x=\"" << W - R + 10 << "\" y=\"" << T << "\">" << Xml(line) << "</text>\n";
  }
  svg << "</svg>\n";
  std::string name = metric + "-vs-" + x + ".svg";
  const std::string path = dir + "/" + name;
  WriteFileAtomically({path, request.force, {}, "plot"}, svg.str());
  return path;
}

}  // namespace nlcs
