// Damaged nlcs files (issue 16): bit flips, values no detector can give,
// NaN truth, a plan and read-back that disagree, truncated and non-HDF5
// files. Each is one IoError naming the file, the HDF5 path and the frame,
// poke, channel or actuator; nothing damaged reaches a caller as numbers.
// Files are made small here with the writers, then damaged through the h5
// layer (which keeps HDF5's own checksums valid, so the value checks are what
// must catch them) or byte by byte (which the checksums must catch).
#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

#include "core/error.h"
#include "io/dataset.h"
#include "io/h5.h"
#include "io/pokes.h"
#include "io/verify.h"
#include "test_util.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

using Folder = test::ScratchFolder;
constexpr auto Slurp = test::ReadText;
std::string ErrorOf(auto&& call) {
  const std::string m = test::MessageOf<IoError>(call);
  return m == "(no error)" ? "(no IoError)" : m;
}
ChannelRecord Channel() {
  ChannelRecord c;
  c.name = "c1";
  c.regime = "before-focus";
  c.abcd = {1, 0.1, 0, 1};
  c.roi = {4, 2, 8};
  c.pitch = 1e-5;
  c.z_eff = 0.15;
  c.scale = 1.5;
  return c;
}

constexpr double kMaxAdu = 4095;  // a 12-bit camera

// A two-frame run on a 16 x 12 detector, one 8-pixel channel, an 8 x 8 pupil grid.
void WriteRun(const std::string& path) {
  RunHeader h;
  h.scene_name = "tiny";
  h.channels = {Channel()};
  h.detector_nx = 16;
  h.detector_ny = 12;
  h.pixel_pitch = 1e-5;
  h.pupil_grid = Grid::Square(8, 1e-4);
  h.bias = 100;
  h.gain = 2;
  h.max_adu = kMaxAdu;
  RunWriter w(OutputTarget{path}, h);
  w.WriteTruth(RealArray<double>::Ones(8, 8), {0.0}, RealArray<double>::Zero(8, 8));
  for (int k = 0; k < 2; ++k) {
    RunFrame f;
    f.adu.assign(16 * 12, static_cast<std::uint16_t>(200 + k));
    f.pupil_phase = RealArray<double>::Constant(8, 8, 0.1 * k);
    w.Append(f);
  }
  w.Commit();
}

// Overwrites frame / poke `index` of the float dataset `hdf5_path` with `values`.
void Overwrite(const std::string& path, const std::string& group, const std::string& name,
               std::uint64_t index, const std::vector<float>& values) {
  h5::File f = h5::File::OpenReadWrite(path);
  {
    h5::Group g = f;
    std::string rest = group;
    while (!rest.empty()) {
      const size_t slash = rest.find('/');
      g = g.OpenGroup(rest.substr(0, slash));
      rest = slash == std::string::npos ? "" : rest.substr(slash + 1);
    }
    g.OpenDataset(name).WriteSlice(index, values.data());
  }
  f.Close();
}

void OverwriteDoubles(const std::string& path, const std::string& group, const std::string& name,
                      std::uint64_t index, const std::vector<double>& values) {
  h5::File f = h5::File::OpenReadWrite(path);
  {
    h5::Group g = f.OpenGroup("entry");
    if (!group.empty()) g = g.OpenGroup(group);
    g.OpenDataset(name).WriteSlice(index, values.data());
  }
  f.Close();
}

// Three actuators, a push-pull plan of 3 pokes (flat, +a0, -a0), 16 x 12 detector.
PokeHeader SmallPokeHeader() {
  PokeHeader h;
  h.scene_name = "tiny";
  h.channels = {Channel()};
  h.detector_nx = 16;
  h.detector_ny = 12;
  h.pixel_pitch = 1e-5;
  h.pattern = "pushpull";
  h.amplitude = 5e-8;
  h.num_actuators = 3;
  h.max_adu = kMaxAdu;
  h.readback_tolerance = 1e-9;
  h.patterns = Eigen::MatrixXd::Zero(3, 3);
  h.patterns(1, 0) = 1;
  h.patterns(2, 0) = -1;
  h.commands = Eigen::MatrixXd::Constant(3, 3, 2e-8) + h.amplitude * h.patterns;
  return h;
}

// Poke p's frame: 300 + p + (i mod 50) ADU at pixel i, so that no 8-pixel
// ROI row sequence of the channel appears in the frame's bytes.
std::vector<float> PokeFrame(int p) {
  std::vector<float> frame(16 * 12);
  for (size_t i = 0; i < frame.size(); ++i)
    frame[i] = 300.0f + static_cast<float>(p) + static_cast<float>(i % 50);
  return frame;
}

// The same cut at the channel's ROI (x 4, y 2, 8 pixels).
std::vector<float> PokeRoi(int p) {
  const std::vector<float> frame = PokeFrame(p);
  std::vector<float> roi;
  for (int y = 2; y < 10; ++y)
    for (int x = 4; x < 12; ++x) roi.push_back(frame[static_cast<size_t>(y) * 16 + x]);
  return roi;
}

void WritePokes(const std::string& path) {
  const PokeHeader h = SmallPokeHeader();
  PokeWriter w = PokeWriter::Create(path, h);
  for (int p = 0; p < 3; ++p) w.Append(PokeFrame(p), h.commands.row(p).transpose(), "t");
}

// A flipped exponent bit: 1.5e12 ADU, which no 12-bit camera gives (as float, as stored).
const float kFlipped = 1.5e12f;
const std::string kFlippedText = Concat(static_cast<double>(kFlipped));

}  // namespace

TEST_CASE(
    "a run's ADU outside the detector's range, or NaN truth, is refused with the path and the "
    "frame") {
  Folder dir("io-bad-run");
  const std::string path = dir / "run.h5";
  WriteRun(path);
  {
    const RunReader run(path);
    CHECK(run.header().max_adu == kMaxAdu);
    CHECK(run.ChannelImage(0, 1)(0, 0) == (201 - 100) * 2);
    CHECK(run.TruthPhase(1)(3, 3) == doctest::Approx(0.1));
  }
  std::vector<float> roi(64, 250.0f);
  roi[2 * 8 + 3] = kFlipped;
  Overwrite(path, "entry/channels/c1", "data", 0, roi);
  std::vector<double> phase(64, 0.0);
  phase[5] = std::numeric_limits<double>::quiet_NaN();
  OverwriteDoubles(path, "truth", "pupil_phase", 1, phase);
  {
    const RunReader run(path);
    CHECK(ErrorOf([&] { run.ChannelImage(0, 0); }) ==
          path + ":/entry/channels/c1/data: frame 0: pixel (x 3, y 2) = " + kFlippedText +
              " ADU is outside the "
              "detector's range [0, 4095]; the file is damaged: restore it from a copy or make it "
              "again");
    CHECK(ErrorOf([&] { run.ChannelImage(0, 1); }) == "(no IoError)");
    CHECK(ErrorOf([&] { run.TruthPhase(1); }) ==
          path +
              ":/entry/truth/pupil_phase: frame 1: the value at (x 5, y 0) is nan rad; the file is "
              "damaged: "
              "restore it from a copy or make it again");
  }
  roi[2 * 8 + 3] = -3.0f;
  Overwrite(path, "entry/channels/c1", "data", 0, roi);
  CHECK(ErrorOf([&] {
          RunReader(path).ChannelImage(0, 0);
        }).find("= -3 ADU is outside the detector's range") != std::string::npos);

  const DataCheck check = CheckFileData(path);
  REQUIRE(check.problems.size() == 2);
  CHECK(check.problems[0].find(
            path + ":/entry/channels/c1/data: frame 0: pixel (x 3, y 2) = -3 ADU") == 0);
  CHECK(check.problems[1].find(path + ":/entry/truth/pupil_phase: frame 1") == 0);
}

TEST_CASE("a run byte-flipped on disk is refused by its checksums, naming the dataset") {
  Folder dir("io-bad-run-flip");
  const std::string path = dir / "run.h5";
  WriteRun(path);
  CHECK(CheckFileData(path).problems.empty());
  // The detector's pixel coordinates, /entry/frames/x, are stored uncompressed:
  // (i - 8) x 10 um for i = 0 .. 15, 16 doubles found once in the file.
  std::vector<double> x(16);
  for (int i = 0; i < 16; ++i) x[i] = (i - 16 / 2) * 1e-5;
  std::string bytes = Slurp(path);
  const std::string pattern(reinterpret_cast<const char*>(x.data()), x.size() * sizeof(double));
  const size_t at = bytes.find(pattern);
  REQUIRE(at != std::string::npos);
  REQUIRE(bytes.find(pattern, at + 1) == std::string::npos);
  bytes[at + 8 * 11 + 3] ^= 0x20;
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  const DataCheck check = CheckFileData(path);
  REQUIRE(check.problems.size() == 1);
  CHECK(check.problems[0] ==
        path +
            ":/entry/frames/x: cannot read (checksum mismatch: the stored bytes are "
            "damaged); the file is damaged: restore it from a copy or make it again");
  const h5::File f = h5::File::OpenReadOnly(path);
  CHECK(ErrorOf([&] {
          f.OpenGroup("entry").OpenGroup("frames").OpenDataset("x").Read<double>();
        }) == check.problems[0]);
}

TEST_CASE("poke data outside the ADC range is never stored, and is refused when read") {
  Folder dir("io-bad-pokes-range");
  const std::string path = dir / "pokes.h5";
  const PokeHeader h = SmallPokeHeader();
  {
    PokeWriter w = PokeWriter::Create(path, h);
    std::vector<float> frame = PokeFrame(0);
    frame[7] = kFlipped;
    CHECK_THROWS_WITH_AS(
        w.Append(frame, h.commands.row(0).transpose(), "t"),
        doctest::Contains(("poke 0: the frame holds " + kFlippedText +
                           " ADU (pixel 7), outside the detector's range [0, 4095]")
                              .c_str()),
        InvalidArgument);
    CHECK(w.num_completed() == 0);
  }
  fs::remove(path);
  WritePokes(path);
  // The bit-flipped poke of issue 16 (pixels at 1.5e12 ADU), written with a
  // matching CRC-32, as a file from an older nlcs without checksums would be.
  std::vector<float> roi = PokeRoi(2);
  roi[1 * 8 + 6] = kFlipped;
  Overwrite(path, "entry/channels/c1", "data", 2, roi);
  {
    std::vector<std::int64_t> crc;
    h5::File f = h5::File::OpenReadWrite(path);
    {
      h5::Dataset table = f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("crc32");
      crc = table.ReadSlice<std::int64_t>(2);
      crc[1] = static_cast<std::int64_t>(crc32(
          crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(roi.data()), 64 * sizeof(float)));
      table.WriteSlice(2, crc.data());
    }
    f.Close();
  }
  const PokeReader reader(path);
  CHECK(reader.ChannelImage(0, 1)(0, 0) == PokeRoi(1)[0]);  // bias 0, gain 1
  const std::string expected =
      path + ":/entry/channels/c1/data: poke 2 (channel c1): pixel (x 6, y 1) = " + kFlippedText +
      " ADU is outside the detector's range [0, 4095]";
  CHECK(ErrorOf([&] { reader.ChannelImage(0, 2); }).find(expected) == 0);
  CHECK(ErrorOf([&] { LoadPokeSet(reader); }).find(expected) == 0);
  const DataCheck check = CheckFileData(path);
  REQUIRE(check.problems.size() == 1);
  CHECK(check.problems[0].find(expected) == 0);
}

TEST_CASE("a poke frame flipped on disk fails its CRC-32, naming the poke and the dataset") {
  Folder dir("io-bad-pokes-flip");
  const std::string path = dir / "pokes.h5";
  WritePokes(path);
  // Poke 1's ROI as stored (unfiltered in the journal), found once in the file.
  std::string bytes = Slurp(path);
  const std::vector<float> roi = PokeRoi(1);
  const std::string pattern(reinterpret_cast<const char*>(roi.data()), roi.size() * sizeof(float));
  const size_t at = bytes.find(pattern);
  REQUIRE(at != std::string::npos);
  REQUIRE(bytes.find(pattern, at + 1) == std::string::npos);
  bytes[at + 2] ^= 0x01;  // a low mantissa bit: still a plausible ADU value
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  const PokeReader reader(path);
  CHECK(ErrorOf([&] { reader.ChannelImage(0, 1); }) ==
        path +
            ":/entry/channels/c1/data: poke 1: checksum mismatch (CRC-32 /entry/pokes/crc32): the "
            "stored "
            "bytes are damaged; restore the file from a copy or acquire again");
  CHECK(ErrorOf([&] { reader.ChannelImage(0, 0); }) == "(no IoError)");
}

TEST_CASE(
    "a read-back command off the plan, and a plan row off its pattern, name the poke and "
    "actuator") {
  Folder dir("io-bad-pokes-plan");
  const std::string path = dir / "pokes.h5";
  WritePokes(path);
  const PokeHeader h = SmallPokeHeader();
  // Poke 1's read-back 22 % off on actuator 0.
  Eigen::VectorXd row = h.commands.row(1).transpose();
  row[0] *= 1.22;
  OverwriteDoubles(path, "pokes", "applied_command", 1,
                   std::vector<double>(row.data(), row.data() + 3));
  {
    const PokeReader reader(path);
    CHECK(ErrorOf([&] { reader.AppliedCommand(1); })
              .find(path + ":/entry/pokes/applied_command: poke 1, actuator 0: the DM read back "
                           "85.4 nm, the plan "
                           "says 70 nm (tolerance 1 nm)") == 0);
    CHECK(ErrorOf([&] { LoadPokeSet(reader); }).find("poke 1, actuator 0") != std::string::npos);
  }
  // The plan's row 2 no longer flat + amplitude x pattern: refused on opening.
  Eigen::MatrixXd commands = h.commands;
  commands(2, 1) += 1e-8;
  OverwriteDoubles(path, "plan", "commands", 2,
                   std::vector<double>{commands(2, 0), commands(2, 1), commands(2, 2)});
  CHECK(ErrorOf([&] { PokeReader{path}; })
            .find(path + ":/entry/plan/commands: poke 2, actuator 1: 30 nm, but the flat + "
                         "amplitude x pattern "
                         "(/entry/plan/patterns) gives 20 nm; the plan is damaged") == 0);
}

TEST_CASE("a truncated poke file fails at once, saying so, and a missing one is not 'not HDF5'") {
  Folder dir("io-bad-pokes-cut");
  const std::string path = dir / "pokes.h5";
  WritePokes(path);
  const std::string bytes = Slurp(path);
  const std::string cut = dir / "cut.h5";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  const auto start = std::chrono::steady_clock::now();
  const std::string e = ErrorOf([&] { PokeReader{cut}; });
  CHECK(e.find(cut + ": truncated or damaged (") == 0);
  CHECK(e.find("another") == std::string::npos);
  CHECK(ErrorOf([&] { PokeWriter::Resume(cut, SmallPokeHeader().commands); }).find("truncated") !=
        std::string::npos);
  // Before: 10 s of retries, then "another program keeps the file open".
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  CHECK(ErrorOf([&] { PokeReader{dir / "missing.h5"}; }) ==
        (dir / "missing.h5") + ": the HDF5 file does not exist");
  const std::string text = dir / "text.h5";
  std::ofstream(text) << "not HDF5\n";
  CHECK(ErrorOf([&] { PokeReader{text}; }).find(text + ": not an HDF5 file") == 0);
  const std::string fifo = dir / "fifo.h5";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK(ErrorOf([&] { PokeReader{fifo}; }).find("is a FIFO (named pipe), not a regular file") !=
        std::string::npos);
}
