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

  CHECK_THROWS_AS(WritePicture(OutputTarget{"x.png", true}, RealArray<double>(0, 5), {}),
                  InvalidArgument);
  const RealArray<double> wrong_mask = RealArray<double>::Ones(6, 4);
  PictureOptions options;
  options.mask = &wrong_mask;
  CHECK_THROWS_WITH_AS(WritePicture(OutputTarget{"x.png", true}, image, options),
                       "x.png: PictureOptions.mask is 4x6 but image 0 is 6x4", InvalidArgument);
  CHECK_THROWS_AS(WritePictureRow(OutputTarget{"x.png", true}, {}, {}, {}), InvalidArgument);
  CHECK_THROWS_AS(WritePictureRow(OutputTarget{"x.png", true}, {image, image}, {"one"}, {}),
                  InvalidArgument);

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
