// FITS images (io/fits.h): round trips in both pixel types, header keywords,
// and one clear IoError for each kind of bad file. Bad files are written
// byte by byte here (FITS is 2880-byte blocks of 80-character cards), so the
// test does not need cfitsio itself.
#include "io/fits.h"

#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/format.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

fs::path Scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("nlcs-fits-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

// A raw FITS file: `cards` (each padded to 80 characters, END added), then
// `data` (already big-endian), each padded to a 2880-byte block.
void WriteRaw(const fs::path& path, std::vector<std::string> cards, const std::string& data) {
  cards.push_back("END");
  std::string header;
  for (std::string c : cards) header += c.append(80 - c.size(), ' ');
  header.append((2880 - header.size() % 2880) % 2880, ' ');
  std::string body = data;
  body.append((2880 - body.size() % 2880) % 2880, '\0');
  std::ofstream(path, std::ios::binary) << header << body;
}

std::string Card(const std::string& key, const std::string& value) {
  std::string k = key;
  k.resize(8, ' ');
  std::string v = value;
  if (v.size() < 20) v.insert(0, 20 - v.size(), ' ');
  return k + "= " + v;
}

std::string BigEndianFloats(const std::vector<float>& values) {
  std::string out;
  for (float f : values) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    for (int b = 3; b >= 0; --b) out += static_cast<char>((u >> (8 * b)) & 0xff);
  }
  return out;
}

std::string ErrorOf(const fs::path& path) {
  try {
    ReadFitsImage(path.string());
  } catch (const IoError& e) {
    return e.what();
  }
  return "(no error)";
}

RealArray<double> Ramp(int ny, int nx) {
  RealArray<double> a(ny, nx);
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) a(i, j) = 100.0 * i + j;  // row i = FITS y = i + 1
  return a;
}

}  // namespace

TEST_CASE("FITS round trip: unsigned 16-bit via BZERO and 32-bit float, orientation and keywords") {
  const int ny = 5, nx = 7;  // not square, so a transposition would show
  RealArray<double> adu = Ramp(ny, nx);
  adu(4, 6) = 65535;  // the top of the unsigned range needs BZERO = 32768
  adu(0, 0) = 0;
  const fs::path u16 = Scratch("u16.fits");
  WriteFitsImage(OutputTarget{u16.string(), true}, adu, 16,
                 {{"EXPTIME", "0.001"}, {"GAIN", "2"}, {"CAMERA", "lab cam 'A'"}, {"FLIPPED", "F"},
                  {"HISTORY", "written by the test"}, {"BITPIX", "999"}});
  const FitsImage a = ReadFitsImage(u16.string());
  REQUIRE(a.data.rows() == ny);
  REQUIRE(a.data.cols() == nx);
  CHECK((a.data - adu).abs().maxCoeff() == 0.0);  // integers: exact
  auto value = [&](const FitsImage& image, const std::string& key) {
    for (const auto& [k, v] : image.keywords)
      if (k == key) return v;
    return std::string("(missing)");
  };
  CHECK(value(a, "BITPIX") == "16");      // the data's, not the keyword list's 999
  CHECK(value(a, "BZERO") == "32768");
  CHECK(std::stod(value(a, "EXPTIME")) == doctest::Approx(0.001));
  CHECK(value(a, "GAIN") == "2");
  CHECK(value(a, "CAMERA") == "lab cam 'A'");  // quotes inside a string survive
  CHECK(value(a, "FLIPPED") == "F");
  CHECK(value(a, "HISTORY") == "written by the test");

  // Float, with the keywords read back written again (structural ones skipped).
  RealArray<double> electrons = Ramp(ny, nx) * 0.37 - 12.5;
  const fs::path f32 = Scratch("f32.fits");
  WriteFitsImage(OutputTarget{f32.string(), true}, electrons, -32, a.keywords);
  const FitsImage b = ReadFitsImage(f32.string());
  // float32 keeps 24 bits: relative 6e-8 of values up to ~500.
  CHECK((b.data - electrons).abs().maxCoeff() < 1e-4);
  CHECK(value(b, "BITPIX") == "-32");
  CHECK(value(b, "CAMERA") == "lab cam 'A'");
  CHECK(value(b, "GAIN") == "2");
  // Row 0 is FITS y = 1 (the bottom row): pixel (x = 3, y = 2) is data(1, 2).
  CHECK(b.data(1, 2) == doctest::Approx(electrons(1, 2)).epsilon(1e-6));  // float32 rounding
  fs::remove_all(u16.parent_path());
}

TEST_CASE("FITS round trip: float64 cubes exactly, each plane by its number, long strings and exact reals") {
  const int ny = 3, nx = 4;
  std::vector<RealArray<double>> planes;
  for (int k = 0; k < 3; ++k) planes.push_back(Ramp(ny, nx) * (1.0 / 3.0) + 0.1 * k);
  const std::string cmd(150, 'c');
  const fs::path path = Scratch("cube64.fits");
  WriteFitsCube(OutputTarget{path.string(), true}, planes, -64,
                {{"CMDLINE", cmd}, {"ZEFF1", "0.33333333333333337"}, {"PITCH", "6.4e-05"}});
  for (int k = 0; k < 3; ++k) {
    const FitsImage a = ReadFitsImage(Concat(path.string(), "[*,*,", k + 1, "]"));
    CHECK((a.data == planes[k]).all());  // float64: bit for bit
    auto value = [&](const std::string& key) {
      for (const auto& [kk, v] : a.keywords)
        if (kk == key) return v;
      return std::string("(missing)");
    };
    CHECK(std::stod(value("ZEFF1")) == 0.33333333333333337);  // 17 digits where 15 do not read back
    CHECK(value("PITCH") == "6.4E-05");                        // and no more than needed
    CHECK(value("NAXIS3") == "3");
    CHECK(value("CMDLINE").substr(0, 10) == "cccccccccc");      // CONTINUE cards follow
  }
  // One plane is a 2-D image; planes of two shapes are refused.
  WriteFitsCube(OutputTarget{path.string(), true}, {planes[0]}, -64, {});
  CHECK((ReadFitsImage(path.string()).data == planes[0]).all());
  CHECK_THROWS_AS(WriteFitsCube(OutputTarget{path.string(), true}, {planes[0], Ramp(2, 2)}, -64, {}),
                  InvalidArgument);
  fs::remove_all(path.parent_path());
}

TEST_CASE("FITS: the first 2-D image after an empty primary HDU is read") {
  const fs::path path = Scratch("extension.fits");
  const std::string data = BigEndianFloats({1, 2, 3, 4, 5, 6});
  std::vector<std::string> primary = {Card("SIMPLE", "T"), Card("BITPIX", "8"), Card("NAXIS", "0"),
                                      Card("EXTEND", "T")};
  std::vector<std::string> image = {Card("XTENSION", "'IMAGE   '"), Card("BITPIX", "-32"),
                                    Card("NAXIS", "2"), Card("NAXIS1", "3"), Card("NAXIS2", "2"),
                                    Card("PCOUNT", "0"), Card("GCOUNT", "1")};
  WriteRaw(path, primary, "");
  const fs::path second = Scratch("second.fits");
  WriteRaw(second, image, data);
  {
    std::ofstream out(path, std::ios::binary | std::ios::app);
    std::ifstream in(second, std::ios::binary);
    out << in.rdbuf();
  }
  const FitsImage a = ReadFitsImage(path.string());
  REQUIRE(a.data.rows() == 2);
  REQUIRE(a.data.cols() == 3);
  CHECK(a.data(1, 0) == 4.0);
  fs::remove_all(path.parent_path());
}

TEST_CASE("FITS bad files: missing, not FITS, 3-D, empty, NaN pixels, each one message naming the file") {
  const fs::path missing = Scratch("missing.fits");
  std::string e = ErrorOf(missing);
  CHECK(e.find(missing.string() + ": ") == 0);
  CHECK(e.find("check that the file exists") != std::string::npos);

  const fs::path text = Scratch("text.fits");
  std::ofstream(text) << "this is not a FITS file\n";
  e = ErrorOf(text);
  CHECK(e.find(text.string() + ": ") == 0);
  CHECK(e.find("is a FITS image") != std::string::npos);

  const fs::path cube = Scratch("cube.fits");
  WriteRaw(cube, {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "3"), Card("NAXIS1", "2"),
                  Card("NAXIS2", "2"), Card("NAXIS3", "2")},
           BigEndianFloats({1, 2, 3, 4, 5, 6, 7, 8}));
  e = ErrorOf(cube);
  CHECK(e == cube.string() + ": HDU 0 is a cube of 2 planes of 2 x 2; pick one plane: " + cube.string() +
                 "[*,*,N] (N from 1)");
  const fs::path four = Scratch("four.fits");
  WriteRaw(four, {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "4"), Card("NAXIS1", "2"),
                  Card("NAXIS2", "2"), Card("NAXIS3", "1"), Card("NAXIS4", "2")},
           BigEndianFloats({1, 2, 3, 4, 5, 6, 7, 8}));
  e = ErrorOf(four);
  CHECK(e.find(four.string() + ": no HDU holds a 2-D image or a cube (HDU 0 is a 4-D image)") == 0);
  CHECK(e.find("save one detector frame as a 2-D image") != std::string::npos);

  const fs::path empty = Scratch("empty.fits");
  WriteRaw(empty, {Card("SIMPLE", "T"), Card("BITPIX", "8"), Card("NAXIS", "0")}, "");
  e = ErrorOf(empty);
  CHECK(e.find(empty.string() + ": no HDU holds a 2-D image or a cube;") == 0);

  const fs::path zero = Scratch("zero.fits");
  WriteRaw(zero, {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "2"), Card("NAXIS1", "0"),
                  Card("NAXIS2", "4")}, "");
  e = ErrorOf(zero);
  CHECK(e.find(zero.string() + ": ") == 0);
  CHECK(e.find("empty") != std::string::npos);

  const fs::path nan = Scratch("nan.fits");
  const float q = std::numeric_limits<float>::quiet_NaN();
  WriteRaw(nan, {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "2"), Card("NAXIS1", "2"),
                 Card("NAXIS2", "2")},
           BigEndianFloats({1, 2, q, 4}));
  e = ErrorOf(nan);
  CHECK(e.find(nan.string() + ": 1 pixel(s) are NaN, infinite or BLANK (first at x = 1, y = 2") == 0);
  fs::remove_all(missing.parent_path());
}

TEST_CASE("FITS writer refuses bad values and leaves no file behind") {
  const fs::path path = Scratch("refused.fits");
  RealArray<double> a = Ramp(3, 3);
  CHECK_THROWS_AS(WriteFitsImage(OutputTarget{path.string(), true}, a, 8, {}), InvalidArgument);
  a(0, 0) = -3;
  CHECK_THROWS_AS(WriteFitsImage(OutputTarget{path.string(), true}, a, 16, {}), InvalidArgument);  // below 0
  a(0, 0) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(WriteFitsImage(OutputTarget{path.string(), true}, a, -32, {}), InvalidArgument);
  CHECK_FALSE(fs::exists(path));
  const std::string nowhere = (path.parent_path() / "no-such-dir" / "x.fits").string();
  CHECK_THROWS_AS(WriteFitsImage(OutputTarget{nowhere, true}, Ramp(2, 2), -32, {}), IoError);
  CHECK_FALSE(fs::exists(path.parent_path() / "no-such-dir"));
  fs::remove_all(path.parent_path());
}

TEST_CASE("FITS headers are checked before any allocation: huge, truncated, the wrong shape") {
  // 1.2e6 x 1.2e6 float pixels would be an 11.5 TB array: refused from the header alone.
  const fs::path huge = Scratch("huge.fits");
  WriteRaw(huge,
           {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "2"),
            Card("NAXIS1", "1200000"), Card("NAXIS2", "1200000")},
           BigEndianFloats({1, 2, 3, 4}));
  std::string e = ErrorOf(huge);
  CHECK(e.find(huge.string() +
               ": the header declares a 1200000 x 1200000 image, beyond what nlcs reads") == 0);
  // 2000 x 2000 is a plausible frame, but the file holds one block of data.
  const fs::path cut = Scratch("cut.fits");
  WriteRaw(cut,
           {Card("SIMPLE", "T"), Card("BITPIX", "16"), Card("NAXIS", "2"), Card("NAXIS1", "2000"),
            Card("NAXIS2", "2000")},
           std::string(100, '\0'));
  e = ErrorOf(cut);
  CHECK(e.find(cut.string() +
               ": truncated or damaged (5760 bytes, the header's 2000 x 2000 image of BITPIX 16 "
               "needs 8002880)") == 0);
  const fs::path small = Scratch("small.fits");
  WriteRaw(small,
           {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "2"), Card("NAXIS1", "2"),
            Card("NAXIS2", "2")},
           BigEndianFloats({1, 2, 3, 4}));
  CHECK(ReadFitsImage(small.string(), 2, 2).data.size() == 4);
  try {
    ReadFitsImage(small.string(), 640, 160);
    FAIL("a 2 x 2 image was accepted for a 640 x 160 detector");
  } catch (const IoError& error) {
    CHECK(std::string(error.what())
              .find(small.string() + ": the image is 2 x 2 pixels, the detector 640 x 160") == 0);
  }
  fs::remove_all(huge.parent_path());
}

TEST_CASE("FITS: a FIFO is refused without blocking") {
  const fs::path fifo = Scratch("frame.fits");
  fs::remove(fifo);
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto start = std::chrono::steady_clock::now();
  CHECK(ErrorOf(fifo) == fifo.string() +
                             ": the FITS file is a FIFO (named pipe), not a regular file; give the "
                             "path of a file; check that the file exists and is a FITS image");
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  const fs::path image = Scratch("image.fits");
  WriteRaw(image,
           {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "2"), Card("NAXIS1", "2"),
            Card("NAXIS2", "2")},
           BigEndianFloats({1, 2, 3, 4}));
  // A section of a FIFO is refused the same way (the file is checked, not the name).
  CHECK(ErrorOf(fifo.string() + "[1:1,1:2]").find(": the FITS file is a FIFO") != std::string::npos);
  fs::remove_all(fifo.parent_path());
}

namespace {

// A primary HDU holding a 4 x 3 x 2 cube (value 100 * plane + 10 * y + x,
// 1-based) and an image extension SCI of 3 x 2 (value 1000 + 10 * y + x).
fs::path CubeAndExtension() {
  const fs::path path = Scratch("cube-ext.fits");
  std::vector<float> cube, ext;
  for (int k = 1; k <= 2; ++k)
    for (int y = 1; y <= 3; ++y)
      for (int x = 1; x <= 4; ++x) cube.push_back(static_cast<float>(100 * k + 10 * y + x));
  for (int y = 1; y <= 2; ++y)
    for (int x = 1; x <= 3; ++x) ext.push_back(static_cast<float>(1000 + 10 * y + x));
  WriteRaw(path, {Card("SIMPLE", "T"), Card("BITPIX", "-32"), Card("NAXIS", "3"), Card("NAXIS1", "4"),
                  Card("NAXIS2", "3"), Card("NAXIS3", "2"), Card("EXTEND", "T")},
           BigEndianFloats(cube));
  const fs::path second = Scratch("sci.fits");
  WriteRaw(second, {Card("XTENSION", "'IMAGE   '"), Card("BITPIX", "-32"), Card("NAXIS", "2"), Card("NAXIS1", "3"),
                    Card("NAXIS2", "2"), Card("PCOUNT", "0"), Card("GCOUNT", "1"), Card("EXTNAME", "'SCI     '")},
           BigEndianFloats(ext));
  std::ofstream out(path, std::ios::binary | std::ios::app);
  std::ifstream in(second, std::ios::binary);
  out << in.rdbuf();
  return path;
}

}  // namespace

TEST_CASE("FITS input: a cube's plane, an extension by number or EXTNAME, and image sections") {
  const std::string path = CubeAndExtension().string();
  // Plane 2 of the cube, whole.
  FitsImage a = ReadFitsImage(path + "[*,*,2]");
  REQUIRE(a.data.rows() == 3);
  REQUIRE(a.data.cols() == 4);
  CHECK(a.data(0, 0) == 211.0);  // x 1, y 1 of plane 2
  CHECK(a.data(2, 3) == 234.0);  // x 4, y 3
  // A section of plane 1: x 2..3, y 2..3; row 0 is y = 2.
  a = ReadFitsImage(path + "[2:3,2:3,1]");
  REQUIRE(a.data.rows() == 2);
  REQUIRE(a.data.cols() == 2);
  CHECK(a.data(0, 0) == 122.0);
  CHECK(a.data(1, 1) == 133.0);
  // The extension, by number (cfitsio's: 0 = primary) and by EXTNAME, whole and cut.
  for (const std::string ext : {"[1]", "[SCI]", "[SCI,1]"}) {
    CAPTURE(ext);
    a = ReadFitsImage(path + ext);
    REQUIRE(a.data.rows() == 2);
    REQUIRE(a.data.cols() == 3);
    CHECK(a.data(1, 2) == 1023.0);
  }
  a = ReadFitsImage(path + "[1][2:3,*]");
  REQUIRE(a.data.cols() == 2);
  REQUIRE(a.data.rows() == 2);
  CHECK(a.data(0, 0) == 1012.0);
  // The expected shape applies to the section.
  CHECK_NOTHROW(ReadFitsImage(path + "[1][1:2,1:2]", 2, 2));
  // A file whose name holds brackets is read as named.
  const std::string odd = Scratch("odd[1].fits").string();
  fs::copy_file(path, odd);
  CHECK(ReadFitsImage(odd + "[1]").data(0, 0) == 1011.0);
  fs::remove_all(Scratch("").parent_path());
}

TEST_CASE("FITS input: every bad HDU or section is one line naming the file and what to give") {
  const std::string path = CubeAndExtension().string();
  auto error = [](const std::string& name) {
    try {
      ReadFitsImage(name);
    } catch (const IoError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  struct Case {
    std::string suffix, message;
  };
  const Case cases[] = {
      {"[0:3,1:2,1]", "'0' is not a pixel number >= 1"},
      {"[1:5,1:2,1]", "the section's x range 1:5 is outside the image's 1..4"},
      {"[1:2,3:1,1]", "'3:1' runs backwards"},
      {"[1:2,1:2]", "the section gives 2 axes but HDU 0 has 3 (4 x 3 x 2); give [x1:x2,y1:y2,plane]"},
      {"[*,*,1:2]", "the section takes planes 1..2 of the cube; give one plane"},
      {"[*,*,3]", "the section's z range 3:3 is outside the image's 1..2"},
      {"[1:4:2,*,1]", "steps are not supported"},
      {"[a:b,*,1]", "'a' is not a pixel number"},
      {"[5]", "HDU 5 does not exist (the file has HDUs 0..1)"},
      {"[DARK]", "no image extension named DARK"},
      {"[SCI,x]", "EXTVER 'x' is not a number"},
      {"[1:2,*][1]", "the section [1:2,*] must come last"},
      {"[1", "cannot read '[1' after the file name"},
      {"[1]x", "cannot read"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.suffix);
    const std::string e = error(path + c.suffix);
    CHECK(e.find(path) == 0);
    CHECK(e.find(c.message) != std::string::npos);
    CHECK(e.find('\n') == std::string::npos);
  }
  // A missing file with a section names the file that is missing.
  const std::string nowhere = Scratch("nowhere.fits").string();
  const std::string missing = error(nowhere + "[1:2,1:2]");
  CHECK(missing.find(nowhere + ": ") == 0);
  CHECK(missing.find("with [1:2,1:2]") != std::string::npos);
  fs::remove_all(Scratch("").parent_path());
}
