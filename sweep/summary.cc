#include "sweep/summary.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "core/files.h"
#include "core/format.h"
#include "io/h5.h"
#include "sweep/point.h"

namespace nlcs {
namespace {

using nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Number(const json& j) { return j.is_number() ? j.get<double>() : kNaN; }

std::string CsvNumber(double v) {
  if (std::isnan(v)) return "";
  return ShortestText(v);
}

// RFC 4180: a field with a comma, quote or line break is quoted, quotes doubled.
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

struct Column {
  std::string name, units, key;  // key: the scene key of an axis
  bool text = false;
  std::vector<double> numbers;
  std::vector<std::string> strings;
};

Column Col(std::string name, std::string units = "", std::string key = "", bool text = false) {
  Column c;
  c.name = std::move(name);
  c.units = std::move(units);
  c.key = std::move(key);
  c.text = text;
  return c;
}

std::vector<Column> Table(const Study& study, const std::vector<std::optional<json>>& markers) {
  const std::vector<StudyPoint> points = ExpandPoints(study);
  const std::vector<MetricColumn> metrics = MetricColumns(study.command);
  std::vector<Column> cols;
  cols.push_back(Col("point"));
  cols.push_back(Col("seed"));
  for (const StudyAxis& a : study.axes) {
    Column c = Col(a.key, a.unit, a.key);
    for (const AxisValue& v : a.values) c.text = c.text || !v.number;
    cols.push_back(c);
  }
  cols.push_back(Col("status", "", "", true));
  cols.push_back(Col("error", "", "", true));
  for (const MetricColumn& m : metrics) cols.push_back(Col(m.name, m.units));
  cols.push_back(Col("time_s", "s"));
  cols.push_back(Col("warnings"));
  for (const StudyPoint& p : points) {
    const std::optional<json>& m = markers[p.index];
    size_t c = 0;
    cols[c++].numbers.push_back(p.index);
    cols[c++].numbers.push_back(p.seed ? double(*p.seed) : kNaN);
    for (size_t a = 0; a < study.axes.size(); ++a, ++c) {
      const AxisValue& v = study.axes[a].values[p.value_index[a]];
      cols[c].numbers.push_back(v.number.value_or(kNaN));
      cols[c].strings.push_back(v.text);
    }
    cols[c++].strings.push_back(m ? (*m)["status"].get<std::string>() : "pending");
    cols[c++].strings.push_back(m ? (*m).value("error", "") : "");
    for (const MetricColumn& metric : metrics) {
      cols[c++].numbers.push_back(
          m && (*m)["metrics"].contains(metric.name) ? Number((*m)["metrics"][metric.name]) : kNaN);
    }
    cols[c++].numbers.push_back(m && m->contains("time_s") ? Number((*m)["time_s"]) : kNaN);
    cols[c++].numbers.push_back(m ? double((*m)["warnings"].size()) : kNaN);
  }
  return cols;
}

std::string Csv(const std::vector<Column>& cols) {
  std::ostringstream out;
  for (size_t c = 0; c < cols.size(); ++c) out << (c ? "," : "") << CsvField(cols[c].name);
  out << "\n";
  const size_t n = cols[0].numbers.size();
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < cols.size(); ++c) {
      if (c) out << ",";
      const Column& col = cols[c];
      if (col.text || (col.numbers.empty() && !col.strings.empty())) {
        out << CsvField(col.strings[i]);
      } else if (!col.key.empty()) {
        out << CsvNumber(col.numbers[i]);
      } else if (c < 2 || col.name == "warnings" || col.name == "iterations") {
        out << (std::isnan(col.numbers[i]) ? "" : std::to_string(std::llround(col.numbers[i])));
      } else {
        out << CsvNumber(col.numbers[i]);
      }
    }
    out << "\n";
  }
  return out.str();
}

void WriteH5(const Study& study, const std::vector<Column>& cols, const std::string& path) {
  h5::WriteAtomically({path, true, {}, "summary"}, [&](const h5::File& file) {
    file.SetAttribute("default", "entry");
    file.SetAttribute("creator", "nlcs sweep");
    const h5::Group entry = file.CreateGroup("entry", "NXentry");
    entry.SetAttribute("default", "summary");
    entry.WriteString("title", Concat("nlcs sweep ", study.path));
    entry.WriteString("study_file", study.path);
    entry.WriteString("scene_file", study.scene_path);
    entry.WriteString("command", study.command);
    entry.WriteString("study_hash", HashText(study.canonical));
    const h5::Group data = entry.CreateGroup("summary", "NXdata");
    // The first metric against the point number; each column has length N.
    const std::string signal = MetricColumns(study.command).front().name;
    data.SetAttribute("signal", signal);
    data.SetAttribute("axes", "point");
    data.SetAttribute("point_indices", std::int64_t{0});
    std::vector<std::string> order;
    for (const Column& col : cols) order.push_back(col.name);
    data.SetAttribute("columns", order);
    const std::uint64_t n = cols[0].numbers.size();
    for (const Column& col : cols) {
      const bool strings = col.numbers.empty() || col.text;
      if (strings) {
        size_t width = 1;
        for (const std::string& s : col.strings) width = std::max(width, s.size());
        h5::Dataset d = data.CreateFixedStrings(col.name, n, width);
        for (std::uint64_t i = 0; i < n; ++i) d.WriteStringAt(i, col.strings[i]);
        if (!col.key.empty()) d.SetAttribute("key", col.key);
        continue;
      }
      const h5::Dataset d = data.Write(col.name, col.numbers.data(), {n}, false);
      if (!col.units.empty()) d.SetAttribute("units", col.units);
      if (!col.key.empty()) d.SetAttribute("key", col.key);
      if (col.name == "seed") d.SetAttribute("note", "NaN: the scene's own seeds");
    }
  });
}

}  // namespace

std::vector<std::string> SummaryColumns(const Study& study) {
  std::vector<std::string> names;
  for (const Column& c :
       Table(study, std::vector<std::optional<json>>(ExpandPoints(study).size()))) {
    names.push_back(c.name);
  }
  return names;
}

void WriteSummary(const Study& study, const std::vector<std::optional<json>>& markers,
                  const std::string& out_dir) {
  const std::vector<Column> cols = Table(study, markers);
  WriteH5(study, cols, out_dir + "/summary.h5");
  WriteFileAtomically({out_dir + "/summary.csv", true, {}, "summary"}, Csv(cols));
}

}  // namespace nlcs
