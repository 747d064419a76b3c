// The HDF5 layer: round trips, attributes, frames, and errors that name the path.
#include "io/h5.h"

#include <doctest/doctest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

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

TEST_CASE("Dimension scales: axes attached to a signal's dimensions, also on a preallocated journal") {
  const std::string path = Scratch("scales.h5");
  {
    const h5::File f = h5::File::Create(path);
    const h5::Group g = f.CreateGroup("image", "NXdata");
    const std::vector<double> x = {-1, 0, 1}, y = {-0.5, 0.5}, data(6, 0.0);
    const h5::Dataset xd = g.Write("x", x.data(), {3}, false), yd = g.Write("y", y.data(), {2}, false);
    const h5::Dataset d = g.Write("data", data.data(), {2, 3});
    d.AttachScale(yd, 0);
    d.AttachScale(xd, 1);
    // A second dataset on the same scales: the scale is made once, attached twice.
    g.Write("other", data.data(), {2, 3}).AttachScale(xd, 1);
    // A journal's preallocated, unfiltered entries: attaching writes attributes only.
    const h5::Dataset pokes = g.CreatePreallocated<std::uint16_t>("pokes", {4, 2, 3}, 0, false);
    pokes.AttachScale(xd, 2);
    const std::uint16_t frame[6] = {1, 2, 3, 4, 5, 6};
    h5::Dataset(pokes).WriteSlice(3, frame);
    // A scale that does not fit its dimension is a bug, not a file problem.
    CHECK_THROWS_AS(d.AttachScale(xd, 0), InternalError);
  }
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group g = f.OpenGroup("image");
  CHECK(g.OpenDataset("data").AttachedScales(0) == std::vector<std::string>{"/image/y"});
  CHECK(g.OpenDataset("data").AttachedScales(1) == std::vector<std::string>{"/image/x"});
  CHECK(g.OpenDataset("other").AttachedScales(0).empty());
  CHECK(g.OpenDataset("other").AttachedScales(1) == std::vector<std::string>{"/image/x"});
  CHECK(g.OpenDataset("pokes").AttachedScales(2) == std::vector<std::string>{"/image/x"});
  CHECK(g.OpenDataset("pokes").ReadSlice<std::uint16_t>(3) == std::vector<std::uint16_t>{1, 2, 3, 4, 5, 6});
  CHECK(g.OpenDataset("x").StringAttribute("NAME") == "x");
  CHECK(g.OpenDataset("x").StringAttribute("CLASS") == "DIMENSION_SCALE");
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
  CHECK_THROWS_WITH_AS(
      h5::File::OpenReadOnly(text),
      (text + ": not an HDF5 file (10 bytes without the HDF5 signature); give a file nlcs wrote")
          .c_str(),
      IoError);
  CHECK_THROWS_AS(h5::File::Create("/nonexistent-dir/x.h5"), IoError);
  fs::remove(path);
  fs::remove(text);
}

namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void Spit(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

std::string ErrorOf(auto&& call) {
  try {
    call();
  } catch (const IoError& e) {
    return e.what();
  }
  return "(no IoError)";
}

}  // namespace

TEST_CASE(
    "HDF5 files nlcs writes carry checksums, and a damaged chunk is an IoError naming its path") {
  const std::string path = Scratch("checksum.h5");
  // Values whose bytes occur once in the file, so the test can find them on disk.
  std::vector<double> values(64);
  for (size_t k = 0; k < values.size(); ++k) values[k] = 1234.5678 + 0.001 * static_cast<double>(k);
  {
    h5::File f = h5::File::Create(path);
    {
      const h5::Group g = f.CreateGroup("entry");
      const h5::Dataset v = g.Write("values", values.data(), {values.size()}, false);
      CHECK(v.HasChecksum());
      const std::vector<double> plane(16, 1.0);
      CHECK(g.Write("plane", plane.data(), {4, 4}).HasChecksum());  // deflate + Fletcher-32
      CHECK(g.CreateFrames<float>("frames", {2, 2}).HasChecksum());
      CHECK_FALSE(g.Write("empty", values.data(), {0}, false).HasChecksum());  // nothing to check
      CHECK(g.ChildKind("values") == h5::Group::Kind::kDataset);
      CHECK(f.ChildKind("entry") == h5::Group::Kind::kGroup);
      CHECK(f.ChildKind("nothing") == h5::Group::Kind::kOther);
    }
    f.Close();
  }
  std::string bytes = Slurp(path);
  const std::string pattern(reinterpret_cast<const char*>(values.data()),
                            values.size() * sizeof(double));
  const size_t at = bytes.find(pattern);
  REQUIRE(at != std::string::npos);
  REQUIRE(bytes.find(pattern, at + 1) == std::string::npos);
  bytes[at + 100] ^= 0x04;  // one bit of one value
  Spit(path, bytes);
  const h5::File f = h5::File::OpenReadOnly(path);
  const std::string e = ErrorOf([&] { f.OpenGroup("entry").OpenDataset("values").Read<double>(); });
  CHECK(e == path +
                 ":/entry/values: cannot read (checksum mismatch: the stored bytes are damaged); "
                 "the file is "
                 "damaged: restore it from a copy or make it again");
  fs::remove(path);
}

TEST_CASE(
    "opening: a missing file, a FIFO, a folder, not HDF5, truncated: each its own line, at once") {
  const fs::path dir = Scratch("open-dir");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string good = (dir / "good.h5").string();
  {
    h5::File f = h5::File::Create(good);
    {
      const std::vector<double> v(4096, 1.0);
      f.CreateGroup("entry").Write("v", v.data(), {64, 64});
    }
    f.Close();
  }
  const std::string missing = (dir / "missing.h5").string();
  CHECK(ErrorOf([&] { h5::File::OpenReadOnly(missing); }) ==
        missing + ": the HDF5 file does not exist");
  const std::string fifo = (dir / "fifo.h5").string();
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto start = std::chrono::steady_clock::now();
  CHECK(ErrorOf([&] { h5::File::OpenReadOnly(fifo); }) ==
        fifo +
            ": the HDF5 file is a FIFO (named pipe), not a regular file; give the path of a file");
  CHECK(ErrorOf([&] {
          h5::File::OpenReadWrite(dir.string());
        }).find("is a folder, not a regular file") != std::string::npos);
  const std::string bytes = Slurp(good);
  const std::string cut = (dir / "cut.h5").string();
  Spit(cut, bytes.substr(0, bytes.size() / 2));
  CHECK(ErrorOf([&] { h5::File::OpenReadOnly(cut); }) ==
        Concat(cut, ": truncated or damaged (", bytes.size() / 2, " bytes, HDF5 expects ",
               bytes.size(),
               "); it was cut short (a full disk, an interrupted copy): copy it again or make it "
               "again"));
  const std::string stub = (dir / "stub.h5").string();
  Spit(stub, bytes.substr(0, 4));
  CHECK(ErrorOf([&] { h5::File::OpenReadOnly(stub); }).find(": not an HDF5 file (4 bytes") !=
        std::string::npos);
  // No retry, no wait: all of the above is immediate.
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  fs::remove_all(dir);
}

TEST_CASE(
    "a file another process holds open is reported as in use, and TryOpen says so without "
    "throwing") {
  const std::string path = Scratch("locked.h5");
  { h5::File::Create(path).CreateGroup("entry"); }
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  std::fflush(nullptr);  // nothing buffered for the child to print again
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    const h5::File f = h5::File::OpenReadWrite(path);  // HDF5 locks it exclusively
    const char c = 'x';
    (void)!::write(ready[1], &c, 1);
    ::pause();
    ::_exit(0);
  }
  char c = 0;
  REQUIRE(::read(ready[0], &c, 1) == 1);
  CHECK_FALSE(h5::File::TryOpen(path, false).has_value());
  CHECK(ErrorOf([&] {
          h5::File::OpenReadOnly(path);
        }).find(path + ": is in use by another process") == 0);
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  CHECK(h5::File::TryOpen(path, false).has_value());
  ::close(ready[0]);
  ::close(ready[1]);
  fs::remove(path);
}

TEST_CASE(
    "a close that cannot reach the disk throws one line, and the process still exits cleanly") {
  // RLIMIT_FSIZE makes every write past 4 KiB fail (EFBIG, SIGXFSZ ignored):
  // the dataset waits in HDF5's chunk cache, so it is the flush at close that
  // fails, the way it does on a full disk. In a child
  // process, because HDF5 1.10 keeps such a file's freed state registered;
  // the child then returns through exit(), where HDF5's exit handler used to
  // crash (SIGSEGV in H5F__close_cb).
  const std::string path = Scratch("close-fails.h5");
  std::fflush(nullptr);  // nothing buffered for the child to print again
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    struct rlimit limit {};
    ::getrlimit(RLIMIT_FSIZE, &limit);
    limit.rlim_cur = 4096;
    ::setrlimit(RLIMIT_FSIZE, &limit);
    int code = 2;  // Create failed
    try {
      h5::File f = h5::File::Create(path);
      {
        const std::vector<double> v(2000, 0.5);  // 16 kB, one chunk, cached
        f.CreateGroup("entry").Write("v", v.data(), {v.size()}, false);
      }
      code = 4;  // the write itself did not fail: Close must
      f.Close();
    } catch (const IoError& e) {
      const std::string m = e.what();
      const bool right = m.find(path + ": cannot write the file to disk (File too large)") == 0 &&
                         m.find('\n') == std::string::npos;
      code = code == 4 && right ? 0 : code == 4 ? 3 : code;
      if (code != 0) std::fprintf(stderr, "unexpected message: %s\n", m.c_str());
    }
    if (code == 4) code = 5;  // Close did not throw
    std::exit(code);          // through atexit handlers, as the CLI's main does
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  CHECK_FALSE(WIFSIGNALED(status));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  fs::remove(path);
}

TEST_CASE("WriteAtomically: a failed write leaves the old file and no temporary") {
  const fs::path dir = Scratch("atomic-dir");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "out.h5").string();
  Spit(path, "the old file");
  CHECK_THROWS_AS(h5::WriteAtomically(OutputTarget{path, true},
                                      [](const h5::File& f) {
                                        f.CreateGroup("entry");
                                        throw IoError("stopped half-way");
                                      }),
                  IoError);
  CHECK(Slurp(path) == "the old file");
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}) == 1);
  h5::WriteAtomically(OutputTarget{path, true}, [](const h5::File& f) { f.CreateGroup("entry"); });
  CHECK(h5::File::OpenReadOnly(path).Has("entry"));
  fs::remove_all(dir);
}
