#include "sweep/plot.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <vector>

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"
#include "io/svg_plot.h"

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
  // One series per line value: the mean over seeds, a bar of one sample
  // standard deviation either side (none for one seed).
  std::vector<PlotSeries> series;
  for (const std::string& lv : line_order) {
    PlotSeries p;
    p.label = line.empty() ? "" : lv;
    p.markers = true;
    for (const auto& [xv, ys] : groups[lv]) {
      const double n = static_cast<double>(ys.size());
      double mean = 0.0, sd = 0.0;
      for (double y : ys) mean += y / n;
      if (ys.size() > 1) {
        for (double y : ys) sd += (y - mean) * (y - mean);
        sd = std::sqrt(sd / (n - 1.0));
      }
      p.x.push_back(xv);
      p.y.push_back(mean);
      p.y_error.push_back(sd);
    }
    series.push_back(std::move(p));
  }
  SvgPlotOptions options;
  options.title = Concat(metric, ": mean over seeds, bars +/- 1 standard deviation");
  options.x = {x, axis_info[x].value("unit", "")};
  options.x.log = log_x;
  options.y = {metric, units};
  options.legend_title = line;
  std::string name = metric + "-vs-" + x + ".svg";
  const std::string path = dir + "/" + name;
  WriteSvgPlot({path, request.force, {}, "plot"}, series, options);
  return path;
}

}  // namespace nlcs
