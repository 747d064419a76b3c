#include "io/png.h"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string_view>

#include "core/error.h"
#include "io/ticks.h"

namespace nlcs {
namespace internal {
namespace {

// ---------------------------------------------------------------------------
// Colormaps: anchors (position in [0, 1], sRGB in [0, 1]) joined linearly.

struct Anchor {
  double t, r, g, b;
};

// matplotlib's viridis (van der Walt & Smith), every 16th of its 256 entries.
constexpr Anchor kViridis[] = {
    {0 / 255.0, 0.267004, 0.004874, 0.329415},   {16 / 255.0, 0.282327, 0.094955, 0.417331},
    {32 / 255.0, 0.278826, 0.175490, 0.483397},  {48 / 255.0, 0.258965, 0.251537, 0.524736},
    {64 / 255.0, 0.229739, 0.322361, 0.545706},  {80 / 255.0, 0.199430, 0.387607, 0.554642},
    {96 / 255.0, 0.172719, 0.448791, 0.557885},  {112 / 255.0, 0.149039, 0.508051, 0.557250},
    {128 / 255.0, 0.127568, 0.566949, 0.550556}, {144 / 255.0, 0.120638, 0.625828, 0.533488},
    {160 / 255.0, 0.157851, 0.683765, 0.501686}, {176 / 255.0, 0.246070, 0.738910, 0.452024},
    {192 / 255.0, 0.369214, 0.788888, 0.382914}, {208 / 255.0, 0.515992, 0.831158, 0.294279},
    {224 / 255.0, 0.678489, 0.863742, 0.189503}, {240 / 255.0, 0.845561, 0.887322, 0.099702},
    {255 / 255.0, 0.993248, 0.906157, 0.143936},
};

// matplotlib's twilight (Bastian Bechtold), every 32nd of its 510 entries
// plus its darkest (middle) and last; both ends are the same light grey.
constexpr Anchor kTwilight[] = {
    {0 / 509.0, 0.885750, 0.850009, 0.887974},   {32 / 509.0, 0.761869, 0.807119, 0.830266},
    {64 / 509.0, 0.577812, 0.706131, 0.778253},  {96 / 509.0, 0.444932, 0.588506, 0.755131},
    {128 / 509.0, 0.383122, 0.457063, 0.729846}, {160 / 509.0, 0.369660, 0.311661, 0.674573},
    {192 / 509.0, 0.349245, 0.161615, 0.556348}, {224 / 509.0, 0.266732, 0.074344, 0.354203},
    {255 / 509.0, 0.184880, 0.079426, 0.213077}, {287 / 509.0, 0.296000, 0.075745, 0.259672},
    {319 / 509.0, 0.458873, 0.118146, 0.310436}, {351 / 509.0, 0.600362, 0.210890, 0.312449},
    {383 / 509.0, 0.700630, 0.342730, 0.323054}, {415 / 509.0, 0.764029, 0.492008, 0.390083},
    {447 / 509.0, 0.801441, 0.645667, 0.543330}, {479 / 509.0, 0.850727, 0.783665, 0.753097},
    {509 / 509.0, 0.885712, 0.850022, 0.885725},
};

// ColorBrewer RdBu (11 classes), reversed so that negative is blue.
constexpr Anchor kRedBlue[] = {
    {0.0, 5 / 255.0, 48 / 255.0, 97 / 255.0},     {0.1, 33 / 255.0, 102 / 255.0, 172 / 255.0},
    {0.2, 67 / 255.0, 147 / 255.0, 195 / 255.0},  {0.3, 146 / 255.0, 197 / 255.0, 222 / 255.0},
    {0.4, 209 / 255.0, 229 / 255.0, 240 / 255.0}, {0.5, 247 / 255.0, 247 / 255.0, 247 / 255.0},
    {0.6, 253 / 255.0, 219 / 255.0, 199 / 255.0}, {0.7, 244 / 255.0, 165 / 255.0, 130 / 255.0},
    {0.8, 214 / 255.0, 96 / 255.0, 77 / 255.0},   {0.9, 178 / 255.0, 24 / 255.0, 43 / 255.0},
    {1.0, 103 / 255.0, 0 / 255.0, 31 / 255.0},
};

constexpr Anchor kGreyMap[] = {{0.0, 0.0, 0.0, 0.0}, {1.0, 1.0, 1.0, 1.0}};

template <std::size_t N>
Rgb Interpolate(const Anchor (&anchors)[N], double t) {
  std::size_t k = 1;
  while (k < N - 1 && anchors[k].t < t) ++k;
  const Anchor& a = anchors[k - 1];
  const Anchor& b = anchors[k];
  const double f = std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0);
  const auto channel = [f](double u, double v) {
    return static_cast<std::uint8_t>(std::lround(255.0 * (u + (v - u) * f)));
  };
  return {channel(a.r, b.r), channel(a.g, b.g), channel(a.b, b.b)};
}

// ---------------------------------------------------------------------------
// A 5x7 bitmap font with two descender rows; bit 4 of a row is its leftmost pixel.

constexpr int kGlyphWidth = 5;
constexpr int kGlyphRows = 9;  // rows 0-6 cap height, 7-8 descenders
constexpr int kCapHeight = 7;
constexpr int kAdvance = 6;      // one blank column between glyphs
constexpr int kLineHeight = 10;  // one blank row between lines

struct Glyph {
  char32_t code;
  std::uint8_t rows[kGlyphRows];
};

// Printable ASCII in order, then µ and °.
constexpr Glyph kGlyphs[] = {
    {U' ', {}},
    {U'!', {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100}},
    {U'"', {0b01010, 0b01010, 0b01010}},
    {U'#', {0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010}},
    {U'$', {0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100}},
    {U'%', {0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011}},
    {U'&', {0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101}},
    {U'\'', {0b00100, 0b00100, 0b01000}},
    {U'(', {0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010}},
    {U')', {0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000}},
    {U'*', {0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000}},
    {U'+', {0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000}},
    {U',', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000}},
    {U'-', {0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000}},
    {U'.', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100}},
    {U'/', {0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000}},
    {U'0', {0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110}},
    {U'1', {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {U'2', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111}},
    {U'3', {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110}},
    {U'4', {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010}},
    {U'5', {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110}},
    {U'6', {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110}},
    {U'7', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000}},
    {U'8', {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110}},
    {U'9', {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100}},
    {U':', {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000}},
    {U';', {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000}},
    {U'<', {0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010}},
    {U'=', {0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000}},
    {U'>', {0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000}},
    {U'?', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100}},
    {U'@', {0b01110, 0b10001, 0b00001, 0b01101, 0b10101, 0b10101, 0b01110}},
    {U'A', {0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001}},
    {U'B', {0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110}},
    {U'C', {0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110}},
    {U'D', {0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100}},
    {U'E', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111}},
    {U'F', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000}},
    {U'G', {0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111}},
    {U'H', {0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001}},
    {U'I', {0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {U'J', {0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100}},
    {U'K', {0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001}},
    {U'L', {0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111}},
    {U'M', {0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001}},
    {U'N', {0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001}},
    {U'O', {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {U'P', {0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000}},
    {U'Q', {0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101}},
    {U'R', {0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001}},
    {U'S', {0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110}},
    {U'T', {0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100}},
    {U'U', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {U'V', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100}},
    {U'W', {0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010}},
    {U'X', {0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001}},
    {U'Y', {0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100}},
    {U'Z', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111}},
    {U'[', {0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110}},
    {U'\\', {0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000}},
    {U']', {0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110}},
    {U'^', {0b00100, 0b01010, 0b10001}},
    {U'_', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111}},
    {U'`', {0b01000, 0b00100, 0b00010}},
    {U'a', {0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111}},
    {U'b', {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110}},
    {U'c', {0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110}},
    {U'd', {0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111}},
    {U'e', {0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110}},
    {U'f', {0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000}},
    {U'g', {0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10011, 0b01101, 0b00001, 0b01110}},
    {U'h', {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001}},
    {U'i', {0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {U'j', {0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100}},
    {U'k', {0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010}},
    {U'l', {0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {U'm', {0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10101, 0b10101}},
    {U'n', {0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001}},
    {U'o', {0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110}},
    {U'p', {0b00000, 0b00000, 0b11110, 0b10001, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000}},
    {U'q', {0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001}},
    {U'r', {0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000}},
    {U's', {0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110}},
    {U't', {0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110}},
    {U'u', {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101}},
    {U'v', {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100}},
    {U'w', {0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010}},
    {U'x', {0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001}},
    {U'y', {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110}},
    {U'z', {0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111}},
    {U'{', {0b00010, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00010}},
    {U'|', {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100}},
    {U'}', {0b01000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b01000}},
    {U'~', {0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000}},
    {U'\u00b5', {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b11101, 0b10000, 0b10000}},
    {U'\u00b0', {0b01100, 0b10010, 0b10010, 0b01100}},
};

constexpr bool GlyphsInOrder() {
  for (int i = 0; i < 95; ++i) {
    if (kGlyphs[i].code != static_cast<char32_t>(U' ' + i)) return false;
  }
  return true;
}
static_assert(std::size(kGlyphs) == 97 && GlyphsInOrder(), "kGlyphs: ASCII 32-126, then µ, °");

const Glyph& GlyphFor(char32_t c) {
  if (c >= U' ' && c <= U'~') return kGlyphs[c - U' '];
  if (c == U'\u00b5' || c == U'\u03bc') return kGlyphs[95];  // micro sign or Greek mu
  if (c == U'\u00b0') return kGlyphs[96];
  return kGlyphs[U'?' - U' '];
}

// Code points of UTF-8 text; a malformed byte counts as one unknown character.
std::u32string DecodeUtf8(std::string_view text) {
  std::u32string out;
  for (std::size_t i = 0; i < text.size();) {
    const auto byte = static_cast<unsigned char>(text[i]);
    const int length = byte < 0x80           ? 1
                       : (byte >> 5) == 0x6  ? 2
                       : (byte >> 4) == 0xE  ? 3
                       : (byte >> 3) == 0x1E ? 4
                                             : 0;
    char32_t code = length == 1   ? byte
                    : length == 2 ? (byte & 0x1F)
                    : length == 3 ? (byte & 0x0F)
                                  : (byte & 0x07);
    bool valid = length > 0 && i + length <= text.size();
    for (int k = 1; valid && k < length; ++k) {
      const auto next = static_cast<unsigned char>(text[i + k]);
      valid = (next >> 6) == 0x2;
      code = (code << 6) | (next & 0x3F);
    }
    out.push_back(valid ? code : U'\ufffd');
    i += valid ? length : 1;
  }
  return out;
}

int TextWidth(std::string_view text, int scale) {
  const auto n = static_cast<int>(DecodeUtf8(text).size());
  return n == 0 ? 0 : (n * kAdvance - (kAdvance - kGlyphWidth)) * scale;
}

// ---------------------------------------------------------------------------
// Drawing.

constexpr Rgb kPaper = {255, 255, 255};
constexpr Rgb kInk = {20, 20, 20};
constexpr Rgb kFrame = {90, 90, 90};

class Canvas {
 public:
  explicit Canvas(Picture& picture) : p_(picture) {
    p_.rgb.assign(static_cast<std::size_t>(p_.width) * p_.height * 3, 255);
  }

  void Set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= p_.width || y >= p_.height) return;
    std::uint8_t* px = &p_.rgb[(static_cast<std::size_t>(y) * p_.width + x) * 3];
    px[0] = c.r;
    px[1] = c.g;
    px[2] = c.b;
  }

  void Fill(int x, int y, int width, int height, Rgb c) {
    for (int yy = y; yy < y + height; ++yy) {
      for (int xx = x; xx < x + width; ++xx) Set(xx, yy, c);
    }
  }

  // A one-pixel outline just outside `r`, so the coloured area stays intact.
  void Outline(const Rect& r, Rgb c) {
    Fill(r.x - 1, r.y - 1, r.width + 2, 1, c);
    Fill(r.x - 1, r.y + r.height, r.width + 2, 1, c);
    Fill(r.x - 1, r.y, 1, r.height, c);
    Fill(r.x + r.width, r.y, 1, r.height, c);
  }

  // Draws `text` with its cap-height box's top-left corner at (x, y).
  void Text(int x, int y, std::string_view text, int scale, Rgb c) {
    for (const char32_t code : DecodeUtf8(text)) {
      const Glyph& glyph = GlyphFor(code);
      for (int row = 0; row < kGlyphRows; ++row) {
        for (int col = 0; col < kGlyphWidth; ++col) {
          if ((glyph.rows[row] >> (kGlyphWidth - 1 - col)) & 1) {
            Fill(x + col * scale, y + row * scale, scale, scale, c);
          }
        }
      }
      x += kAdvance * scale;
    }
  }

 private:
  Picture& p_;
};

bool Shown(const RealArray<double>* mask, Eigen::Index i, Eigen::Index j) {
  return mask == nullptr || (*mask)(i, j) > 0.5;  // NaN in the mask hides the sample
}

std::string Shape(const RealArray<double>& a) { return Concat(a.cols(), "x", a.rows()); }

void RequireFiniteOption(const std::optional<double>& value, const char* name) {
  if (value && !std::isfinite(*value)) {
    throw InvalidArgument(Concat("PictureOptions.", name, " = ", *value, ": must be finite"));
  }
}

// The colour range: options.min/max where given, else the finite, shown data range.
void ChooseRange(const std::vector<const RealArray<double>*>& images, const PictureOptions& options,
                 double* lo, double* hi) {
  RequireFiniteOption(options.min, "min");
  RequireFiniteOption(options.max, "max");
  double data_lo = std::numeric_limits<double>::infinity();
  double data_hi = -data_lo;
  for (const RealArray<double>* image : images) {
    for (Eigen::Index i = 0; i < image->rows(); ++i) {
      for (Eigen::Index j = 0; j < image->cols(); ++j) {
        const double v = (*image)(i, j);
        if (!std::isfinite(v) || !Shown(options.mask, i, j)) continue;
        data_lo = std::min(data_lo, v);
        data_hi = std::max(data_hi, v);
      }
    }
  }
  if (data_lo > data_hi) {  // nothing finite to show
    data_lo = 0.0;
    data_hi = 0.0;
  }
  if (options.colormap == Colormap::kRedBlue) {
    data_hi = std::max(std::abs(data_lo), std::abs(data_hi));
    data_lo = -data_hi;
  }
  if (data_lo == data_hi) {  // a flat image still needs a range to draw a bar
    const double half = data_lo == 0.0 ? 1.0 : 0.5 * std::abs(data_lo);
    data_lo -= half;
    data_hi += half;
  }
  *lo = options.min.value_or(data_lo);
  *hi = options.max.value_or(data_hi);
  if (!(*lo < *hi)) {
    throw InvalidArgument(Concat("PictureOptions: colour range min = ", *lo, ", max = ", *hi,
                                 ": min must be below max",
                                 options.min && options.max ? "" : " (set both min and max)"));
  }
}

}  // namespace

Rgb ColormapColour(Colormap colormap, double t) {
  if (std::isnan(t)) return MaskColour(colormap);
  t = std::clamp(t, 0.0, 1.0);
  switch (colormap) {
    case Colormap::kViridis:
      return Interpolate(kViridis, t);
    case Colormap::kGrey:
      return Interpolate(kGreyMap, t);
    case Colormap::kTwilight:
      return Interpolate(kTwilight, t);
    case Colormap::kRedBlue:
      return Interpolate(kRedBlue, t);
  }
  NLCS_CHECK(false, "unknown colormap ", static_cast<int>(colormap));
  return {};
}

Rgb MaskColour(Colormap colormap) {
  // Mid grey is in no map but kGrey; there a muted khaki stands apart from every grey.
  return colormap == Colormap::kGrey ? Rgb{176, 160, 120} : Rgb{128, 128, 128};
}

Rgb Picture::At(int x, int y) const {
  NLCS_CHECK(x >= 0 && y >= 0 && x < width && y < height, "pixel (", x, ", ", y, ") outside ",
             width, "x", height);
  const std::uint8_t* px = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
  return {px[0], px[1], px[2]};
}

Picture RenderPicture(const std::string& path, const std::vector<const RealArray<double>*>& images,
                      const std::vector<std::string>& titles, const PictureOptions& options) {
  if (images.empty()) throw InvalidArgument(Concat(path, ": no images to draw"));
  if (!titles.empty() && titles.size() != images.size()) {
    throw InvalidArgument(Concat(path, ": ", titles.size(), " titles for ", images.size(),
                                 " images; give one title per image or none"));
  }
  if (options.scale < 0) {
    throw InvalidArgument(Concat("PictureOptions.scale = ", options.scale, ": must be >= 0"));
  }
  Eigen::Index max_cols = 0;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const RealArray<double>& image = *images[k];
    if (image.size() == 0) {
      throw InvalidArgument(Concat(path, ": image ", k, " is empty (", Shape(image), ")"));
    }
    if (options.mask != nullptr &&
        (options.mask->rows() != image.rows() || options.mask->cols() != image.cols())) {
      throw InvalidArgument(Concat(path, ": PictureOptions.mask is ", Shape(*options.mask),
                                   " but image ", k, " is ", Shape(image)));
    }
    max_cols = std::max(max_cols, image.cols());
  }

  if (!(options.pitch >= 0.0) || !std::isfinite(options.pitch)) {
    throw InvalidArgument(
        Concat("PictureOptions.pitch = ", options.pitch, ": must be finite and >= 0"));
  }
  Picture picture;
  ChooseRange(images, options, &picture.min, &picture.max);
  const double span = picture.max - picture.min;
  // Colour-bar ticks: the values given, else 5 evenly spaced.
  std::vector<double> bar_ticks = options.bar_ticks;
  if (bar_ticks.empty()) {
    for (int k = 0; k <= 4; ++k) bar_ticks.push_back(picture.min + span * k / 4.0);
    for (const double v : bar_ticks) picture.tick_labels.push_back(TickLabel(v, span));
  } else {
    if (options.bar_tick_labels.size() != bar_ticks.size()) {
      throw InvalidArgument(Concat("PictureOptions: ", bar_ticks.size(), " bar_ticks but ",
                                   options.bar_tick_labels.size(), " bar_tick_labels"));
    }
    for (const double v : bar_ticks) {
      if (!(v >= picture.min && v <= picture.max)) {
        throw InvalidArgument(Concat("PictureOptions.bar_ticks: ", v,
                                     " is outside the colour range [", picture.min, ", ",
                                     picture.max, "]"));
      }
    }
    picture.tick_labels = options.bar_tick_labels;
  }

  // Geometry. Sizes are in pixels; text scales with the images so it stays readable.
  // About 512 px an image, less in a row so that four planes fit a screen (~1024 px together).
  const double target_width = std::clamp(1024.0 / images.size(), 256.0, 512.0);
  const long long zoom =
      options.scale > 0 ? options.scale : std::max(1L, std::lround(target_width / max_cols));
  long long max_height = 0;
  for (const RealArray<double>* image : images) {
    max_height = std::max(max_height, image->rows() * zoom);
  }
  constexpr long long kMaxSide = 1 << 15;  // keeps every pixel index in an int
  if (max_cols * zoom > kMaxSide || max_height > kMaxSide) {
    throw InvalidArgument(Concat(path, ": a ", max_cols * zoom, "x", max_height,
                                 " px image is too large; lower PictureOptions.scale"));
  }
  const int text = max_height < 240 ? 1 : max_height < 720 ? 2 : 3;
  const int title_text = text + 1;
  const int margin = 8 * text;
  const int gap = 8 * text;  // between panels
  const bool has_panel_titles =
      std::any_of(titles.begin(), titles.end(), [](const std::string& t) { return !t.empty(); });

  int y = margin;
  const int title_y = y;
  if (!options.title.empty()) y += kLineHeight * title_text + margin / 2;
  // One line for panel titles and the units, far enough above the images that the
  // top tick label (centred on the bar's top edge) stays clear of the units.
  const int header_y = y;
  y += kLineHeight * text + 6 * text;
  const int image_y = y;

  // Spatial axes: tick labels in mm left of the first image and below each.
  const bool axes = options.pitch > 0.0;
  const double pitch_mm = options.pitch * 1e3;
  const int axis_tick = 3 * text;
  // Sample j sits at (j - n/2) x pitch (integer n/2, as optics/grid.h places them).
  const auto ticks_over = [&](Eigen::Index samples) {
    const Eigen::Index centre = samples / 2;
    return LinearTicks(-static_cast<double>(centre) * pitch_mm,
                       static_cast<double>(samples - 1 - centre) * pitch_mm);
  };
  int y_label_width = 0;
  if (axes) {
    for (const double v : ticks_over(images[0]->rows()))
      y_label_width = std::max(y_label_width, TextWidth(TickLabel(v, 1.0), text));
  }
  int x = margin + (axes ? y_label_width + axis_tick + 2 * text : 0);
  std::vector<int> title_x;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const int width = static_cast<int>(images[k]->cols() * zoom);
    const int title_width = has_panel_titles ? TextWidth(titles[k], text) : 0;
    const int slot = std::max(width, title_width);
    picture.panels.push_back(
        {x + (slot - width) / 2, image_y, width, static_cast<int>(images[k]->rows() * zoom)});
    title_x.push_back(x + (slot - title_width) / 2);
    x += slot + gap;
  }
  // The colour bar sits a little further from the last panel than panels from each other.
  x += 2 * text;
  picture.bar = {x, image_y, 12 * text, static_cast<int>(max_height)};
  const int tick_length = 3 * text;
  const int label_x = picture.bar.x + picture.bar.width + tick_length + 2 * text;
  int label_width = 0;
  for (const std::string& label : picture.tick_labels) {
    label_width = std::max(label_width, TextWidth(label, text));
  }
  const int right = std::max(label_x + label_width, picture.bar.x + TextWidth(options.units, text));
  picture.width = std::max(right + margin, TextWidth(options.title, title_text) + 2 * margin);
  // Below the images: the x tick labels and "mm".
  const int x_labels_y = image_y + static_cast<int>(max_height) + axis_tick + 2 * text;
  const int mm_y = x_labels_y + kLineHeight * text;
  picture.height =
      (axes ? mm_y + kLineHeight * text : image_y + static_cast<int>(max_height)) + margin;

  // Drawing.
  Canvas canvas(picture);
  canvas.Text((picture.width - TextWidth(options.title, title_text)) / 2, title_y, options.title,
              title_text, kInk);
  const Rgb hidden = MaskColour(options.colormap);
  for (std::size_t k = 0; k < images.size(); ++k) {
    const RealArray<double>& image = *images[k];
    const Rect& panel = picture.panels[k];
    if (has_panel_titles) canvas.Text(title_x[k], header_y, titles[k], text, kInk);
    for (Eigen::Index i = 0; i < image.rows(); ++i) {
      // Row 0 at the bottom, as in a plot with y up.
      const int top = panel.y + static_cast<int>((image.rows() - 1 - i) * zoom);
      for (Eigen::Index j = 0; j < image.cols(); ++j) {
        const double v = image(i, j);
        const Rgb c = std::isfinite(v) && Shown(options.mask, i, j)
                          ? ColormapColour(options.colormap, (v - picture.min) / span)
                          : hidden;
        canvas.Fill(panel.x + static_cast<int>(j * zoom), top, static_cast<int>(zoom),
                    static_cast<int>(zoom), c);
      }
    }
    canvas.Outline(panel, kFrame);
    if (!axes) continue;
    // Sample j spans [j, j + 1) x zoom from the panel's left edge, its
    // centre at coordinate (j - cols / 2) x pitch.
    const double cols = static_cast<double>(image.cols() / 2),
                 rows = static_cast<double>(image.rows() / 2);
    const auto at = [&](double v, double centre) {
      return static_cast<int>(
          std::floor((v / pitch_mm + centre + 0.5) * static_cast<double>(zoom)));
    };
    for (const double v : ticks_over(image.cols())) {
      const int px = panel.x + std::clamp(at(v, cols), 0, panel.width - 1);
      canvas.Fill(px, panel.y + panel.height, 1, axis_tick, kFrame);
      const std::string label = TickLabel(v, 1.0);
      canvas.Text(px - TextWidth(label, text) / 2, x_labels_y, label, text, kInk);
      if (k == 0) {
        picture.x_ticks.push_back(v);
        picture.x_tick_pixels.push_back(px);
      }
    }
    canvas.Text(panel.x + (panel.width - TextWidth("mm", text)) / 2, mm_y, "mm", text, kInk);
    if (k != 0) continue;
    for (const double v : ticks_over(image.rows())) {
      // Row 0 at the bottom.
      const int py = panel.y + panel.height - 1 - std::clamp(at(v, rows), 0, panel.height - 1);
      canvas.Fill(panel.x - axis_tick, py, axis_tick, 1, kFrame);
      const std::string label = TickLabel(v, 1.0);
      canvas.Text(panel.x - axis_tick - text - TextWidth(label, text), py - kCapHeight * text / 2,
                  label, text, kInk);
      picture.y_ticks.push_back(v);
      picture.y_tick_pixels.push_back(py);
    }
  }

  const Rect& bar = picture.bar;
  for (int row = 0; row < bar.height; ++row) {
    const double t = bar.height == 1 ? 1.0 : 1.0 - static_cast<double>(row) / (bar.height - 1);
    canvas.Fill(bar.x, bar.y + row, bar.width, 1, ColormapColour(options.colormap, t));
  }
  canvas.Outline(bar, kFrame);
  canvas.Text(bar.x, header_y, options.units, text, kInk);
  const int tick_thickness = text <= 2 ? 1 : 2;
  for (size_t k = 0; k < bar_ticks.size(); ++k) {
    const double t = (bar_ticks[k] - picture.min) / span;
    const int tick_y = bar.y + static_cast<int>(std::lround((bar.height - 1) * (1.0 - t)));
    canvas.Fill(bar.x + bar.width + 1, tick_y - tick_thickness / 2, tick_length - 1, tick_thickness,
                kFrame);
    canvas.Text(label_x, tick_y - kCapHeight * text / 2, picture.tick_labels[k], text, kInk);
  }
  return picture;
}

}  // namespace internal

namespace {

void WritePng(const OutputTarget& target, const internal::Picture& picture) {
  const std::string& path = target.path;
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(picture.width);
  image.height = static_cast<png_uint_32>(picture.height);
  image.format = PNG_FORMAT_RGB;
  png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(image);
  std::string encoded(size, '\0');
  const int ok = png_image_write_to_memory(&image, encoded.data(), &size, /*convert_to_8_bit=*/0,
                                           picture.rgb.data(), /*row_stride=*/0,
                                           /*colormap=*/nullptr);
  if (ok == 0) {
    const std::string message = image.message;
    png_image_free(&image);
    throw IoError(Concat(path, ": cannot encode the PNG (libpng: ", message, ")"));
  }
  encoded.resize(size);
  WriteFileAtomically(target, encoded);
}

}  // namespace

void WritePicture(const OutputTarget& target, const RealArray<double>& image,
                  const PictureOptions& options) {
  WritePng(target, internal::RenderPicture(target.path, {&image}, {}, options));
}

void WritePictureRow(const OutputTarget& target, const std::vector<RealArray<double>>& images,
                     const std::vector<std::string>& titles, const PictureOptions& options) {
  std::vector<const RealArray<double>*> pointers;
  for (const RealArray<double>& image : images) pointers.push_back(&image);
  WritePng(target, internal::RenderPicture(target.path, pointers, titles, options));
}

}  // namespace nlcs
