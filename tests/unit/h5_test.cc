// The HDF5 layer: round trips, attributes, frames, and errors that name the path.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "io/h5.h"
#include "core/error.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {
std::string Scratch(const std::string& name) {
  return (fs::temp_directory_path() / ("nlcs-h5-test-" + std::to_string(::getpid()) + "-" + name)).string();
}
}  // namespace

TEST_CASE("HDF5 round trip: groups, attributes, arrays, strings, frames") {
  const std::string path = Scratch("roundtrip.h5");
  {
    const h5::File f = h5::File::Create(path);
    const h5::Group g = f.CreateGroup("entry", "NXentry");
    g.SetAttribute("title", "a run");
    g.SetAttribute("count", 3);
    g.SetAttribute("pitch_m", 3.45e-6);
    g.SetAttribute("abcd", std::vector<double>{1, 0.1, -3.3, 1});
    g.SetAttribute("axes", std::vector<std::string>{".", "y", "x"});
    const std::vector<double> a = {1, 2, 3, 4, 5, 6};
    g.Write("a", a.data(), {2, 3});
    g.WriteString("scene", "name = \"x\"\n");
    h5::Dataset frames = g.CreateFrames<std::uint16_t>("frames", {2, 2});
    const std::uint16_t f0[] = {1, 2, 3, 4}, f1[] = {5, 6, 7, 65535};
    frames.Append(f0);
    frames.Append(f1);
  }
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group g = f.OpenGroup("entry");
  CHECK(g.StringAttribute("NX_class") == "NXentry");
  CHECK(g.StringAttribute("title") == "a run");
  CHECK(g.IntAttribute("count") == 3);
  CHECK(g.DoubleAttribute("pitch_m") == 3.45e-6);
  CHECK(g.DoublesAttribute("abcd") == std::vector<double>{1, 0.1, -3.3, 1});
  CHECK(g.StringsAttribute("axes") == std::vector<std::string>{".", "y", "x"});
  const h5::Dims shape = {2, 3};
  CHECK(g.OpenDataset("a").Read<double>(&shape) == std::vector<double>{1, 2, 3, 4, 5, 6});
  CHECK(g.OpenDataset("scene").ReadString() == "name = \"x\"\n");
  const h5::Dataset frames = g.OpenDataset("frames");
  CHECK(frames.Shape() == h5::Dims{2, 2, 2});
  CHECK(frames.ReadSlice<std::uint16_t>(1) == std::vector<std::uint16_t>{5, 6, 7, 65535});
  CHECK(g.Children() == std::vector<std::string>{"a", "frames", "scene"});
  fs::remove(path);
}

TEST_CASE("HDF5 errors name the file and the path") {
  const std::string path = Scratch("errors.h5");
  { h5::File::Create(path).CreateGroup("entry"); }
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group g = f.OpenGroup("entry");
  CHECK_THROWS_WITH_AS(g.OpenDataset("missing"),
                       (path + ":/entry/missing: dataset is missing (the file was not written by "
                               "this nlcs schema, or is damaged)").c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(g.DoubleAttribute("pitch_m"),
                       (path + ":/entry: attribute pitch_m is missing (the file was not written by "
                               "this nlcs schema, or is damaged)").c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(f.OpenGroup("nothing"), doctest::Contains(":/nothing: group is missing"), IoError);
  const std::string text = Scratch("not.h5");
  std::ofstream(text) << "plain text";
  CHECK_THROWS_WITH_AS(h5::File::OpenReadOnly(text), (text + ": not an HDF5 file (or it does not exist)").c_str(),
                       IoError);
  CHECK_THROWS_AS(h5::File::Create("/nonexistent-dir/x.h5"), IoError);
  fs::remove(path);
  fs::remove(text);
}
