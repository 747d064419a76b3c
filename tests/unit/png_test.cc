// PNG pictures: written files read back with libpng; geometry from internal::RenderPicture.
#include "io/png.h"

#include <doctest/doctest.h>
#include <png.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numbers>

#include "core/error.h"

using namespace nlcs;
using internal::Rgb;
namespace fs = std::filesystem;

namespace {

std::string Scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("nlcs-png-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

struct Decoded {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
  Rgb At(int x, int y) const {
    const std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
    return {p[0], p[1], p[2]};
  }
};

Decoded ReadPng(const std::string& path) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  REQUIRE_MESSAGE(png_image_begin_read_from_file(&image, path.c_str()) != 0, image.message);
  CHECK(image.format == PNG_FORMAT_RGB);  // written as 8-bit RGB, no alpha
  image.format = PNG_FORMAT_RGB;
  Decoded out;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.rgb.resize(PNG_IMAGE_SIZE(image));
  REQUIRE_MESSAGE(png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr) != 0,
                  image.message);
  return out;
}

// The colour of image sample (i, j) in a panel drawn at `zoom` (row 0 at the bottom).
Rgb Sample(const Decoded& png, const internal::Rect& panel, int zoom, int i, int j) {
  return png.At(panel.x + j * zoom + zoom / 2, panel.y + panel.height - 1 - i * zoom - zoom / 2);
}

std::string Str(Rgb c) { return Concat(int{c.r}, ",", int{c.g}, ",", int{c.b}); }

}  // namespace

TEST_CASE("PNG picture: size, orientation, colour bar ends, mask and NaN") {
  constexpr int kRows = 30, kCols = 40, kZoom = 4;
  RealArray<double> image(kRows, kCols);
  for (int i = 0; i < kRows; ++i) {
    for (int j = 0; j < kCols; ++j) image(i, j) = i;  // grows upwards: 0 .. 29
  }
  image(10, 20) = std::numeric_limits<double>::quiet_NaN();
  image(11, 20) = std::numeric_limits<double>::infinity();
  RealArray<double> mask = RealArray<double>::Ones(kRows, kCols);
  mask.block(0, 30, 5, 10) = 0.0;  // bottom-right corner hidden
  mask(29, 30) = 0.5;              // 0.5 is hidden too

  PictureOptions options;
  options.title = "Gradient (rad)";
  options.units = "rad";
  options.mask = &mask;
  options.scale = kZoom;
  const std::string path = Scratch("gradient.png");
  WritePicture(OutputTarget{path, true}, image, options);
  CHECK_FALSE(fs::exists(path + ".tmp." + std::to_string(::getpid())));

  const Decoded png = ReadPng(path);
  const internal::Picture layout = internal::RenderPicture(path, {&image}, {}, options);
  CHECK(png.width == layout.width);
  CHECK(png.height == layout.height);
  CHECK(png.rgb == layout.rgb);
  REQUIRE(layout.panels.size() == 1);
  const internal::Rect& panel = layout.panels[0];
  CHECK(panel.width == kCols * kZoom);
  CHECK(panel.height == kRows * kZoom);
  CHECK(layout.bar.x > panel.x + panel.width);  // bar on the right
  CHECK(layout.bar.height == panel.height);

  // The range is the finite, shown data: NaN, inf and masked samples do not stretch it.
  CHECK(layout.min == 0.0);
  CHECK(layout.max == 29.0);
  CHECK(layout.tick_labels == std::vector<std::string>{"0", "7.25", "14.5", "21.8", "29"});

  // viridis ends, as matplotlib rounds them to 8 bits.
  const Rgb viridis_low = {68, 1, 84}, viridis_high = {253, 231, 37};
  CHECK(internal::ColormapColour(Colormap::kViridis, 0.0) == viridis_low);
  CHECK(internal::ColormapColour(Colormap::kViridis, 1.0) == viridis_high);
  const internal::Rect& bar = layout.bar;
  for (int x = bar.x; x < bar.x + bar.width; ++x) {
    CHECK(png.At(x, bar.y) == viridis_high);
    CHECK(png.At(x, bar.y + bar.height - 1) == viridis_low);
  }

  // Row 0 at the bottom, row 29 at the top.
  CHECK(Sample(png, panel, kZoom, 0, 0) == viridis_low);
  CHECK(Sample(png, panel, kZoom, kRows - 1, 0) == viridis_high);
  CHECK(png.At(panel.x, panel.y + panel.height - 1) == viridis_low);  // bottom-left pixel

  const Rgb hidden = internal::MaskColour(Colormap::kViridis);
  CHECK(Sample(png, panel, kZoom, 0, 30) == hidden);
  CHECK(Sample(png, panel, kZoom, 4, 39) == hidden);
  CHECK(Sample(png, panel, kZoom, 5, 39) != hidden);
  CHECK(Sample(png, panel, kZoom, 29, 30) == hidden);
  CHECK(Sample(png, panel, kZoom, 10, 20) == hidden);  // NaN
  CHECK(Sample(png, panel, kZoom, 11, 20) == hidden);  // inf
  CHECK(Sample(png, panel, kZoom, 12, 20) ==
        internal::ColormapColour(Colormap::kViridis, 12 / 29.0));
  fs::remove_all(fs::path(path).parent_path());
}

TEST_CASE("PNG picture row: shared range and bar, one panel per image") {
  constexpr int kSize = 16, kZoom = 3;
  std::vector<RealArray<double>> planes;
  for (int k = 0; k < 4; ++k) planes.push_back(RealArray<double>::Constant(kSize, kSize, k));
  const std::vector<std::string> titles = {"z = -2 mm", "z = -1 mm", "z = +1 mm", "z = +2 mm"};
  PictureOptions options;
  options.title = "Measured planes";
  // A string moved in, not a literal copied: GCC 12 at -O3 otherwise warns here
  // (-Wmaybe-uninitialized, a false positive that comes and goes with inlining elsewhere).
  options.units = std::string("e-");
  options.colormap = Colormap::kGrey;
  options.scale = kZoom;
  const std::string path = Scratch("row.png");
  WritePictureRow(OutputTarget{path, true}, planes, titles, options);

  const Decoded png = ReadPng(path);
  std::vector<const RealArray<double>*> pointers;
  for (const auto& p : planes) pointers.push_back(&p);
  const internal::Picture layout = internal::RenderPicture(path, pointers, titles, options);
  CHECK(png.width == layout.width);
  CHECK(png.height == layout.height);
  REQUIRE(layout.panels.size() == 4);
  CHECK(layout.min == 0.0);
  CHECK(layout.max == 3.0);
  for (int k = 0; k < 4; ++k) {
    const internal::Rect& panel = layout.panels[k];
    CHECK(panel.width == kSize * kZoom);
    if (k > 0) CHECK(panel.x > layout.panels[k - 1].x + layout.panels[k - 1].width);
    const Rgb expected = internal::ColormapColour(Colormap::kGrey, k / 3.0);
    CHECK_MESSAGE(Sample(png, panel, kZoom, 8, 8) == expected, "panel ", k, ": ",
                  Str(Sample(png, panel, kZoom, 8, 8)));
  }
  CHECK(layout.bar.x > layout.panels[3].x + layout.panels[3].width);
  CHECK(png.At(layout.bar.x + 1, layout.bar.y) == Rgb{255, 255, 255});
  CHECK(png.At(layout.bar.x + 1, layout.bar.y + layout.bar.height - 1) == Rgb{0, 0, 0});
  fs::remove_all(fs::path(path).parent_path());
}

TEST_CASE("PNG colour ranges: kRedBlue is symmetric, min/max override, cyclic ends meet") {
  RealArray<double> image(2, 2);
  image << -1.0, 3.0, 0.5, 2.0;
  PictureOptions options;
  options.colormap = Colormap::kRedBlue;
  internal::Picture p = internal::RenderPicture("x.png", {&image}, {}, options);
  CHECK(p.min == -3.0);
  CHECK(p.max == 3.0);
  CHECK(p.tick_labels == std::vector<std::string>{"-3", "-1.5", "0", "1.5", "3"});
  // The diverging map's middle is (near) white and its ends are blue (low) and red (high).
  const Rgb middle = internal::ColormapColour(Colormap::kRedBlue, 0.5);
  CHECK(middle.r > 240);
  CHECK(middle.g > 240);
  CHECK(middle.b > 240);
  CHECK(internal::ColormapColour(Colormap::kRedBlue, 0.0).b >
        internal::ColormapColour(Colormap::kRedBlue, 0.0).r);
  CHECK(internal::ColormapColour(Colormap::kRedBlue, 1.0).r >
        internal::ColormapColour(Colormap::kRedBlue, 1.0).b);

  options.min = -std::numbers::pi;
  options.max = std::numbers::pi;
  options.colormap = Colormap::kTwilight;
  p = internal::RenderPicture("x.png", {&image}, {}, options);
  CHECK(p.tick_labels == std::vector<std::string>{"-3.14", "-1.57", "0", "1.57", "3.14"});
  const Rgb start = internal::ColormapColour(Colormap::kTwilight, 0.0);
  const Rgb end = internal::ColormapColour(Colormap::kTwilight, 1.0);
  // Cyclic: the two ends differ by at most 1 in 255 (matplotlib's own table does).
  CHECK(std::abs(start.r - end.r) + std::abs(start.g - end.g) + std::abs(start.b - end.b) <= 1);

  // The mask colour is one the map never takes.
  for (const Colormap map :
       {Colormap::kViridis, Colormap::kGrey, Colormap::kTwilight, Colormap::kRedBlue}) {
    for (int k = 0; k <= 255; ++k) {
      CHECK(internal::ColormapColour(map, k / 255.0) != internal::MaskColour(map));
    }
  }

  // A flat image still gets a usable range.
  const RealArray<double> flat = RealArray<double>::Constant(3, 3, 2.0);
  p = internal::RenderPicture("x.png", {&flat}, {}, PictureOptions{});
  CHECK(p.min < 2.0);
  CHECK(p.max > 2.0);
}

TEST_CASE("PNG pictures of nothing finite do not crash") {
  const RealArray<double> nans =
      RealArray<double>::Constant(8, 8, std::numeric_limits<double>::quiet_NaN());
  const std::string path = Scratch("nan.png");
  PictureOptions options;
  options.title = "all NaN";
  WritePicture(OutputTarget{path, true}, nans, options);
  const Decoded png = ReadPng(path);
  const internal::Picture layout = internal::RenderPicture(path, {&nans}, {}, options);
  CHECK(png.At(layout.panels[0].x, layout.panels[0].y) == internal::MaskColour(Colormap::kViridis));
  fs::remove_all(fs::path(path).parent_path());
}

TEST_CASE("PNG bad input: unwritable path, empty image, mismatched mask, bad options") {
  const RealArray<double> image = RealArray<double>::Zero(4, 6);
  const std::string unwritable = "/nonexistent-nlcs-dir/sub/picture.png";
  CHECK_THROWS_AS(WritePicture(OutputTarget{unwritable, true}, image, {}), IoError);
  try {
    WritePicture(OutputTarget{unwritable, true}, image, {});
  } catch (const IoError& e) {
    CHECK(std::string(e.what()).find(unwritable) != std::string::npos);
    CHECK(std::string(e.what()).find("does not exist") != std::string::npos);
  }

  CHECK_THROWS_AS(WritePicture(OutputTarget{"x.png", true}, RealArray<double>(0, 5), {}), InvalidArgument);
  const RealArray<double> wrong_mask = RealArray<double>::Ones(6, 4);
  PictureOptions options;
  options.mask = &wrong_mask;
  CHECK_THROWS_WITH_AS(WritePicture(OutputTarget{"x.png", true}, image, options),
                       "x.png: PictureOptions.mask is 4x6 but image 0 is 6x4", InvalidArgument);
  CHECK_THROWS_AS(WritePictureRow(OutputTarget{"x.png", true}, {}, {}, {}), InvalidArgument);
  CHECK_THROWS_AS(WritePictureRow(OutputTarget{"x.png", true}, {image, image}, {"one"}, {}), InvalidArgument);

  options = {};
  options.min = 1.0;
  options.max = 1.0;
  CHECK_THROWS_AS(WritePicture(OutputTarget{"x.png", true}, image, options), InvalidArgument);
  options.max = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH_AS(WritePicture(OutputTarget{"x.png", true}, image, options),
                       "PictureOptions.max = nan: must be finite", InvalidArgument);
  options = {};
  options.scale = -1;
  CHECK_THROWS_AS(WritePicture(OutputTarget{"x.png", true}, image, options), InvalidArgument);
  CHECK_FALSE(fs::exists("x.png"));
}

namespace {

// Whether `c` is drawn anywhere in row y between columns x0 and x1 (inclusive).
bool InRow(const Decoded& png, int y, int x0, int x1, Rgb c) {
  for (int x = x0; x <= x1; ++x) {
    if (png.At(x, y) == c) return true;
  }
  return false;
}

bool Inside(const internal::Rect& r, int x, int y) {
  return x >= r.x && x < r.x + r.width && y >= r.y && y < r.y + r.height;
}

}  // namespace

TEST_CASE("PNG line plot: size, a constant series on its row, a gap at NaN, ticks, legend") {
  // 201 x 121 px: x 0..10 is 20 px a unit and y 0..4 is 30 px a unit, so every point
  // falls on a whole pixel and no rounding decides the expected rows and columns.
  LinePlotOptions options;
  options.title = "residual";
  options.x_label = "time (ms)";
  options.y_label = "RMS (nm)";
  options.y_min = 0.0;
  options.y_max = 4.0;
  options.plot_width = 201;
  options.plot_height = 121;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> x, flat, gap;
  for (int k = 0; k <= 10; ++k) {
    x.push_back(k);
    flat.push_back(2.0);
    gap.push_back(k == 5 ? nan : 1.0);
  }
  const std::vector<LineSeries> series = {{"two", x, flat}, {"one, gap at 5", x, gap}};
  const std::string path = Scratch("lines.png");
  WriteLinePlot(OutputTarget{path, true}, series, options);
  CHECK_FALSE(fs::exists(path + ".tmp." + std::to_string(::getpid())));

  const Decoded png = ReadPng(path);
  const internal::LinePlot plot = internal::RenderLinePlot(path, series, options);
  CHECK(png.width == plot.picture.width);
  CHECK(png.height == plot.picture.height);
  CHECK(png.rgb == plot.picture.rgb);
  const internal::Rect& area = plot.area;
  CHECK(area.width == 201);
  CHECK(area.height == 121);
  CHECK(plot.x_min == 0.0);  // x: the data range exactly
  CHECK(plot.x_max == 10.0);
  CHECK(plot.x_tick_labels == std::vector<std::string>{"0", "2", "4", "6", "8", "10"});
  CHECK(plot.y_tick_labels == std::vector<std::string>{"0", "1", "2", "3", "4"});

  const Rgb first = internal::SeriesColour(0), second = internal::SeriesColour(1);
  CHECK(first != second);
  const int row_two = area.y + 60, row_one = area.y + 90;  // y = 2 and y = 1
  for (int col = area.x; col < area.x + area.width; ++col) {
    CHECK_MESSAGE(png.At(col, row_two) == first, "column ", col - area.x, ": ",
                  Str(png.At(col, row_two)));
    // A one-pixel line at this size: nothing of it two rows away.
    CHECK(png.At(col, row_two - 2) != first);
    CHECK(png.At(col, row_two + 2) != first);
  }
  // The second series runs x = 0..4 (columns 0..80) and 6..10 (120..200); NaN at 5 is a gap.
  for (int col = 0; col < area.width; ++col) {
    const bool drawn = col <= 80 || col >= 120;
    CHECK_MESSAGE((png.At(area.x + col, row_one) == second) == drawn, "column ", col, ": ",
                  Str(png.At(area.x + col, row_one)));
  }

  // The legend lies right of the plot and shows both colours.
  const internal::Rect& legend = plot.legend;
  REQUIRE(legend.width > 0);
  CHECK(legend.x > area.x + area.width);
  CHECK(legend.x + legend.width <= png.width);
  bool legend_first = false, legend_second = false;
  for (int y = legend.y; y < legend.y + legend.height; ++y) {
    legend_first |= InRow(png, y, legend.x, legend.x + legend.width - 1, first);
    legend_second |= InRow(png, y, legend.x, legend.x + legend.width - 1, second);
  }
  CHECK(legend_first);
  CHECK(legend_second);

  // Without labels there is no legend.
  const internal::LinePlot unlabelled = internal::RenderLinePlot(path, {{"", x, flat}}, options);
  CHECK(unlabelled.legend.width == 0);
  CHECK(unlabelled.picture.width < plot.picture.width);
  fs::remove_all(fs::path(path).parent_path());
}

TEST_CASE("PNG line plot: log y axis puts decades evenly, y <= 0 is a gap, lone points are dots") {
  LinePlotOptions options;
  options.log_y = true;
  options.y_min = 1.0;
  options.y_max = 1e4;
  options.plot_width = 201;   // x 0..4: 50 px a unit
  options.plot_height = 121;  // 4 decades: 30 px each
  const std::vector<double> x = {0, 1, 2, 3, 4};
  const std::vector<LineSeries> series = {{"decades", x, {1.0, 10.0, 100.0, 1e3, 1e4}},
                                          {"zero", x, {100.0, 100.0, 0.0, 100.0, -1.0}}};
  const internal::LinePlot plot = internal::RenderLinePlot("log.png", series, options);
  const Decoded png{plot.picture.width, plot.picture.height, plot.picture.rgb};
  const internal::Rect& area = plot.area;
  CHECK(plot.y_tick_labels == std::vector<std::string>{"1", "10", "100", "1e+03", "1e+04"});
  const Rgb first = internal::SeriesColour(0), second = internal::SeriesColour(1);
  for (int k = 0; k <= 4; ++k) {
    // 10^k at x = k: column 50 k, row 120 - 30 k from the top of the area.
    const int col = area.x + 50 * k, row = area.y + 120 - 30 * k;
    CHECK_MESSAGE(png.At(col, row) == first, "point ", k, ": ", Str(png.At(col, row)));
  }
  // 100 (row 60) at x = 0, 1 and 3; y = 0 at x = 2 and y = -1 at x = 4 cannot be drawn on a
  // log axis: the segments 1-2 and 2-3 are gaps and x = 3, alone, is a dot.
  const int row = area.y + 60;
  for (int col = 0; col <= 50; ++col) CHECK(png.At(area.x + col, row) == second);
  CHECK_FALSE(InRow(png, row, area.x + 53, area.x + 146, second));
  for (int col = 149; col <= 151; ++col) CHECK(png.At(area.x + col, row) == second);  // the dot
  CHECK_FALSE(InRow(png, row, area.x + 154, area.x + area.width - 1, second));

  // By default the range is the data's with 5% of its log10 span to spare at each end.
  options.y_min.reset();
  options.y_max.reset();
  const internal::LinePlot fitted = internal::RenderLinePlot("log.png", {series[0]}, options);
  CHECK(fitted.y_min == doctest::Approx(std::pow(10.0, -0.2)));
  CHECK(fitted.y_max == doctest::Approx(std::pow(10.0, 4.2)));
  // Within one decade the ticks are 1-2-5 steps.
  const internal::LinePlot narrow =
      internal::RenderLinePlot("log.png", {{"", {0.0, 1.0}, {30.0, 400.0}}}, options);
  CHECK(narrow.y_tick_labels == std::vector<std::string>{"50", "100", "200"});
  // Two decades labelled alone would be too few: 1-2-5 again.
  options.y_min = 15.0;
  options.y_max = 1100.0;
  const internal::LinePlot two = internal::RenderLinePlot("log.png", {series[0]}, options);
  CHECK(two.y_tick_labels == std::vector<std::string>{"20", "50", "100", "200", "500", "1e+03"});
}

TEST_CASE("PNG line plot: points outside the axis ranges are clipped, never drawn elsewhere") {
  LinePlotOptions options;
  options.x_min = 2.0;
  options.x_max = 8.0;
  options.y_min = 0.0;
  options.y_max = 1.0;
  options.plot_width = 601;  // 100 px a unit along x and along y
  options.plot_height = 101;
  const std::vector<LineSeries> series = {
      // Through the area and far beyond it: at +-1e300 the segments from x = 3, 7 and 7 are
      // vertical lines in the area.
      {"", {0, 1, 3, 5, 7, 9, 10}, {-5.0, 0.5, 2.0, -1e300, 0.5, 1e300, 0.5}},
      // Enters at the left edge (x = 2) at y = 0.25 and ends inside at x = 4.
      {"", {0, 4}, {0.25, 0.25}},
      // A span no double holds in pixels: skipped, not drawn as garbage.
      {"", {-1e308, 1e308}, {0.5, 0.5}}};
  const internal::LinePlot plot = internal::RenderLinePlot("clip.png", series, options);
  const Decoded png{plot.picture.width, plot.picture.height, plot.picture.rgb};
  const internal::Rect& area = plot.area;
  const Rgb first = internal::SeriesColour(0), second = internal::SeriesColour(1);
  int drawn = 0;
  for (int y = 0; y < png.height; ++y) {
    for (int x = 0; x < png.width; ++x) {
      const Rgb c = png.At(x, y);
      if (c != first && c != second && c != internal::SeriesColour(2)) continue;
      ++drawn;
      CHECK_MESSAGE(Inside(area, x, y), "series colour ", Str(c), " at (", x, ", ", y, ")");
    }
  }
  CHECK(drawn > 0);
  for (int row = 0; row < area.height; ++row) {
    if (row == 75) continue;  // where the second series crosses
    CHECK_MESSAGE(png.At(area.x + 100, area.y + row) == first, "x = 3, row ", row);
    CHECK_MESSAGE(png.At(area.x + 500, area.y + row) == first, "x = 7, row ", row);
  }
  for (int col = 0; col < area.width; ++col) {
    const bool drawn_here = col <= 200;
    CHECK_MESSAGE((png.At(area.x + col, area.y + 75) == second) == drawn_here, "column ", col);
  }
}

// The message of the InvalidArgument WriteLinePlot throws ("no error" if none).
std::string LinePlotError(const std::vector<LineSeries>& series, const LinePlotOptions& options,
                          const std::string& path = "x.png") {
  try {
    WriteLinePlot(OutputTarget{path, true}, series, options);
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "no error";
}

// Default options with one change.
template <typename Change>
LinePlotOptions With(Change change) {
  LinePlotOptions options;
  change(options);
  return options;
}

TEST_CASE("PNG line plot bad input: no series, mismatched or undrawable series, bad options") {
  const std::vector<double> x = {0, 1, 2};
  const std::vector<double> y = {1, 2, 3};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK(LinePlotError({}, {}) == "x.png: no series to plot");
  CHECK(LinePlotError({{"a", x, y}, {"b", x, {1, 2}}}, {}) ==
        "x.png: series 1 (\"b\") has 3 x values but 2 y values");
  CHECK(LinePlotError({{"", {}, {}}}, {}) == "x.png: series 0 has no points");
  CHECK(LinePlotError({{"a", x, y}, {"floor", x, {nan, nan, nan}}}, {}) ==
        "x.png: series 1 (\"floor\") has no finite point");
  const LinePlotOptions log_y = With([](LinePlotOptions& o) { o.log_y = true; });
  CHECK(LinePlotError({{"a", x, {0.0, -1.0, nan}}}, log_y) ==
        "x.png: series 0 (\"a\") has no finite point with y > 0 (log y axis)");
  CHECK(LinePlotError({{"a", x, y}}, With([](LinePlotOptions& o) {
                        o.log_y = true;
                        o.y_min = 0.0;
                      })) == "LinePlotOptions.y_min = 0: must be > 0 with log_y");
  CHECK(LinePlotError({{"a", x, y}}, With([](LinePlotOptions& o) { o.plot_width = 10; })) ==
        "LinePlotOptions.plot_width = 10: must be in [64, 8192]");
  CHECK(LinePlotError({{"a", x, y}}, With([nan](LinePlotOptions& o) { o.y_max = nan; })) ==
        "LinePlotOptions.y_max = nan: must be finite");
  // x_min above every x: the range would be 5..2.
  CHECK(LinePlotError({{"a", x, y}}, With([](LinePlotOptions& o) { o.x_min = 5.0; })) ==
        "LinePlotOptions: x range min = 5, max = 2: min must be below max (set both x_min and "
        "x_max)");
  CHECK(LinePlotError({{"a", {-1e308, 1e308}, {1, 2}}, {"b", x, y}}, {}) ==
        "LinePlotOptions: x data from -1e+308 to 1e+308 is too wide to draw; set x_min and x_max");
  CHECK_FALSE(fs::exists("x.png"));
  // A range too narrow for its magnitude still ends (k + 1 == k at 1e17).
  const internal::LinePlot narrow =
      internal::RenderLinePlot("x.png", {{"", {1e17, 1e17 + 64}, {1, 2}}}, {});
  CHECK(narrow.x_ticks.size() <= 10);
  // The same series and default options do make a plot: the checks above can fail.
  CHECK(LinePlotError({{"a", x, y}}, {}, Scratch("valid.png")) == "no error");
  fs::remove_all(fs::path(Scratch("valid.png")).parent_path());

  const std::string unwritable = "/nonexistent-nlcs-dir/sub/plot.png";
  try {
    WriteLinePlot(OutputTarget{unwritable, true}, {{"a", x, y}}, {});
    FAIL("no IoError");
  } catch (const IoError& e) {
    CHECK(std::string(e.what()).find(unwritable) != std::string::npos);
  }
}
