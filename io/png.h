// Pictures for people: 8-bit RGB PNGs of 2-D arrays with a title, a colour
// bar, tick labels and units, as `nlcs retrieve` writes them next to its
// HDF5 output. Line plots are SVG (io/svg_plot.h). png.cc is the only file
// that includes <png.h>.
//
// Orientation: row 0 of an array (y = min) is drawn at the BOTTOM and column
// 0 (x = min) at the left, as in a plot with y up. Text uses a built-in 5x7
// bitmap font (printable ASCII plus µ and °; anything else draws as '?').
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/files.h"
#include "optics/grid.h"

namespace nlcs {

enum class Colormap {
  kViridis,   // perceptually uniform, dark blue -> yellow (matplotlib's viridis)
  kGrey,      // black -> white
  kTwilight,  // cyclic, light -> blue -> dark -> red -> light: for wrapped phase
  kRedBlue,   // diverging, blue (low) -> white -> red (high): for residuals
};

struct PictureOptions {
  std::string title;  // drawn above the image
  std::string units;  // drawn above the colour bar, e.g. "rad", "waves", "e-"
  Colormap colormap = Colormap::kViridis;
  // Colour range; values outside it take the end colours. By default the
  // range of the finite, unmasked samples (made symmetric about 0 for
  // kRedBlue). Both must be finite and min < max.
  std::optional<double> min, max;
  // Samples with mask <= 0.5 (or NaN) are drawn in a neutral background
  // colour, as are NaN and infinite samples. Must have the image's shape.
  const RealArray<double>* mask = nullptr;
  // Sample pitch (m). When > 0 each image gets spatial axes in mm from its
  // centre: ticks and labels below every image and left of the first, and
  // "mm" under them. 0: no axes.
  double pitch = 0.0;
  // Colour-bar ticks at these values, labelled so (the same length, each
  // inside the colour range), instead of 5 evenly spaced "%.3g" labels:
  // e.g. -pi, 0, pi for a wrapped phase.
  std::vector<double> bar_ticks;
  std::vector<std::string> bar_tick_labels;
  // Integer pixel zoom (>= 0). 0 = choose so the image is about 512 px wide;
  // in a row of n images, about max(256, min(512, 1024 / n)) px each. Never
  // below 1: wider images are drawn 1:1.
  int scale = 0;
};

// Writes a PNG (8-bit RGB) of `image` (row 0 at the BOTTOM) with a vertical
// colour bar on the right carrying 5 evenly spaced tick labels (printf
// "%.3g") and the units, and the title on top. The file is written to
// "<path>.tmp.<pid>" and renamed (core/files.h AtomicFile), so readers never
// see half a picture.
// Throws InvalidArgument for an empty image, a mask of another shape or bad
// options, and IoError naming the path if it cannot be written.
void WritePicture(const OutputTarget& target, const RealArray<double>& image,
                  const PictureOptions& options);

// Several images side by side in one PNG (e.g. the four measured planes),
// top-aligned, each with its own title above it (`titles` is empty or has
// one entry per image) and options.title above them all. They share one
// colour range (default: over all images) and one colour bar; the mask, if
// any, applies to each image and must match each one's shape. Same errors as
// WritePicture, plus InvalidArgument if `images` is empty.
void WritePictureRow(const OutputTarget& target, const std::vector<RealArray<double>>& images,
                     const std::vector<std::string>& titles, const PictureOptions& options);

// Exposed for tests: the colours and geometry WritePicture* produce.
namespace internal {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// The colour for t in [0, 1] (clamped; NaN gives the mask colour).
Rgb ColormapColour(Colormap colormap, double t);
// The neutral colour of masked and non-finite samples: a colour the map never takes.
Rgb MaskColour(Colormap colormap);

// Pixel rectangle; (x, y) is the top-left corner, y grows downwards.
struct Rect {
  int x = 0, y = 0, width = 0, height = 0;
};

// A rendered picture before PNG encoding.
struct Picture {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;         // row-major, top row first, 3 bytes a pixel
  std::vector<Rect> panels;              // one per image, left to right
  Rect bar;                              // the colour bar's coloured area
  double min = 0, max = 1;               // the colour range used
  std::vector<std::string> tick_labels;  // bottom to top
  // With PictureOptions::pitch: the spatial ticks (mm) of the first image,
  // left to right and bottom to top, and their pixel columns / rows.
  std::vector<double> x_ticks, y_ticks;
  std::vector<int> x_tick_pixels, y_tick_pixels;

  Rgb At(int x, int y) const;
};

// Renders what WritePictureRow would write; `path` only names errors.
Picture RenderPicture(const std::string& path, const std::vector<const RealArray<double>*>& images,
                      const std::vector<std::string>& titles, const PictureOptions& options);

}  // namespace internal
}  // namespace nlcs
