// io/svg_plot.h: the SVG line plots, read back from their text.
#include "io/svg_plot.h"

#include <doctest/doctest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <regex>
#include <sstream>

#include "core/error.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

// One element of the plot: its tag, attributes, and text (for <text>).
struct Element {
  std::string tag;
  std::map<std::string, std::string> attrs;
  std::string text;
  double Num(const std::string& name) const {
    const auto it = attrs.find(name);
    REQUIRE_MESSAGE(it != attrs.end(), tag, " has no ", name);
    return std::stod(it->second);
  }
  bool Is(const std::string& cls) const {
    const auto it = attrs.find("class");
    return it != attrs.end() && it->second == cls;
  }
};

// Every start tag, in order (the writer emits no comments or CDATA).
std::vector<Element> Parse(const std::string& svg) {
  std::vector<Element> out;
  const std::regex tag(R"(<([a-z]+)((?:\s+[A-Za-z0-9:-]+="[^"]*")*)\s*(/?)>)");
  const std::regex attr(R"re(([A-Za-z0-9:-]+)="([^"]*)")re");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), tag); it != std::sregex_iterator();
       ++it) {
    Element e;
    e.tag = (*it)[1];
    const std::string attrs = (*it)[2];
    for (auto a = std::sregex_iterator(attrs.begin(), attrs.end(), attr);
         a != std::sregex_iterator(); ++a) {
      e.attrs[(*a)[1]] = (*a)[2];
    }
    if (e.tag == "text") {
      const std::size_t from = it->position() + it->length();
      e.text = svg.substr(from, svg.find("</text>", from) - from);
    }
    out.push_back(e);
  }
  return out;
}

std::vector<Element> WithClass(const std::vector<Element>& all, const std::string& cls) {
  std::vector<Element> out;
  for (const Element& e : all)
    if (e.Is(cls)) out.push_back(e);
  return out;
}

struct Box {
  double x0, y0, x1, y1;
  bool Overlaps(const Box& b) const { return x0 < b.x1 && b.x0 < x1 && y0 < b.y1 && b.y0 < y1; }
  bool Inside(const Box& b) const { return x0 >= b.x0 && x1 <= b.x1 && y0 >= b.y0 && y1 <= b.y1; }
};

Box RectBox(const Element& r) {
  return {r.Num("x"), r.Num("y"), r.Num("x") + r.Num("width"), r.Num("y") + r.Num("height")};
}

// The box a <text> covers: SvgTextWidth wide, from 0.8 em above its baseline
// to 0.25 em below (ascenders and descenders of sans-serif faces), turned
// about its anchor point when rotated by -90 degrees.
Box TextBox(const Element& t) {
  const double size = t.attrs.count("font-size") ? t.Num("font-size") : 12.0;
  std::size_t chars = 0;
  for (const char c : t.text) chars += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  const double w = SvgTextWidth(chars, size);
  const std::string anchor = t.attrs.count("text-anchor") ? t.attrs.at("text-anchor") : "start";
  const double start = anchor == "middle" ? -w / 2 : anchor == "end" ? -w : 0.0;
  const double x = t.Num("x"), y = t.Num("y");
  if (t.attrs.count("transform")) {  // rotate(-90 x y): along the text is up the page
    return {x - 0.8 * size, y - start - w, x + 0.25 * size, y - start};
  }
  return {x + start, y - 0.8 * size, x + start + w, y + 0.25 * size};
}

std::vector<std::pair<double, double>> Points(const Element& polyline) {
  std::vector<std::pair<double, double>> out;
  std::istringstream in(polyline.attrs.at("points"));
  double x, y;
  char comma;
  while (in >> x >> comma >> y) out.push_back({x, y});
  return out;
}

// The series' elements, one vector per g.series, in order.
std::vector<std::vector<Element>> Series(const std::string& svg) {
  std::vector<std::vector<Element>> out;
  const std::size_t n = svg.size();
  std::size_t at = 0;
  while ((at = svg.find("<g class=\"series\"", at)) < n) {
    const std::size_t end = svg.find("</g>", at);
    out.push_back(Parse(svg.substr(at, end - at)));
    out.back().erase(out.back().begin());  // the <g> itself
    at = end;
  }
  return out;
}

std::string Scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("nlcs-svg-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

}  // namespace

TEST_CASE("SVG plot: points land where the axis ranges put them, gaps at NaN, round ticks") {
  SvgPlotOptions o;
  o.title = "residual";
  o.x = {"time", "ms"};
  o.y = {"RMS", "nm"};
  o.x.min = 0.0;
  o.x.max = 10.0;
  o.y.min = 0.0;
  o.y.max = 4.0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> x, line, gap;
  for (int k = 0; k <= 10; ++k) {
    x.push_back(k);
    line.push_back(0.3 * k + 0.5);
    gap.push_back(k == 5 ? nan : 1.0);
  }
  const std::string svg = RenderSvgPlot("p.svg", {{"rising", x, line}, {"gap", x, gap}}, o);
  const std::vector<Element> all = Parse(svg);
  const std::vector<Element> frames = WithClass(all, "frame");
  REQUIRE(frames.size() == 1);
  const Box f = RectBox(frames[0]);
  CHECK(frames[0].Num("data-x-min") == 0.0);
  CHECK(frames[0].Num("data-y-max") == 4.0);
  const auto series = Series(svg);
  REQUIRE(series.size() == 2);
  REQUIRE(series[0].size() == 1);
  // Coordinates are written to 0.01 units: that is the tolerance.
  const auto pts = Points(series[0][0]);
  REQUIRE(pts.size() == 11);
  for (int k = 0; k <= 10; ++k) {
    CHECK(std::abs(pts[k].first - (f.x0 + k / 10.0 * (f.x1 - f.x0))) <= 0.006);
    CHECK(std::abs(pts[k].second - (f.y1 - line[k] / 4.0 * (f.y1 - f.y0))) <= 0.006);
  }
  // NaN at x = 5 splits the second series into 0..4 and 6..10.
  REQUIRE(series[1].size() == 2);
  CHECK(Points(series[1][0]).size() == 5);
  CHECK(Points(series[1][1]).size() == 5);
  std::vector<std::string> x_ticks, y_ticks;
  for (const Element& t : WithClass(all, "x-tick")) x_ticks.push_back(t.text);
  for (const Element& t : WithClass(all, "y-tick")) y_ticks.push_back(t.text);
  CHECK(x_ticks == std::vector<std::string>{"0", "2", "4", "6", "8", "10"});
  CHECK(y_ticks == std::vector<std::string>{"0", "1", "2", "3", "4"});
  CHECK(WithClass(all, "x-label").at(0).text == "time (ms)");
  CHECK(WithClass(all, "y-label").at(0).text == "RMS (nm)");
  CHECK(WithClass(all, "title").at(0).text == "residual");
}

TEST_CASE(
    "SVG plot: log axes tick at decades evenly spaced, y <= 0 is a gap, lone points are dots") {
  SvgPlotOptions o;
  o.x = {"photons", ""};
  o.y = {"residual", "nm"};
  o.x.log = o.y.log = true;
  const std::vector<double> x = {1, 10, 100, 1e3, 1e4};
  const std::string svg = RenderSvgPlot(
      "log.svg",
      {{"decades", x, {1.0, 10.0, 100.0, 1e3, 1e4}}, {"zero", x, {100, 100, 0, 100, -1}}}, o);
  const std::vector<Element> all = Parse(svg);
  const Box f = RectBox(WithClass(all, "frame").at(0));
  std::vector<std::string> labels;
  std::vector<double> ys;
  for (const Element& t : WithClass(all, "x-tick")) labels.push_back(t.text);
  CHECK(labels == std::vector<std::string>{"1", "10", "100", "1e+03", "1e+04"});
  labels.clear();
  for (const Element& t : WithClass(all, "y-tick")) {
    labels.push_back(t.text);
    ys.push_back(t.Num("y"));
  }
  CHECK(labels == std::vector<std::string>{"1", "10", "100", "1e+03", "1e+04"});
  for (std::size_t k = 2; k < ys.size(); ++k)
    CHECK(std::abs((ys[k] - ys[k - 1]) - (ys[1] - ys[0])) < 0.02);
  // x spans exactly the data: 1 at the left edge and 1e4 at the right, decades a quarter apart.
  const auto series = Series(svg);
  const auto pts = Points(series.at(0).at(0));
  REQUIRE(pts.size() == 5);
  for (int k = 0; k < 5; ++k)
    CHECK(std::abs(pts[k].first - (f.x0 + k / 4.0 * (f.x1 - f.x0))) <= 0.006);
  // 100, 100, then 0 (no log) and -1: one segment, then 100 at x = 1e3 alone: a dot.
  REQUIRE(series.at(1).size() == 2);
  CHECK(series[1][0].tag == "polyline");
  CHECK(Points(series[1][0]).size() == 2);
  CHECK(series[1][1].tag == "circle");
  CHECK(std::abs(series[1][1].Num("cx") - (f.x0 + 0.75 * (f.x1 - f.x0))) <= 0.006);
  // Within one decade the ticks are 1-2-5 steps.
  o.x.log = false;
  const std::vector<Element> narrow =
      Parse(RenderSvgPlot("log.svg", {{"", {0.0, 1.0}, {30.0, 400.0}}}, o));
  labels.clear();
  for (const Element& t : WithClass(narrow, "y-tick")) labels.push_back(t.text);
  CHECK(labels == std::vector<std::string>{"50", "100", "200"});
}

TEST_CASE("SVG plot: error bars span y -/+ e, and the range holds them") {
  SvgPlotOptions o;
  o.x = {"flux", "photons"};
  o.y = {"residual", "waves"};
  PlotSeries s{"seeds", {1, 2, 3}, {1.0, 2.0, 3.0}, {0.5, 0.0, 1.0}, true};
  const std::string svg = RenderSvgPlot("e.svg", {s}, o);
  const std::vector<Element> all = Parse(svg);
  const Element frame = WithClass(all, "frame").at(0);
  const Box f = RectBox(frame);
  // Data 0.5 .. 4 with 5% of 3.5 to spare at each end.
  CHECK(frame.Num("data-y-min") == doctest::Approx(0.5 - 0.175));
  CHECK(frame.Num("data-y-max") == doctest::Approx(4.0 + 0.175));
  // With markers x too has 5% of its span (1 .. 3) to spare: no dot on the frame.
  CHECK(frame.Num("data-x-min") == doctest::Approx(0.9));
  CHECK(frame.Num("data-x-max") == doctest::Approx(3.1));
  const double lo = frame.Num("data-y-min"), hi = frame.Num("data-y-max");
  const auto py = [&](double v) { return f.y1 - (v - lo) / (hi - lo) * (f.y1 - f.y0); };
  const std::vector<Element> bars = WithClass(all, "error");
  REQUIRE(bars.size() == 2);  // none where e = 0
  CHECK(std::abs(bars[0].Num("y1") - py(0.5)) <= 0.006);
  CHECK(std::abs(bars[0].Num("y2") - py(1.5)) <= 0.006);
  CHECK(std::abs(bars[1].Num("y1") - py(2.0)) <= 0.006);
  CHECK(std::abs(bars[1].Num("y2") - py(4.0)) <= 0.006);
  int dots = 0;
  const auto series = Series(svg);
  for (const Element& e : series.at(0)) dots += e.tag == "circle";
  CHECK(dots == 3);  // markers
}

TEST_CASE("SVG plot: the legend and every text lie inside the viewBox and clear of each other") {
  SvgPlotOptions o;
  o.title =
      "a long title that is wider than the plot area of this small plot, so it sets the width";
  o.x = {"time", "ms"};
  o.y = {"residual wavefront RMS", "nm"};
  o.y.log = true;
  o.legend_title = "gain";
  o.plot_width = 200;
  o.plot_height = 120;
  std::vector<PlotSeries> series;
  for (int k = 0; k < 9; ++k) {  // a legend taller than the plot
    series.push_back({"closed loop, gain 0." + std::to_string(k), {0, 1000.0}, {10.0 + k, 1e3}});
  }
  const std::string svg = RenderSvgPlot("l.svg", series, o);
  const std::vector<Element> all = Parse(svg);
  const Element root = all.at(0);
  REQUIRE(root.tag == "svg");
  std::istringstream vb(root.attrs.at("viewBox"));
  Box view{};
  vb >> view.x0 >> view.y0 >> view.x1 >> view.y1;
  const Box frame = RectBox(WithClass(all, "frame").at(0));
  const Box legend = RectBox(WithClass(all, "legend-box").at(0));
  CHECK(legend.Inside(view));
  CHECK(frame.Inside(view));
  CHECK_FALSE(legend.Overlaps(frame));
  // The legend's own texts are inside its box; every other text is outside it,
  // off the frame, inside the view and clear of every other text.
  const std::size_t legend_at = svg.find("<g class=\"legend\">");
  const std::vector<Element> legend_items = Parse(svg.substr(legend_at));
  for (const Element& t : legend_items) {
    if (t.tag == "text") CHECK_MESSAGE(TextBox(t).Inside(legend), t.text);
  }
  std::vector<Element> texts;
  for (const Element& t : Parse(svg.substr(0, legend_at)))
    if (t.tag == "text") texts.push_back(t);
  REQUIRE(texts.size() > 8);
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const Box b = TextBox(texts[i]);
    CHECK_MESSAGE(b.Inside(view), texts[i].text);
    CHECK_MESSAGE(!b.Overlaps(legend), texts[i].text);
    CHECK_MESSAGE(!b.Overlaps(frame), texts[i].text);
    for (std::size_t j = i + 1; j < texts.size(); ++j)
      CHECK_MESSAGE(!b.Overlaps(TextBox(texts[j])), texts[i].text, " / ", texts[j].text);
  }
}

TEST_CASE("SVG plot: lines beyond the axis ranges are clipped at the frame") {
  SvgPlotOptions o;
  o.x.min = 2.0;
  o.x.max = 8.0;
  o.y.min = 0.0;
  o.y.max = 1.0;
  const std::string svg = RenderSvgPlot(
      "c.svg", {{"", {0, 1, 3, 5, 7, 9, 10}, {-5.0, 0.5, 2.0, -1e300, 0.5, 1e300, 0.5}}}, o);
  const Box f = RectBox(WithClass(Parse(svg), "frame").at(0));
  int points = 0;
  const auto series = Series(svg);
  for (const Element& e : series.at(0)) {
    REQUIRE(e.tag == "polyline");
    for (const auto& [x, y] : Points(e)) {
      ++points;
      CHECK(x >= f.x0 - 0.006);
      CHECK(x <= f.x1 + 0.006);
      CHECK(y >= f.y0 - 0.006);
      CHECK(y <= f.y1 + 0.006);
    }
  }
  CHECK(points == 5);
  // 1 -> 3 leaves through the top before x = 2; 3 -> 5 and 5 -> 7 -> 9 run to
  // +-1e300: vertical lines over the whole height at x = 3 and x = 7.
  REQUIRE(series[0].size() == 2);
  const double w = f.x1 - f.x0;
  for (const auto& [index, x] : {std::pair{0, 3.0}, std::pair{1, 7.0}}) {
    const auto pts = Points(series[0][index]);
    CHECK(std::abs(pts.front().first - (f.x0 + (x - 2.0) / 6.0 * w)) <= 0.006);
    CHECK(std::abs(pts.back().first - pts.front().first) <= 0.006);
    CHECK(std::abs(std::abs(pts.back().second - pts.front().second) - (f.y1 - f.y0)) <= 0.006);
  }
}

TEST_CASE("SVG plot bad input: one line each, naming the series or option") {
  const std::vector<double> x = {0, 1, 2}, y = {1, 2, 3};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto error = [](const std::vector<PlotSeries>& s, const SvgPlotOptions& o) {
    try {
      RenderSvgPlot("x.svg", s, o);
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK(error({}, {}) == "x.svg: no series to plot");
  CHECK(error({{"a", x, y}, {"b", x, {1, 2}}}, {}) ==
        "x.svg: series 1 (\"b\") has 3 x values but 2 y values");
  CHECK(error({{"a", x, y, {1.0}}}, {}) ==
        "x.svg: series 0 (\"a\") has 3 y values but 1 error bars");
  CHECK(error({{"", {}, {}}}, {}) == "x.svg: series 0 has no points");
  CHECK(error({{"a", x, y}, {"floor", x, {nan, nan, nan}}}, {}) ==
        "x.svg: series 1 (\"floor\") has no finite point");
  SvgPlotOptions log;
  log.y.log = true;
  CHECK(error({{"a", x, {0.0, -1.0, nan}}}, log) ==
        "x.svg: series 0 (\"a\") has no finite point with values > 0 on its log axes");
  log.y.min = 0.0;
  CHECK(error({{"a", x, y}}, log) == "SvgPlotOptions.y.min = 0: must be > 0 on a log axis");
  SvgPlotOptions small;
  small.plot_width = 10;
  CHECK(error({{"a", x, y}}, small) == "SvgPlotOptions.plot_width = 10: must be in [64, 8192]");
  SvgPlotOptions bad;
  bad.y.max = nan;
  CHECK(error({{"a", x, y}}, bad) == "SvgPlotOptions.y.max = nan: must be finite");
  bad = {};
  bad.x.min = 5.0;
  CHECK(
      error({{"a", x, y}}, bad) ==
      "SvgPlotOptions: x range min = 5, max = 2: min must be below max (set both x.min and x.max)");
  CHECK(error({{"a", {-1e308, 1e308}, {1, 2}}}, {}) ==
        "SvgPlotOptions: x data from -1e+308 to 1e+308 is too wide to draw; set x.min and x.max");
  CHECK(error({{"a", x, y}}, {}) == "no error");  // the checks above can fail
}

TEST_CASE(
    "SVG plot file: written whole through an AtomicFile, an existing one kept without overwrite") {
  const std::string path = Scratch("plot.svg");
  const std::vector<PlotSeries> s = {{"a", {0, 1}, {1, 2}}};
  WriteSvgPlot(OutputTarget{path, false}, s, {});
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(text == RenderSvgPlot(path, s, {}));
  CHECK_THROWS_AS(WriteSvgPlot(OutputTarget{path, false}, s, {}), IoError);
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(fs::path(path).parent_path()))
    ++files;
  CHECK(files == 1);  // no temporary left beside it
  fs::remove_all(fs::path(path).parent_path());
}
