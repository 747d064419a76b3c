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
// test::TinyChannel() before focus (with its z_eff and S), at (4, 2) on the 16 x 12 chip.
ChannelRecord Channel() {
  ChannelRecord c = test::TinyChannel();
  c.regime = "before-focus";
  c.roi.y = 2;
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

// Overwrites frame / poke `index` of the dataset `hdf5_path` with `values`.
template <typename T>
void Overwrite(const std::string& path, const std::string& group, const std::string& name,
               std::uint64_t index, const std::vector<T>& values) {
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

// Poke p's frame: 300 + p + (i mod 50) ADU at pixel i (whole ADU, one frame).
std::vector<double> PokeFrame(int p) {
  std::vector<double> frame(16 * 12);
  for (size_t i = 0; i < frame.size(); ++i) frame[i] = 300.0 + p + static_cast<double>(i % 50);
  return frame;
}

// The same cut at the channel's ROI (x 4, y 2, 8 pixels), as stored (uint16).
std::vector<std::uint16_t> PokeRoi(int p) {
  const std::vector<double> frame = PokeFrame(p);
  std::vector<std::uint16_t> roi;
  for (int y = 2; y < 10; ++y)
    for (int x = 4; x < 12; ++x) roi.push_back(frame[static_cast<size_t>(y) * 16 + x]);
  return roi;
}

void WritePokes(const std::string& path) {
  const PokeHeader h = SmallPokeHeader();
  PokeWriter w = PokeWriter::Create(path, h);
  for (int p = 0; p < 3; ++p) w.Append(PokeFrame(p), 1, h.commands.row(p).transpose(), "t");
}

// A flipped exponent bit: 1.5e12 ADU, which no 12-bit camera gives (as float, as a run stores it).
const float kFlipped = 1.5e12f;
const std::string kFlippedText = Concat(static_cast<double>(kFlipped));
// A flipped top bit of a stored uint16 count: 32768 + 352 ADU, beyond 12 bits.
const std::uint16_t kFlippedCount = 0x8000 | 352;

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
    std::vector<double> frame = PokeFrame(0);
    frame[7] = kFlipped;
    CHECK_THROWS_WITH_AS(
        w.Append(frame, 1, h.commands.row(0).transpose(), "t"),
        doctest::Contains(("poke 0: the frame holds " + kFlippedText +
                           " ADU (pixel 7), outside the detector's range [0, 4095]")
                              .c_str()),
        InvalidArgument);
    CHECK(w.num_completed() == 0);
  }
  fs::remove(path);
  WritePokes(path);
  // A bit-flipped count (beyond the 12-bit range), written with a matching
  // CRC-32, as a file from an older nlcs without checksums would be.
  std::vector<std::uint16_t> roi = PokeRoi(2);
  roi[1 * 8 + 6] = kFlippedCount;
  Overwrite(path, "entry/channels/c1", "data", 2, roi);
  {
    std::vector<std::int64_t> crc;
    h5::File f = h5::File::OpenReadWrite(path);
    {
      h5::Dataset table = f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("crc32");
      crc = table.ReadSlice<std::int64_t>(2);
      crc[1] = static_cast<std::int64_t>(crc32(
          crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(roi.data()), 64 * sizeof(std::uint16_t)));
      table.WriteSlice(2, crc.data());
    }
    f.Close();
  }
  const PokeReader reader(path);
  CHECK(reader.ChannelImage(0, 1)(0, 0) == PokeRoi(1)[0]);  // bias 0, gain 1
  const std::string expected =
      path + ":/entry/channels/c1/data: poke 2 (channel c1): pixel (x 6, y 1) = " +
      Concat(static_cast<double>(kFlippedCount)) + " ADU is outside the detector's range [0, 4095]";
  CHECK(ErrorOf([&] { reader.ChannelImage(0, 2); }).find(expected) == 0);
  CHECK(ErrorOf([&] { LoadPokeSet(reader); }).find(expected) == 0);
  const DataCheck check = CheckFileData(path);
  REQUIRE(check.problems.size() == 1);
  CHECK(check.problems[0].find(expected) == 0);
}

TEST_CASE("a poke frame changed behind the journal fails its CRC-32, naming the poke and the dataset") {
  Folder dir("io-bad-pokes-flip");
  const std::string path = dir / "pokes.h5";
  WritePokes(path);
  // Poke 1's ROI rewritten through HDF5 (its Fletcher-32 then matches) with
  // a low bit flipped: still a plausible count; only nlcs's CRC-32 sees it.
  std::vector<std::uint16_t> roi = PokeRoi(1);
  roi[10] ^= 0x01;
  Overwrite(path, "entry/channels/c1", "data", 1, roi);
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

namespace {

// A version-1 poke file as nlcs wrote it before schema 2 (float32 means,
// full frames, unfiltered frames with their CRC-32s), from SmallPokeHeader
// and PokeFrame: written here through the h5 layer, field by field, as the
// v1 writer laid it out (docs/hdf5-schema.md keeps the v1 table).
void WriteVersion1Pokes(const std::string& path, h5::Type roi_type = h5::Type::kFloat32) {
  const PokeHeader h = SmallPokeHeader();
  const std::uint64_t np = 3, k = 3;
  h5::File f = h5::File::Create(path);
  {
    const h5::Group entry = CreateNlcsEntry(f, kPokeSchema, 1, "test");
    entry.SetAttribute("title", h.scene_name);
    entry.SetAttribute("pattern", h.pattern);
    entry.SetAttribute("amplitude_m", h.amplitude);
    entry.SetAttribute("frames_per_poke", 1);
    entry.SetAttribute("settle_time_s", 0.0);
    entry.SetAttribute("num_actuators", 3);
    entry.SetAttribute("num_planned", std::int64_t{3});
    entry.SetAttribute("completed", std::int64_t{3});
    entry.SetAttribute("complete", std::int64_t{1});
    const h5::Group pokes = entry.CreateGroup("pokes", "NXdata");
    std::vector<float> frames, rois;
    std::vector<std::int64_t> crc;
    const auto crc_of = [](const std::vector<float>& v) {
      return static_cast<std::int64_t>(crc32(crc32(0L, Z_NULL, 0),
                                             reinterpret_cast<const Bytef*>(v.data()),
                                             static_cast<uInt>(v.size() * sizeof(float))));
    };
    for (int p = 0; p < 3; ++p) {
      const std::vector<double> frame = PokeFrame(p);
      const std::vector<std::uint16_t> roi = PokeRoi(p);
      const std::vector<float> ff(frame.begin(), frame.end()), rf(roi.begin(), roi.end());
      frames.insert(frames.end(), ff.begin(), ff.end());
      rois.insert(rois.end(), rf.begin(), rf.end());
      crc.push_back(crc_of(ff));
      crc.push_back(crc_of(rf));
    }
    const h5::Dataset data = pokes.Write("data", frames.data(), {np, 12, 16});
    data.SetAttribute("units", "ADU");
    data.SetAttribute("pitch_m", h.pixel_pitch);
    data.SetAttribute("plane", "detector");
    Eigen::MatrixXd rows = h.commands.transpose();  // row-major copies
    const Eigen::MatrixXd pattern_rows = h.patterns.transpose();
    const h5::Dataset applied = pokes.Write("applied_command", rows.data(), {np, k});
    applied.SetAttribute("units", "m");
    applied.SetAttribute("readback_tolerance_m", h.readback_tolerance);
    pokes.CreateFixedStrings("utc_time", np, 32);
    pokes.Write("crc32", crc.data(), {np, 2});
    const h5::Group plan = entry.CreateGroup("plan", "NXcollection");
    plan.Write("commands", rows.data(), {np, k}).SetAttribute("units", "m");
    plan.Write("patterns", pattern_rows.data(), {np, k}).SetAttribute("units", "1");
    const h5::Group detector = entry.CreateGroup("detector", "NXdetector");
    detector.SetAttribute("pixel_pitch_m", h.pixel_pitch);
    detector.SetAttribute("size", std::vector<std::int64_t>{16, 12});
    detector.SetAttribute("bias_adu", 0.0);
    detector.SetAttribute("gain_e_per_adu", 1.0);
    detector.SetAttribute("max_adu", kMaxAdu);
    const h5::Group channels = entry.CreateGroup("channels", "NXcollection");
    channels.SetAttribute("order", std::vector<std::string>{"c1"});
    const h5::Group c1 = channels.CreateGroup("c1", "NXdata");
    const ChannelRecord c = Channel();
    const std::vector<double> rois_d(rois.begin(), rois.end());
    const h5::Dataset d = roi_type == h5::Type::kFloat32
                              ? c1.Write("data", rois.data(), {np, 8, 8})
                              : c1.Write("data", rois_d.data(), {np, 8, 8});
    d.SetAttribute("units", "ADU");
    d.SetAttribute("pitch_m", c.pitch);
    d.SetAttribute("plane", "detector");
    d.SetAttribute("z_m", c.z);
    d.SetAttribute("physical_length_m", c.physical_length);
    d.SetAttribute("regime", c.regime);
    d.SetAttribute("abcd", c.abcd);
    d.SetAttribute("roi", std::vector<std::int64_t>{c.roi.x, c.roi.y, c.roi.size});
    d.SetAttribute("flux_fraction", c.flux_fraction);
    d.SetAttribute("fraunhofer_distance_m", c.fraunhofer_distance);
    const h5::Group faults = entry.CreateGroup("faults", "NXcollection");
    faults.SetAttribute("num_faults", std::int64_t{0});
    faults.SetAttribute("capacity", std::int64_t{1});
    const std::int64_t none = -1;
    faults.Write("poke", &none, {1});
    faults.Write("attempt", &none, {1});
    faults.Write("recovered", &none, {1});
    faults.CreateFixedStrings("kind", 1, 32);
    faults.CreateFixedStrings("message", 1, 256);
    entry.WriteString("scene", "").SetAttribute("format", "toml");
    WriteProvenance(entry, Provenance{"test", "none", "io_input_test", "2026-01-01T00:00:00Z", {}});
  }
  f.Close();
}

}  // namespace

TEST_CASE("a version-1 poke file (float32 means) is still read, and a v2 journal round-trips counts") {
  Folder dir("io-pokes-v1");
  const std::string v1 = dir / "v1.h5", v2 = dir / "v2.h5";
  WriteVersion1Pokes(v1);
  WritePokes(v2);
  const PokeReader old_file(v1), new_file(v2);
  CHECK(old_file.header().schema_version == 1);
  CHECK(new_file.header().schema_version == 2);
  CHECK(old_file.has_full_frames());
  CHECK_FALSE(new_file.has_full_frames());  // ROIs only unless asked
  CHECK_FALSE(old_file.header().integer_counts);
  CHECK(new_file.header().integer_counts);
  for (int p = 0; p < 3; ++p) {
    // Bias 0, gain 1: the images are the ADU, exactly (whole numbers in float and uint16).
    const std::vector<std::uint16_t> roi = PokeRoi(p);
    const RealArray<double> a = old_file.ChannelImage(0, p), b = new_file.ChannelImage(0, p);
    for (Eigen::Index i = 0; i < a.size(); ++i) {
      CHECK(a.data()[i] == roi[static_cast<size_t>(i)]);
      CHECK(b.data()[i] == roi[static_cast<size_t>(i)]);
    }
    const std::vector<float> frame = old_file.MeanFrame(p);
    const std::vector<double> expected = PokeFrame(p);
    CHECK(std::vector<double>(frame.begin(), frame.end()) == expected);
  }
  CHECK(LoadPokeSet(old_file).images.size() == 3);
  CHECK(CheckFileData(v1).problems.empty());
  CHECK(CheckFileData(v2).problems.empty());
  // Stored as uint16 (a 12-bit camera, one frame per poke), unfiltered: the
  // poke's CRC-32 (/entry/pokes/crc32) checks it, not HDF5's Fletcher-32.
  const h5::File f = h5::File::OpenReadOnly(v2);
  const h5::Dataset d = f.OpenGroup("entry").OpenGroup("channels").OpenGroup("c1").OpenDataset("data");
  CHECK(d.ElementType() == h5::Type::kUint16);
  CHECK_FALSE(d.HasChecksum());
  CHECK(f.OpenGroup("entry").OpenGroup("pokes").Has("crc32"));
  CHECK(d.ReadSlice<std::uint16_t>(2) == PokeRoi(2));
  CHECK_FALSE(f.OpenGroup("entry").OpenGroup("pokes").Has("data"));
  // A v1 journal is read, never extended.
  CHECK(ErrorOf([&] { PokeWriter::Resume(v1, SmallPokeHeader().commands); })
            .find("already complete") != std::string::npos);
}

TEST_CASE("a poke dataset of the wrong type is refused in one line with its HDF5 path") {
  Folder dir("io-pokes-type");
  const std::string path = dir / "float64.h5";
  WriteVersion1Pokes(path, h5::Type::kFloat64);
  const std::string e = ErrorOf([&] { PokeReader{path}; });
  CHECK(e ==
        path + ":/entry/channels/c1/data: holds float64, a version-1 poke file stores float32 "
               "means of ADU; the file was not written by nlcs acquire or is damaged: make it "
               "again with nlcs acquire");
  CHECK(e.find('\n') == std::string::npos);
}
