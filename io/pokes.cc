#include "io/pokes.h"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <thread>

#include "core/error.h"
#include "core/files.h"
#include "scene/parse.h"
#include "scene/detector.h"

namespace nlcs {
namespace {

// Fixed string widths of the journal's text arrays (bytes, UTF-8).
constexpr std::uint64_t kTimeWidth = 32;      // "2026-12-16T13:00:00Z" and room to spare
constexpr std::uint64_t kKindWidth = 32;
constexpr std::uint64_t kMessageWidth = 256;  // longer messages are truncated

// The planned command may differ from base + amplitude x pattern by
// rounding only: 1e-9 of the largest command, far below any DM's resolution
// (the same bound a resume allows between two builds' plans).
constexpr double kPlanTolerance = 1e-9;

// Room for faults: enough for every poke to fail a few times.
std::int64_t FaultCapacity(std::int64_t planned) { return 64 + 4 * planned; }

// Deflate level of a compressed poke file. On the lab set's shuffled uint16
// ROIs level 1 keeps 0.269 of the bytes, level 4 0.260 at 0.77x the speed,
// level 6 0.253 at 0.26x: shot noise does not compress, so higher levels
// buy little.
constexpr int kPokeDeflateLevel = 1;

std::vector<double> Coordinates(int n, double pitch) {
  std::vector<double> c(n);
  for (int i = 0; i < n; ++i) c[i] = (i - n / 2) * pitch;
  return c;
}

void Sampling(const h5::Object& o, const char* units, double pitch, const char* plane) {
  o.SetAttribute("units", units);
  o.SetAttribute("pitch_m", pitch);
  o.SetAttribute("plane", plane);
}

// The NXdata axes of `g`'s signal `data` ([poke, y, x]): x and y pixel-centre
// coordinates, attached to its last two dimensions as dimension scales (only
// attributes: the journal's preallocated chunks are untouched).
void Axes(const h5::Group& g, const h5::Dataset& data, int nx, int ny, double pitch) {
  g.SetAttribute("signal", "data");
  g.SetAttribute("axes", std::vector<std::string>{".", "y", "x"});
  const std::vector<double> x = Coordinates(nx, pitch), y = Coordinates(ny, pitch);
  const h5::Dataset xd = g.Write("x", x.data(), {x.size()}, false);
  const h5::Dataset yd = g.Write("y", y.data(), {y.size()}, false);
  xd.SetAttribute("units", "m");
  yd.SetAttribute("units", "m");
  data.AttachScale(yd, 1);
  data.AttachScale(xd, 2);
}

// Row-major copy of an Eigen (column-major) matrix.
std::vector<double> RowMajor(const Eigen::MatrixXd& m) {
  std::vector<double> out(static_cast<size_t>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) out[static_cast<size_t>(i * m.cols() + j)] = m(i, j);
  return out;
}

Eigen::MatrixXd ReadMatrix(const h5::Group& g, const std::string& name, std::int64_t rows,
                           std::int64_t cols) {
  const h5::Dataset d = g.OpenDataset(name);
  const h5::Dims expect = {static_cast<std::uint64_t>(rows), static_cast<std::uint64_t>(cols)};
  const std::vector<double> v = d.Read<double>(&expect);
  Eigen::MatrixXd m(rows, cols);
  for (std::int64_t i = 0; i < rows; ++i)
    for (std::int64_t j = 0; j < cols; ++j) m(i, j) = v[static_cast<size_t>(i * cols + j)];
  return m;
}

void CheckHeader(const std::string& path, const PokeHeader& h) {
  const auto fail = [&](const std::string& what) {
    throw InvalidArgument(Concat(path, ": poke header ", what));
  };
  if (h.commands.rows() < 1) fail("plans no poke (commands has 0 rows)");
  if (h.num_actuators < 1 || h.commands.cols() != h.num_actuators) {
    fail(Concat("commands has ", h.commands.cols(), " columns, num_actuators = ", h.num_actuators));
  }
  if (h.patterns.rows() != h.commands.rows() || h.patterns.cols() != h.commands.cols()) {
    fail("patterns and commands differ in shape");
  }
  if (!h.commands.allFinite() || !h.patterns.allFinite()) fail("holds a non-finite command");
  if (h.detector_nx < 1 || h.detector_ny < 1 || !(h.pixel_pitch > 0.0)) {
    fail(Concat("detector ", h.detector_nx, "x", h.detector_ny, " pitch ", h.pixel_pitch,
                ": must be positive"));
  }
  if (h.channels.empty()) fail("has no channel");
  if (h.frames_per_poke < 1) fail(Concat("frames_per_poke = ", h.frames_per_poke, ": must be >= 1"));
  for (const ChannelRecord& c : h.channels) {
    if (c.roi.size < 1 || c.roi.x < 0 || c.roi.y < 0 || c.roi.x + c.roi.size > h.detector_nx ||
        c.roi.y + c.roi.size > h.detector_ny) {
      fail(Concat("channel ", c.name, ": ROI (", c.roi.x, ", ", c.roi.y, ", ", c.roi.size,
                  ") is not on the ", h.detector_nx, "x", h.detector_ny, " detector"));
    }
  }
}

// What the stored scene says about the ranges a poke's data must keep.
struct SceneLimits {
  double max_adu = 0.0;             // 0: unknown
  double readback_tolerance = 0.0;  // m; 0: unknown
  std::vector<int> dead;
};

// From a fully resolved scene (none from an empty one).
SceneLimits LimitsOf(const std::string& scene_toml, const std::string& where) {
  SceneLimits limits;
  if (scene_toml.empty()) return limits;
  Scene scene;
  try {
    scene = ParseSceneText(scene_toml, where, {}, ".", RoiRule::kReport);
  } catch (const InputError& e) {
    throw IoError(Concat(where,
                         ": the stored scene does not parse, so the detector's range and the "
                         "DM's tolerance are unknown (",
                         OneLine(e.what()), ")"));
  }
  limits.max_adu = scene.detector.MaxAdu();
  if (scene.dm.enabled) {
    // The sequencer's default read-back tolerance (hw/sequencer.cc).
    limits.readback_tolerance = 1e-3 * scene.dm.stroke;
    limits.dead = scene.dm.dead_actuators;
  }
  return limits;
}

// CRC-32 (zlib) of `count` values as they lie in memory, which is how HDF5
// hands them over (native little-endian float32 in v1, uint16 or uint32 in v2).
template <typename T>
std::int64_t Crc32(const T* values, size_t count) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* bytes = reinterpret_cast<const Bytef*>(values);
  size_t left = count * sizeof(T);
  while (left > 0) {  // zlib takes uInt lengths
    const uInt n = static_cast<uInt>(std::min<size_t>(left, 1u << 30));
    crc = crc32(crc, bytes, n);
    bytes += n;
    left -= n;
  }
  return static_cast<std::int64_t>(crc);
}

void WriteChannelAttributes(const h5::Object& o, const ChannelRecord& c) {
  o.SetAttribute("z_m", c.z);
  o.SetAttribute("physical_length_m", c.physical_length);
  o.SetAttribute("regime", c.regime);
  o.SetAttribute("abcd", c.abcd);
  o.SetAttribute("roi", std::vector<std::int64_t>{c.roi.x, c.roi.y, c.roi.size});
  o.SetAttribute("flux_fraction", c.flux_fraction);
  o.SetAttribute("fraunhofer_distance_m", c.fraunhofer_distance);
  if (c.z_eff) o.SetAttribute("z_eff_m", *c.z_eff);
  if (c.scale) o.SetAttribute("S", *c.scale);
}

void WriteFile(const h5::File& f, const PokeHeader& h) {
  const std::int64_t planned = h.commands.rows();
  const std::uint64_t np = static_cast<std::uint64_t>(planned);
  const std::uint64_t k = static_cast<std::uint64_t>(h.num_actuators);
  const double nan_d = std::numeric_limits<double>::quiet_NaN();

  const h5::Group entry = CreateNlcsEntry(f, kPokeSchema, kPokeSchemaVersion, h.provenance.nlcs_version);
  // The default plot: the full frames, else the first channel's ROIs.
  entry.SetAttribute("default", h.full_frames ? "pokes" : "channels");
  entry.SetAttribute("title", h.scene_name);
  entry.SetAttribute("pattern", h.pattern);
  entry.SetAttribute("source", h.source);
  entry.SetAttribute("amplitude_m", h.amplitude);
  entry.SetAttribute("frames_per_poke", h.frames_per_poke);
  entry.SetAttribute("settle_time_s", h.settle_time);
  entry.SetAttribute("num_actuators", h.num_actuators);
  entry.SetAttribute("num_planned", planned);
  entry.SetAttribute("completed", std::int64_t{0});
  entry.SetAttribute("complete", std::int64_t{0});

  const h5::Type storage = PokeStorageType(h);
  // Integer sums of frames_per_poke frames (or float32 means of expected
  // values), one chunk per poke, all allocated at creation and never
  // filled: storing a poke rewrites its own bytes and never the file's
  // structure, so a run killed mid-poke cannot damage the pokes before it.
  // (Deflated chunks were tried: each is allocated as it is written, and
  // HDF5 without SWMR does not order those metadata writes, so a kill left
  // chunk addresses past the file's recorded end; see docs/hdf5-schema.md.)
  // Unchecksummed by HDF5 (a filter would write every chunk at creation);
  // /entry/pokes/crc32 holds each poke's CRC-32.
  // A complete file rewritten by CompressPokeFile: the same chunks, shuffled
  // and deflated, each allocated as written (safe there: that file is
  // written in one go under a temporary name).
  const auto frames = [&](const h5::Group& g, std::uint64_t ny, std::uint64_t nx) {
    const h5::Dims shape = {np, ny, nx};
    const int level = kPokeDeflateLevel;
    h5::Dataset d =
        h.compressed
            ? (storage == h5::Type::kUint32   ? g.CreateCompressedEntries<std::uint32_t>("data", shape, level)
               : storage == h5::Type::kUint16 ? g.CreateCompressedEntries<std::uint16_t>("data", shape, level)
                                              : g.CreateCompressedEntries<float>("data", shape, level))
        : storage == h5::Type::kUint32 ? g.CreatePreallocated<std::uint32_t>("data", shape, 0, false)
        : storage == h5::Type::kUint16 ? g.CreatePreallocated<std::uint16_t>("data", shape, 0, false)
                                       : g.CreatePreallocated<float>("data", shape, 0.0f, false);
    if (h.integer_counts) d.SetAttribute("frames_summed", h.frames_per_poke);
    d.SetAttribute(
        "description",
        h.integer_counts
            ? Concat("sum of frames_per_poke = ", h.frames_per_poke,
                     " detector frames (integer ADU; the mean is data / frames_per_poke); only "
                     "pokes [0, completed) hold data")
            : std::string("mean of frames_per_poke expected frames (ADU, float32: the back end "
                          "gave expected values, not counts); only pokes [0, completed) hold "
                          "data"));
    return d;
  };
  entry.SetAttribute("full_frames", h.full_frames ? 1 : 0);
  entry.SetAttribute("compressed", h.compressed ? 1 : 0);
  const h5::Group pokes = entry.CreateGroup("pokes", h.full_frames ? "NXdata" : "NXcollection");
  if (h.full_frames) {
    const h5::Dataset data = frames(pokes, static_cast<std::uint64_t>(h.detector_ny),
                                    static_cast<std::uint64_t>(h.detector_nx));
    Sampling(data, "ADU", h.pixel_pitch, "detector");
    Axes(pokes, data, h.detector_nx, h.detector_ny, h.pixel_pitch);
  }
  // One checksummed chunk per poke: storing a poke rewrites its chunk in place.
  const h5::Dataset applied = pokes.CreatePreallocated<double>("applied_command", {np, k}, nan_d);
  applied.SetAttribute("units", "m");
  if (h.readback_tolerance > 0.0)
    applied.SetAttribute("readback_tolerance_m", h.readback_tolerance);
  if (!h.dead_actuators.empty()) {
    applied.SetAttribute("dead_actuators", std::vector<std::int64_t>(h.dead_actuators.begin(),
                                                                     h.dead_actuators.end()));
  }
  pokes.CreateFixedStrings("utc_time", np, kTimeWidth);
  // Beside HDF5's Fletcher-32: each poke's CRC-32, column 0 the whole
  // frame's (-1 without full frames), column 1 + c channel c's ROI; -1 until acquired.
  const h5::Dataset crc = pokes.CreatePreallocated<std::int64_t>(
      "crc32", {np, 1 + static_cast<std::uint64_t>(h.channels.size())}, std::int64_t{-1});
  crc.SetAttribute("description",
                   Concat("CRC-32 (zlib) of each poke's ", h5::TypeName(storage),
                          " little-endian data: column 0 /entry/pokes/data (-1 when not "
                          "stored), column 1 + c /entry/channels/<order[c]>/data"));
  crc.SetAttribute("units", "1");

  const h5::Group plan = entry.CreateGroup("plan", "NXcollection");
  const std::vector<double> commands = RowMajor(h.commands), patterns = RowMajor(h.patterns);
  plan.Write("commands", commands.data(), {np, k}, false).SetAttribute("units", "m");
  plan.Write("patterns", patterns.data(), {np, k}, false).SetAttribute("units", "1");

  const h5::Group detector = entry.CreateGroup("detector", "NXdetector");
  detector.SetAttribute("pixel_pitch_m", h.pixel_pitch);
  detector.SetAttribute("size", std::vector<std::int64_t>{h.detector_nx, h.detector_ny});
  detector.SetAttribute("bias_adu", h.bias);
  detector.SetAttribute("gain_e_per_adu", h.gain);
  if (h.max_adu > 0.0) detector.SetAttribute("max_adu", h.max_adu);

  const h5::Group channels = entry.CreateGroup("channels", "NXcollection");
  std::vector<std::string> names;
  for (const ChannelRecord& c : h.channels) names.push_back(c.name);
  channels.SetAttribute("order", names);
  if (!names.empty()) channels.SetAttribute("default", names.front());
  for (const ChannelRecord& c : h.channels) {
    const h5::Group g = channels.CreateGroup(c.name, "NXdata");
    const std::uint64_t n = static_cast<std::uint64_t>(c.roi.size);
    const h5::Dataset d = frames(g, n, n);
    Sampling(d, "ADU", c.pitch, "detector");
    Axes(g, d, c.roi.size, c.roi.size, c.pitch);
    WriteChannelAttributes(g, c);
    WriteChannelAttributes(d, c);
  }

  const h5::Group faults = entry.CreateGroup("faults", "NXcollection");
  const std::uint64_t cap = static_cast<std::uint64_t>(FaultCapacity(planned));
  faults.SetAttribute("num_faults", std::int64_t{0});
  faults.SetAttribute("capacity", static_cast<std::int64_t>(cap));
  for (const char* name : {"poke", "attempt", "recovered"})
    faults.CreatePreallocated<std::int64_t>(name, {cap}, -1, true, false).SetAttribute("units", "1");
  faults.CreateFixedStrings("kind", cap, kKindWidth);
  faults.CreateFixedStrings("message", cap, kMessageWidth);

  entry.WriteString("scene", h.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, h.provenance);
}

// Opens the journal. HDF5 locks a file while it is open (shared for readers,
// exclusive for a writer), so a viewer holding the file, or a reader meeting
// the writer's brief per-poke open, finds it locked: wait up to 10 s for the
// lock to go, then explain. Anything else (missing, truncated, not HDF5)
// fails at once.
h5::File OpenJournal(const std::string& path, bool write) {
  constexpr int kTries = 200;
  constexpr auto kWait = std::chrono::milliseconds(50);
  for (int attempt = 1;; ++attempt) {
    if (std::optional<h5::File> f = h5::File::TryOpen(path, write)) return *std::move(f);
    if (attempt >= kTries) {
      throw IoError(Concat(path,
                           ": another process has kept the file open for 10 s (HDF5's file "
                           "lock); close it there (h5py, HDFView, another nlcs)",
                           write ? " and rerun with --resume" : " and retry"));
    }
    std::this_thread::sleep_for(kWait);
  }
}

// Row p of the plan must be row 0 (the flat) + amplitude x pattern p: a
// damaged row would calibrate against commands the DM never had.
void CheckPlan(const std::string& path, const PokeHeader& h) {
  const double scale = std::max({h.commands.cwiseAbs().maxCoeff(),
                                 std::abs(h.amplitude) * h.patterns.cwiseAbs().maxCoeff(), 1e-12});
  for (Eigen::Index p = 0; p < h.commands.rows(); ++p) {
    for (Eigen::Index a = 0; a < h.commands.cols(); ++a) {
      const double expected = h.commands(0, a) + h.amplitude * h.patterns(p, a);
      if (std::abs(h.commands(p, a) - expected) <= kPlanTolerance * scale) continue;
      throw IoError(Concat(path, ":/entry/plan/commands: poke ", p, ", actuator ", a, ": ",
                           h.commands(p, a) * 1e9, " nm, but the flat + amplitude x pattern (",
                           "/entry/plan/patterns) gives ", expected * 1e9,
                           " nm; the plan is damaged: "
                           "restore the file from a copy or acquire again"));
    }
  }
}

// Versions 1 (float32 means) and 2 (integer sums) are read; returns which.
std::int64_t CheckSchema(const h5::File& f, const std::string& path) {
  const std::int64_t version =
      f.HasAttribute("nlcs_schema_version") ? f.IntAttribute("nlcs_schema_version") : 0;
  CheckNlcsSchema(f, path, kPokeSchema, version == 1 ? 1 : kPokeSchemaVersion, "poke file",
                  "make one with nlcs acquire");
  return version;
}

// The element type a frame dataset must have: float32 in v1; uint16 or
// uint32 sums, or float32 means, in v2 (PokeStorageType).
h5::Type CheckFrameType(const h5::Dataset& d, std::int64_t version) {
  const h5::Type t = d.ElementType();
  const bool ok = t == h5::Type::kFloat32 ||
                  (version >= 2 && (t == h5::Type::kUint16 || t == h5::Type::kUint32));
  if (ok) return t;
  throw IoError(Concat(d.Where(), ": holds ", h5::TypeName(t), ", a version-", version,
                       " poke file stores ",
                       version == 1 ? "float32 means" : "uint16 or uint32 sums or float32 means",
                       " of ADU; the file was not written by nlcs acquire or is damaged: make it "
                       "again with nlcs acquire"));
}

}  // namespace

// ------------------------------------------------------------------ writer

PokeCamera ScenePokeCamera(const Scene& scene) {
  const DetectorConfig& d = scene.detector;
  return {d.nx, d.ny, d.pixel_pitch, d.bias, d.gain};
}

PokeHeader NewPokeHeader(const Scene& scene, const PokeCamera& camera, const PokeAcquisition& acquisition) {
  const PokeAcquisition& a = acquisition;
  if (a.commands.rows() < 1 || a.commands.cols() < 1) {
    throw InvalidArgument(Concat("poke plan: commands is ", a.commands.rows(), " x ", a.commands.cols(),
                                 "; it needs the flat (row 0) and one column per active actuator"));
  }
  PokeHeader h;
  h.scene_name = scene.name;
  h.scene_toml = SceneToToml(scene);
  h.channels = ChannelRecords(DeriveLayout(scene), scene.detector.pixel_pitch);
  h.max_adu = scene.detector.MaxAdu();  // what the writer takes from the scene anyway
  h.detector_nx = camera.nx;
  h.detector_ny = camera.ny;
  h.pixel_pitch = camera.pixel_pitch;
  h.bias = camera.bias;
  h.gain = camera.gain;
  h.pattern = a.pattern;
  h.amplitude = a.amplitude;
  h.num_actuators = static_cast<int>(a.commands.cols());
  h.commands = a.commands;
  if (a.patterns.size() == 0) {
    if (!(a.amplitude > 0.0) || !std::isfinite(a.amplitude)) {
      throw InvalidArgument(Concat("poke plan: amplitude = ", a.amplitude,
                                   " m: must be > 0 to derive the patterns from the commands"));
    }
    h.patterns = (a.commands.rowwise() - a.commands.row(0)) / a.amplitude;
  } else {
    if (a.patterns.rows() != a.commands.rows() || a.patterns.cols() != a.commands.cols()) {
      throw InvalidArgument(Concat("poke plan: patterns is ", a.patterns.rows(), " x ", a.patterns.cols(),
                                   ", commands ", a.commands.rows(), " x ", a.commands.cols(),
                                   ": they must have the same shape"));
    }
    h.patterns = a.patterns;
    if (h.commands.allFinite() && h.patterns.allFinite()) {
      try {
        CheckPlan("poke plan", h);
      } catch (const IoError&) {
        throw InvalidArgument(Concat("poke plan: a command is not the flat (row 0) + amplitude x its pattern "
                                     "(to 1e-9 of the largest command); give commands = flat + amplitude x "
                                     "patterns, or no patterns"));
      }
    }
  }
  h.frames_per_poke = a.frames_per_poke;
  h.settle_time = a.settle_time;
  h.full_frames = a.full_frames;
  h.integer_counts = a.integer_counts;
  h.source = a.source;
  h.provenance = a.provenance;
  return h;
}

PokeWriter::PokeWriter(std::string path) : path_(std::move(path)) {}

PokeWriter PokeWriter::Create(const std::string& path, const PokeHeader& header) {
  if (std::filesystem::exists(path)) {
    throw IoError(Concat(path, ": already exists; nlcs will not overwrite it (finish it with "
                         "--resume, or choose another name)"));
  }
  return Create(OutputTarget{path, false, {}, "poke file"}, header);
}

PokeWriter PokeWriter::Create(const OutputTarget& target, const PokeHeader& header) {
  const std::string& path = target.path;
  CheckHeader(path, header);
  PokeHeader h = header;
  const SceneLimits limits = LimitsOf(h.scene_toml, path + ":/entry/scene");
  if (!(h.max_adu > 0.0)) h.max_adu = limits.max_adu;
  if (!(h.readback_tolerance > 0.0)) h.readback_tolerance = limits.readback_tolerance;
  if (h.dead_actuators.empty()) h.dead_actuators = limits.dead;
  PokeStorageType(h);  // refuses sums no type holds
  // Without overwrite, a file that appeared meanwhile is never replaced.
  h5::WriteAtomically(
      target, [&](const h5::File& f) { WriteFile(f, h); },
      /*never_replace=*/!target.overwrite);
  PokeWriter w(path);
  w.planned_ = static_cast<int>(h.commands.rows());
  w.completed_ = 0;
  w.max_adu_ = h.max_adu;
  w.frames_per_poke_ = h.frames_per_poke;
  w.storage_ = PokeStorageType(h);
  w.full_frames_ = h.full_frames;
  w.detector_nx_ = h.detector_nx;
  w.detector_ny_ = h.detector_ny;
  for (const ChannelRecord& c : h.channels) w.rois_.push_back(c.roi);
  return w;
}

PokeWriter PokeWriter::Resume(const std::string& path, const Eigen::MatrixXd& expected_commands) {
  const PokeReader reader(path);
  if (reader.complete()) {
    throw IoError(Concat(path, ": already complete (", reader.num_planned(),
                         " pokes); nothing to resume"));
  }
  if (reader.header().schema_version != kPokeSchemaVersion) {
    throw IoError(Concat(path, ": a version-", reader.header().schema_version,
                         " poke file (float frames), which this nlcs reads but does not extend: "
                         "acquire again into a new file"));
  }
  const Eigen::MatrixXd& stored = reader.header().commands;
  if (stored.rows() != expected_commands.rows() || stored.cols() != expected_commands.cols()) {
    throw IoError(Concat(path, ": plans ", stored.rows(), " pokes of ", stored.cols(),
                         " actuators, this acquisition ", expected_commands.rows(), " of ",
                         expected_commands.cols(), "; resume with the same scene, pattern and "
                         "amplitude"));
  }
  // The plan is recomputed from the scene; last-bit differences between
  // builds are allowed, 1e-9 of the largest command is far below any DM's resolution.
  const double scale = std::max(stored.cwiseAbs().maxCoeff(), 1e-12);
  const double diff = (stored - expected_commands).cwiseAbs().maxCoeff();
  if (!(diff <= 1e-9 * scale)) {
    throw IoError(Concat(path, ": its planned DM commands differ from this acquisition's (by up to ",
                         diff, " m); resume with the same scene, pattern and amplitude"));
  }
  PokeWriter w(path);
  w.planned_ = reader.num_planned();
  w.completed_ = reader.num_completed();
  w.max_adu_ = reader.header().max_adu;
  w.frames_per_poke_ = reader.header().frames_per_poke;
  w.full_frames_ = reader.header().full_frames;
  w.detector_nx_ = reader.header().detector_nx;
  w.detector_ny_ = reader.header().detector_ny;
  for (const ChannelRecord& c : reader.header().channels) w.rois_.push_back(c.roi);
  const h5::File f = OpenJournal(path, false);
  const h5::Dataset d = f.OpenGroup("entry")
                            .OpenGroup("channels")
                            .OpenGroup(reader.header().channels.front().name)
                            .OpenDataset("data");
  w.storage_ = d.ElementType();
  return w;
}

int PokeWriter::num_planned() const { return planned_; }
int PokeWriter::num_completed() const { return completed_; }

void PokeWriter::Append(const std::vector<double>& sum_adu, int num_frames,
                        const Eigen::VectorXd& applied_command, const std::string& utc_time) {
  NLCS_CHECK(sum_adu.size() == static_cast<size_t>(detector_nx_) * detector_ny_, "frame of ",
             sum_adu.size(), " pixels for a ", detector_nx_, "x", detector_ny_, " detector");
  std::vector<std::vector<double>> rois(rois_.size());
  for (size_t c = 0; c < rois_.size(); ++c) {
    rois[c].resize(static_cast<size_t>(rois_[c].size) * rois_[c].size);
    CutRoi(sum_adu.data(), detector_nx_, detector_ny_, rois_[c], rois[c].data());
  }
  Store(&sum_adu, rois, num_frames, applied_command, utc_time);
}

void PokeWriter::AppendRois(const std::vector<std::vector<double>>& roi_sums, int num_frames,
                            const Eigen::VectorXd& applied_command, const std::string& utc_time) {
  NLCS_CHECK(!full_frames_, "AppendRois to a journal of full frames");
  NLCS_CHECK(roi_sums.size() == rois_.size(), roi_sums.size(), " ROIs for ", rois_.size(), " channels");
  for (size_t c = 0; c < rois_.size(); ++c) {
    NLCS_CHECK(roi_sums[c].size() == static_cast<size_t>(rois_[c].size) * rois_[c].size, "ROI ", c,
               " of ", roi_sums[c].size(), " pixels, its side is ", rois_[c].size);
  }
  Store(nullptr, roi_sums, num_frames, applied_command, utc_time);
}

namespace {

// A poke's pixels as stored: float32 means or integer sums (narrowed later).
struct StoredPixels {
  std::vector<float> mean;
  std::vector<std::uint32_t> sum;
};

}  // namespace

void PokeWriter::Store(const std::vector<double>* frame, const std::vector<std::vector<double>>& rois,
                       int num_frames, const Eigen::VectorXd& applied_command,
                       const std::string& utc_time) {
  NLCS_CHECK(completed_ < planned_, "Append beyond the plan: ", completed_, " of ", planned_);
  NLCS_CHECK(num_frames >= 1, "Append of ", num_frames, " frames");
  const int p = completed_;
  const bool means = storage_ == h5::Type::kFloat32;
  // Stored: the sum of frames_per_poke frames, or the mean of expected frames.
  const double scale = means ? 1.0 / num_frames : static_cast<double>(frames_per_poke_) / num_frames;
  const int stored_frames = means ? 1 : frames_per_poke_;
  const double limit =
      max_adu_ > 0.0 ? stored_frames * max_adu_
                     : (means ? std::numeric_limits<double>::max() : stored_frames * 65535.0);
  // `where`: "" for the whole frame, else the channel's ROI.
  const auto convert = [&](const std::vector<double>& sum_adu, const std::string& where) {
    StoredPixels out;
    if (means) {
      out.mean.resize(sum_adu.size());
    } else {
      out.sum.resize(sum_adu.size());
    }
    for (size_t i = 0; i < sum_adu.size(); ++i) {
      const double v = sum_adu[i] * scale;
      if (!std::isfinite(v)) {
        throw InvalidArgument(Concat(path_, ": poke ", p, ": the frame holds a non-finite value; "
                                     "it was not stored"));
      }
      if (v < 0.0 || v > limit) {
        throw InvalidArgument(
            Concat(path_, ": poke ", p, ": the frame holds ", v / stored_frames, " ADU (", where,
                   "pixel ", i, "), outside the detector's range [0, ", limit / stored_frames,
                   "] (the scene's "
                   "detector.bit_depth); it was not stored: check the camera or the scene"));
      }
      if (means) {
        out.mean[i] = static_cast<float>(v);
        continue;
      }
      // A recorded frame is a float mean: its sum is whole to float rounding
      // (2^-24 relative); anything further off is not a camera's counts.
      const double whole = std::round(v);
      if (std::abs(v - whole) > 1e-3 + 0x1p-23 * v) {
        throw InvalidArgument(Concat(
            path_, ": poke ", p, ": ", where, "pixel ", i, " holds ", v / frames_per_poke_,
            " ADU, whose sum over ", frames_per_poke_, " frame(s) (", v,
            ") is not a whole number of ADU; the poke file stores the camera's integer counts: "
            "give the frames as the camera read them (not dark-subtracted or rescaled)"));
      }
      out.sum[i] = static_cast<std::uint32_t>(whole);
    }
    return out;
  };
  // A whole frame is checked whole (every pixel, stored or not), the ROIs as given.
  std::optional<StoredPixels> whole;
  if (frame != nullptr) whole = convert(*frame, "");
  std::vector<StoredPixels> cut;
  for (size_t c = 0; c < rois.size(); ++c) cut.push_back(convert(rois[c], Concat("ROI ", c, " ")));
  if (!applied_command.allFinite()) {
    throw InvalidArgument(Concat(path_, ": poke ", p, ": the DM command holds a non-finite value"));
  }
  const bool keep_frame = frame != nullptr && full_frames_;
  try {
    h5::File f = OpenJournal(path_, true);
    if (means) {
      std::vector<std::vector<float>> r;
      for (StoredPixels& c : cut) r.push_back(std::move(c.mean));
      StorePoke(f, p, keep_frame ? &whole->mean : nullptr, r, applied_command, utc_time);
    } else if (storage_ == h5::Type::kUint32) {
      std::vector<std::vector<std::uint32_t>> r;
      for (StoredPixels& c : cut) r.push_back(std::move(c.sum));
      StorePoke(f, p, keep_frame ? &whole->sum : nullptr, r, applied_command, utc_time);
    } else {
      // <= 65535: checked above
      const auto narrow = [](const std::vector<std::uint32_t>& v) {
        return std::vector<std::uint16_t>(v.begin(), v.end());
      };
      std::vector<std::vector<std::uint16_t>> r;
      for (const StoredPixels& c : cut) r.push_back(narrow(c.sum));
      const std::vector<std::uint16_t> narrow_frame = keep_frame ? narrow(whole->sum) : std::vector<std::uint16_t>();
      StorePoke(f, p, keep_frame ? &narrow_frame : nullptr, r, applied_command, utc_time);
    }
    f.Close();  // every byte on disk, or an IoError (a full disk)
  } catch (const IoError& e) {
    // `completed` is written last: the journal still ends at poke p - 1.
    throw IoError(Concat(e.what(), "; poke ", p, " was not stored, the journal keeps ",
                         p == 0 ? std::string("no poke") : Concat("pokes 0..", p - 1),
                         ": nlcs acquire --resume finishes it"));
  }
  completed_ = p + 1;
}

template <typename T>
void PokeWriter::StorePoke(const h5::File& f, int p, const std::vector<T>* frame,
                           const std::vector<std::vector<T>>& rois,
                           const Eigen::VectorXd& applied_command,
                           const std::string& utc_time) const {
  const h5::Group entry = f.OpenGroup("entry");
  const h5::Group pokes = entry.OpenGroup("pokes");
  h5::Dataset applied = pokes.OpenDataset("applied_command");
  NLCS_CHECK(applied.Shape().size() == 2 && applied.Shape()[1] == static_cast<std::uint64_t>(applied_command.size()),
             "applied command of ", applied_command.size(), " actuators");
  const std::uint64_t index = static_cast<std::uint64_t>(p);
  std::vector<std::int64_t> crc = {-1};
  NLCS_CHECK(pokes.Has("data") == (frame != nullptr), "a journal ",
             pokes.Has("data") ? "of full frames given none" : "of ROIs given a full frame");
  if (frame != nullptr) {
    pokes.OpenDataset("data").WriteSlice(index, frame->data());
    crc[0] = Crc32(frame->data(), frame->size());
  }
  applied.WriteSlice(index, applied_command.data());
  pokes.OpenDataset("utc_time").WriteStringAt(index, utc_time);

  const h5::Group channels = entry.OpenGroup("channels");
  const std::vector<std::string> order = channels.StringsAttribute("order");
  NLCS_CHECK(order.size() == rois.size(), rois.size(), " ROIs for ", order.size(), " channels");
  for (size_t c = 0; c < order.size(); ++c) {
    h5::Dataset d = channels.OpenGroup(order[c]).OpenDataset("data");
    d.WriteSlice(index, rois[c].data());
    crc.push_back(Crc32(rois[c].data(), rois[c].size()));
  }
  // Files written before the checksums were added have no table.
  if (pokes.Has("crc32")) pokes.OpenDataset("crc32").WriteSlice(index, crc.data());

  // Faults met on this poke were recovered from, now that it is in.
  const h5::Group faults = entry.OpenGroup("faults");
  const std::int64_t num_faults =
      std::min(faults.IntAttribute("num_faults"), faults.IntAttribute("capacity"));
  const std::vector<std::int64_t> fault_poke = faults.OpenDataset("poke").Read<std::int64_t>();
  h5::Dataset recovered = faults.OpenDataset("recovered");
  const std::int64_t one = 1;
  for (std::int64_t i = 0; i < num_faults; ++i) {
    if (fault_poke[static_cast<size_t>(i)] == p) recovered.WriteSlice(static_cast<std::uint64_t>(i), &one);
  }
  // Data first, on disk; then the counters that make it visible.
  f.Flush();
  entry.UpdateAttribute("completed", p + 1);
  if (p + 1 == planned_) entry.UpdateAttribute("complete", 1);
  f.Flush();
}

void PokeWriter::RecordFault(const PokeFault& fault) {
  h5::File f = OpenJournal(path_, true);
  {
    const h5::Group faults = f.OpenGroup("entry").OpenGroup("faults");
    const std::int64_t n = faults.IntAttribute("num_faults");
    if (n < faults.IntAttribute("capacity")) {
      const std::uint64_t i = static_cast<std::uint64_t>(n);
      const std::int64_t poke = fault.poke, attempt = fault.attempt,
                         recovered = fault.recovered ? 1 : 0;
      faults.OpenDataset("poke").WriteSlice(i, &poke);
      faults.OpenDataset("attempt").WriteSlice(i, &attempt);
      faults.OpenDataset("recovered").WriteSlice(i, &recovered);
      faults.OpenDataset("kind").WriteStringAt(i, fault.kind);
      faults.OpenDataset("message").WriteStringAt(i, fault.message);
      f.Flush();
    }
    faults.UpdateAttribute("num_faults", n + 1);
  }
  f.Close();
}

// ------------------------------------------------------------------ reader

PokeReader::PokeReader(const std::string& path) : path_(path) {
  const h5::File f = OpenJournal(path, false);
  PokeHeader& h = header_;
  h.schema_version = static_cast<int>(CheckSchema(f, path));
  const h5::Group entry = f.OpenGroup("entry");
  h.scene_name = entry.StringAttribute("title");
  h.pattern = entry.StringAttribute("pattern");
  h.source = entry.HasAttribute("source") ? entry.StringAttribute("source") : "";
  h.amplitude = entry.DoubleAttribute("amplitude_m");
  h.frames_per_poke = static_cast<int>(entry.IntAttribute("frames_per_poke"));
  h.settle_time = entry.DoubleAttribute("settle_time_s");
  h.num_actuators = static_cast<int>(entry.IntAttribute("num_actuators"));
  const std::int64_t planned = entry.IntAttribute("num_planned");
  const std::int64_t completed = entry.IntAttribute("completed");
  if (planned < 1 || h.num_actuators < 1 || completed < 0 || completed > planned) {
    throw IoError(Concat(path, ":/entry: completed = ", completed, " of num_planned = ", planned,
                         " pokes of ", h.num_actuators, " actuators: the file is damaged"));
  }
  completed_ = static_cast<int>(completed);
  h.scene_toml = entry.OpenDataset("scene").ReadString();

  const h5::Group plan = entry.OpenGroup("plan");
  h.commands = ReadMatrix(plan, "commands", planned, h.num_actuators);
  h.patterns = ReadMatrix(plan, "patterns", planned, h.num_actuators);
  plan.OpenDataset("commands").StringAttribute("units");

  const h5::Group pokes = entry.OpenGroup("pokes");
  const h5::Group detector = entry.OpenGroup("detector");
  // v1 always stores the frames; v2 says whether it does.
  h.full_frames = h.schema_version == 1 || entry.IntAttribute("full_frames") != 0;
  // Files written before compression have no attribute: a journal.
  h.compressed = entry.HasAttribute("compressed") && entry.IntAttribute("compressed") != 0;
  if (h.full_frames) {
    const h5::Dataset data = pokes.OpenDataset("data");
    CheckFrameType(data, h.schema_version);
    data.StringAttribute("units");
    data.StringAttribute("plane");
    h.pixel_pitch = data.DoubleAttribute("pitch_m");
    const h5::Dims shape = data.Shape();
    if (shape.size() != 3 || static_cast<std::int64_t>(shape[0]) != planned) {
      throw IoError(Concat(data.Where(), ": expected ", planned, " pokes of ny x nx"));
    }
    h.detector_ny = static_cast<int>(shape[1]);
    h.detector_nx = static_cast<int>(shape[2]);
  } else {
    h.pixel_pitch = detector.DoubleAttribute("pixel_pitch_m");
    const std::vector<double> size = detector.DoublesAttribute("size");
    if (size.size() != 2 || !(size[0] >= 1 && size[0] <= 1e6) || !(size[1] >= 1 && size[1] <= 1e6) ||
        size[0] != std::floor(size[0]) || size[1] != std::floor(size[1])) {
      throw IoError(Concat(detector.Where(), ": attribute size must hold the detector's nx, ny "
                           "(whole pixel counts); the file is damaged"));
    }
    h.detector_nx = static_cast<int>(size[0]);
    h.detector_ny = static_cast<int>(size[1]);
  }
  if (!(h.pixel_pitch > 0.0) || !std::isfinite(h.pixel_pitch)) {
    throw IoError(Concat(path, ":/entry/", h.full_frames ? "pokes/data" : "detector",
                         ": attribute pitch_m = ", h.pixel_pitch, ": must be finite and > 0"));
  }
  const h5::Dims applied_shape = pokes.OpenDataset("applied_command").Shape();
  if (applied_shape != h5::Dims{static_cast<std::uint64_t>(planned), static_cast<std::uint64_t>(h.num_actuators)}) {
    throw IoError(Concat(path, ":/entry/pokes/applied_command: expected ", planned, " x ",
                         h.num_actuators));
  }
  pokes.OpenDataset("utc_time");
  h.bias = detector.DoubleAttribute("bias_adu");
  h.gain = detector.DoubleAttribute("gain_e_per_adu");
  if (!std::isfinite(h.bias) || !std::isfinite(h.gain) || !(h.gain > 0.0)) {
    throw IoError(Concat(detector.Where(), ": bias_adu = ", h.bias, ", gain_e_per_adu = ", h.gain,
                         ": must be finite, the gain > 0; the file is damaged"));
  }
  // Limits the file states win; files written before they were stored: the
  // stored scene's (parsed only then).
  const h5::Dataset applied = pokes.OpenDataset("applied_command");
  const bool stated =
      detector.HasAttribute("max_adu") && applied.HasAttribute("readback_tolerance_m");
  const SceneLimits limits =
      stated ? SceneLimits{} : LimitsOf(h.scene_toml, path + ":/entry/scene");
  h.max_adu =
      detector.HasAttribute("max_adu") ? detector.DoubleAttribute("max_adu") : limits.max_adu;
  if (!(h.max_adu >= 0.0) || !std::isfinite(h.max_adu)) {
    throw IoError(Concat(detector.Where(), ": attribute max_adu = ", h.max_adu,
                         ": must be finite and "
                         "> 0; the file is damaged"));
  }
  h.readback_tolerance = applied.HasAttribute("readback_tolerance_m")
                             ? applied.DoubleAttribute("readback_tolerance_m")
                             : limits.readback_tolerance;
  if (!(h.readback_tolerance >= 0.0) || !std::isfinite(h.readback_tolerance)) {
    throw IoError(Concat(applied.Where(), ": attribute readback_tolerance_m = ",
                         h.readback_tolerance, ": must be finite and >= 0; the file is damaged"));
  }
  // Stored when there are any: absent in a file that states its tolerance means none.
  if (applied.HasAttribute("dead_actuators")) {
    for (double a : applied.DoublesAttribute("dead_actuators"))
      h.dead_actuators.push_back(static_cast<int>(a));
  } else if (!applied.HasAttribute("readback_tolerance_m")) {
    h.dead_actuators = limits.dead;
  }
  CheckPlan(path, h);

  const h5::Group channels = entry.OpenGroup("channels");
  for (const std::string& name : channels.StringsAttribute("order")) {
    const h5::Dataset d = channels.OpenGroup(name).OpenDataset("data");
    h.integer_counts = CheckFrameType(d, h.schema_version) != h5::Type::kFloat32;
    ChannelRecord c;
    c.name = name;
    c.pitch = d.DoubleAttribute("pitch_m");
    if (!(c.pitch > 0.0) || !std::isfinite(c.pitch)) {
      throw IoError(Concat(d.Where(), ": attribute pitch_m = ", c.pitch, ": must be finite and > 0"));
    }
    d.StringAttribute("units");
    d.StringAttribute("plane");
    c.z = d.DoubleAttribute("z_m");
    c.physical_length = d.DoubleAttribute("physical_length_m");
    c.regime = d.StringAttribute("regime");
    c.abcd = d.DoublesAttribute("abcd");
    if (c.abcd.size() != 4) throw IoError(Concat(d.Where(), ": attribute abcd must hold A, B, C, D"));
    const std::vector<double> roi = d.DoublesAttribute("roi");
    if (roi.size() != 3) throw IoError(Concat(d.Where(), ": attribute roi must hold x, y, size"));
    for (const double v : roi) {  // cast to int below: NaN or 1e30 would be undefined behaviour
      if (!(std::abs(v) <= 1e9) || v != std::floor(v)) {
        throw IoError(Concat(d.Where(), ": attribute roi holds ", v,
                             ": x, y and size are whole pixel counts"));
      }
    }
    c.roi = {static_cast<int>(roi[0]), static_cast<int>(roi[1]), static_cast<int>(roi[2])};
    if (c.roi.size < 1 || c.roi.x < 0 || c.roi.y < 0 || c.roi.x + c.roi.size > h.detector_nx ||
        c.roi.y + c.roi.size > h.detector_ny) {
      throw IoError(Concat(d.Where(), ": attribute roi (", c.roi.x, ", ", c.roi.y, ", ", c.roi.size,
                           ") is not on the ", h.detector_nx, "x", h.detector_ny,
                           " detector; the file is damaged"));
    }
    c.flux_fraction = d.DoubleAttribute("flux_fraction");
    c.fraunhofer_distance = d.DoubleAttribute("fraunhofer_distance_m");
    if (d.HasAttribute("z_eff_m")) c.z_eff = d.DoubleAttribute("z_eff_m");
    if (d.HasAttribute("S")) c.scale = d.DoubleAttribute("S");
    const std::uint64_t n = static_cast<std::uint64_t>(c.roi.size);
    if (d.Shape() != h5::Dims{static_cast<std::uint64_t>(planned), n, n}) {
      throw IoError(Concat(d.Where(), ": shape does not match ", planned, " pokes of the ", n,
                           "-pixel ROI"));
    }
    h.channels.push_back(std::move(c));
  }
  if (h.channels.empty()) throw IoError(Concat(channels.Where(), ": holds no channel"));
  entry.OpenGroup("faults").IntAttribute("num_faults");

  h.provenance = ReadProvenance(entry);
}

namespace {
// Poke `poke` of `d` as stored, checked against column `column` of
// /entry/pokes/crc32 when the file has it.
template <typename T>
std::vector<T> ReadPokeData(const h5::File& f, const h5::Dataset& d, int poke, int column) {
  std::vector<T> v = d.ReadSlice<T>(static_cast<std::uint64_t>(poke));
  const h5::Group pokes = f.OpenGroup("entry").OpenGroup("pokes");
  if (!pokes.Has("crc32")) return v;
  const std::vector<std::int64_t> crc =
      pokes.OpenDataset("crc32").ReadSlice<std::int64_t>(static_cast<std::uint64_t>(poke));
  if (column < 0 || static_cast<size_t>(column) >= crc.size()) {
    throw IoError(Concat(f.Where(), "entry/pokes/crc32: ", crc.size(),
                         " columns, the file has more "
                         "channels; the file is damaged"));
  }
  if (crc[static_cast<size_t>(column)] != Crc32(v.data(), v.size())) {
    throw IoError(
        Concat(d.Where(), ": poke ", poke,
               ": checksum mismatch (CRC-32 /entry/pokes/crc32): "
               "the stored bytes are damaged; restore the file from a copy or acquire again"));
  }
  return v;
}

// Poke `poke` of frame dataset `d` as mean ADU per frame: v1's float32
// means as stored, v2's integer sums over `frames`.
std::vector<double> ReadMeanAdu(const h5::File& f, const h5::Dataset& d, int poke, int column,
                                int version, int frames) {
  const h5::Type type = CheckFrameType(d, version);
  std::vector<double> out;
  const auto mean = [&](const auto& stored, double scale) {
    out.resize(stored.size());
    for (size_t k = 0; k < stored.size(); ++k) out[k] = static_cast<double>(stored[k]) * scale;
  };
  if (type == h5::Type::kFloat32) {
    mean(ReadPokeData<float>(f, d, poke, column), 1.0);
  } else if (type == h5::Type::kUint16) {
    mean(ReadPokeData<std::uint16_t>(f, d, poke, column), 1.0 / frames);
  } else {
    mean(ReadPokeData<std::uint32_t>(f, d, poke, column), 1.0 / frames);
  }
  return out;
}
}  // namespace

RealArray<double> PokeReader::ChannelImage(int channel, int poke) const {
  NLCS_CHECK(channel >= 0 && channel < static_cast<int>(header_.channels.size()), "channel ", channel);
  if (poke < 0 || poke >= completed_) {
    throw IoError(Concat(path_, ": poke ", poke, " was not acquired (", completed_, " of ",
                         num_planned(), " completed)"));
  }
  const ChannelRecord& c = header_.channels[channel];
  const h5::File f = OpenJournal(path_, false);
  const h5::Dataset d =
      f.OpenGroup("entry").OpenGroup("channels").OpenGroup(c.name).OpenDataset("data");
  const std::vector<double> adu =
      ReadMeanAdu(f, d, poke, 1 + channel, header_.schema_version, header_.frames_per_poke);
  CheckAduImage(adu, c.roi.size, header_.max_adu, d.Where(),
                Concat("poke ", poke, " (channel ", c.name, ")"));
  RealArray<double> image(c.roi.size, c.roi.size);
  for (Eigen::Index k = 0; k < image.size(); ++k) {
    image.data()[k] = AduToElectrons(adu[k], header_.bias, header_.gain);
    if (!std::isfinite(image.data()[k])) {  // a NaN, or an ADU value that overflows in electrons
      throw IoError(Concat(d.Where(), ": poke ", poke, " holds a non-finite value although it is "
                           "counted as completed; the file is damaged"));
    }
  }
  return image;
}

Eigen::VectorXd PokeReader::AppliedCommand(int poke) const {
  if (poke < 0 || poke >= completed_) {
    throw IoError(Concat(path_, ": poke ", poke, " was not acquired (", completed_, " of ",
                         num_planned(), " completed)"));
  }
  const h5::File f = OpenJournal(path_, false);
  const h5::Dataset d = f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("applied_command");
  const std::vector<double> v = d.ReadSlice<double>(static_cast<std::uint64_t>(poke));
  for (const double x : v) {
    if (!std::isfinite(x)) {
      throw IoError(Concat(d.Where(), ": poke ", poke, " holds a non-finite command although it is "
                           "counted as completed; the file is damaged"));
    }
  }
  const Eigen::Map<const Eigen::VectorXd> applied(v.data(), static_cast<Eigen::Index>(v.size()));
  std::vector<bool> dead(v.size(), false);
  for (int a : header_.dead_actuators) {
    if (a >= 0 && static_cast<size_t>(a) < dead.size()) dead[static_cast<size_t>(a)] = true;
  }
  const double tolerance = header_.readback_tolerance;
  for (Eigen::Index a = 0; a < applied.size(); ++a) {
    const double planned = header_.commands(poke, a);
    if (std::isfinite(applied[a]) && (dead[static_cast<size_t>(a)] || !(tolerance > 0.0) ||
                                      std::abs(applied[a] - planned) <= tolerance)) {
      continue;
    }
    throw IoError(Concat(d.Where(), ": poke ", poke, ", actuator ", a, ": the DM read back ",
                         applied[a] * 1e9, " nm, the plan says ", planned * 1e9, " nm (tolerance ",
                         tolerance * 1e9,
                         " nm); the file is damaged or the DM did not follow the "
                         "plan: restore the file from a copy or acquire again"));
  }
  return applied;
}

std::vector<float> PokeReader::MeanFrame(int poke) const {
  if (poke < 0 || poke >= completed_) {
    throw IoError(Concat(path_, ": poke ", poke, " was not acquired (", completed_, " of ",
                         num_planned(), " completed)"));
  }
  const h5::File f = OpenJournal(path_, false);
  const h5::Group entry = f.OpenGroup("entry");
  const size_t nx = static_cast<size_t>(header_.detector_nx);
  if (!header_.full_frames) {
    // The ROIs on a bias-level frame: what a replay stores again.
    std::vector<float> frame(nx * static_cast<size_t>(header_.detector_ny),
                             static_cast<float>(header_.bias));
    for (size_t c = 0; c < header_.channels.size(); ++c) {
      const ChannelRecord& ch = header_.channels[c];
      const h5::Dataset d = entry.OpenGroup("channels").OpenGroup(ch.name).OpenDataset("data");
      const std::vector<double> adu = ReadMeanAdu(f, d, poke, static_cast<int>(1 + c),
                                                  header_.schema_version, header_.frames_per_poke);
      CheckAduImage(adu, ch.roi.size, header_.max_adu, d.Where(),
                    Concat("poke ", poke, " (channel ", ch.name, ")"));
      const size_t n = static_cast<size_t>(ch.roi.size);
      for (size_t i = 0; i < n; ++i)
        for (size_t j = 0; j < n; ++j)
          frame[(static_cast<size_t>(ch.roi.y) + i) * nx + static_cast<size_t>(ch.roi.x) + j] =
              static_cast<float>(adu[i * n + j]);
    }
    return frame;
  }
  const h5::Dataset d = entry.OpenGroup("pokes").OpenDataset("data");
  const std::vector<double> adu =
      ReadMeanAdu(f, d, poke, 0, header_.schema_version, header_.frames_per_poke);
  CheckAduImage(adu, header_.detector_nx, header_.max_adu, d.Where(), Concat("poke ", poke));
  return std::vector<float>(adu.begin(), adu.end());
}

std::vector<PokeFault> PokeReader::Faults() const {
  const h5::File f = OpenJournal(path_, false);
  const h5::Group g = f.OpenGroup("entry").OpenGroup("faults");
  const std::int64_t n = std::min(g.IntAttribute("num_faults"), g.IntAttribute("capacity"));
  const std::vector<std::int64_t> poke = g.OpenDataset("poke").Read<std::int64_t>();
  const std::vector<std::int64_t> attempt = g.OpenDataset("attempt").Read<std::int64_t>();
  const std::vector<std::int64_t> recovered = g.OpenDataset("recovered").Read<std::int64_t>();
  const std::vector<std::string> kind = g.OpenDataset("kind").ReadFixedStrings();
  const std::vector<std::string> message = g.OpenDataset("message").ReadFixedStrings();
  for (const size_t size : {attempt.size(), recovered.size(), kind.size(), message.size()}) {
    if (size != poke.size()) {
      throw IoError(Concat(g.Where(), ": the fault tables poke, attempt, recovered, kind and message differ "
                           "in length; the file is damaged"));
    }
  }
  std::vector<PokeFault> out;
  for (std::int64_t i = 0; i < n && i < static_cast<std::int64_t>(poke.size()); ++i) {
    const size_t k = static_cast<size_t>(i);
    out.push_back({static_cast<int>(poke[k]), static_cast<int>(attempt[k]), kind[k], message[k],
                   recovered[k] == 1});
  }
  return out;
}

bool PokeSumsAreWide(int frames_per_poke, double max_adu) {
  const double largest = frames_per_poke * (max_adu > 0.0 ? max_adu : 65535.0);
  if (!(largest <= 4294967295.0)) {
    throw InvalidArgument(Concat("frames_per_poke = ", frames_per_poke, ": the sum of so many frames of ",
                                 max_adu > 0.0 ? max_adu : 65535.0,
                                 " ADU at most does not fit the poke file's uint32; take fewer frames"));
  }
  return largest > 65535.0;
}

h5::Type PokeStorageType(const PokeHeader& header) {
  if (!header.integer_counts) return h5::Type::kFloat32;
  return PokeSumsAreWide(header.frames_per_poke, header.max_adu) ? h5::Type::kUint32
                                                                 : h5::Type::kUint16;
}

// ------------------------------------------------------------------ compression

namespace {

// Copies entry p of `from` into `to` as stored; returns its CRC-32.
template <typename T>
std::int64_t CopyEntry(const h5::Dataset& from, h5::Dataset& to, std::uint64_t p) {
  const std::vector<T> v = from.ReadSlice<T>(p);
  to.WriteSlice(p, v.data());
  return Crc32(v.data(), v.size());
}

std::int64_t CopyFrames(const h5::Dataset& from, h5::Dataset& to, std::uint64_t p) {
  switch (from.ElementType()) {
    case h5::Type::kUint16: return CopyEntry<std::uint16_t>(from, to, p);
    case h5::Type::kUint32: return CopyEntry<std::uint32_t>(from, to, p);
    default: return CopyEntry<float>(from, to, p);  // CheckFrameType allows nothing else
  }
}

// Entry p of `d` read back as stored, its CRC-32.
std::int64_t StoredCrc(const h5::Dataset& d, std::uint64_t p) {
  switch (d.ElementType()) {
    case h5::Type::kUint16: { const auto v = d.ReadSlice<std::uint16_t>(p); return Crc32(v.data(), v.size()); }
    case h5::Type::kUint32: { const auto v = d.ReadSlice<std::uint32_t>(p); return Crc32(v.data(), v.size()); }
    default: { const auto v = d.ReadSlice<float>(p); return Crc32(v.data(), v.size()); }
  }
}

}  // namespace

PokeCompression CompressPokeFile(const std::string& path, const ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  const PokeReader reader(path);
  if (!reader.complete()) {
    throw IoError(Concat(path, ": holds ", reader.num_completed(), " of ", reader.num_planned(),
                         " planned pokes; only a complete poke file is compressed: finish it "
                         "with nlcs acquire --resume"));
  }
  if (reader.header().schema_version != kPokeSchemaVersion) {
    throw IoError(Concat(path, ": a version-", reader.header().schema_version,
                         " poke file, which this nlcs reads but does not rewrite"));
  }
  PokeCompression out;
  out.bytes_before = static_cast<double>(std::filesystem::file_size(path));
  if (reader.header().compressed) {
    out.bytes_after = out.bytes_before;
    return out;
  }
  PokeHeader h = reader.header();
  h.compressed = true;
  const std::uint64_t planned = static_cast<std::uint64_t>(reader.num_planned());
  std::vector<std::string> names;
  for (const ChannelRecord& c : h.channels) names.push_back(c.name);
  h5::WriteAtomically(OutputTarget{path, true, {}, "poke file"}, [&](const h5::File& to) {
    WriteFile(to, h);
    const h5::File from = OpenJournal(path, false);
    const h5::Group src = from.OpenGroup("entry"), dst = to.OpenGroup("entry");
    const h5::Group src_pokes = src.OpenGroup("pokes"), dst_pokes = dst.OpenGroup("pokes");
    const h5::Group src_channels = src.OpenGroup("channels"), dst_channels = dst.OpenGroup("channels");
    const std::vector<std::int64_t> crc = src_pokes.OpenDataset("crc32").Read<std::int64_t>();
    const size_t columns = 1 + names.size();
    NLCS_CHECK(crc.size() == planned * columns, "crc32 table of ", crc.size(), " entries");
    // Every frame as stored, checked against the journal's CRC-32 on the way.
    const auto check = [&](std::int64_t got, std::uint64_t p, size_t column, const h5::Dataset& d) {
      if (got != crc[p * columns + column]) {
        throw IoError(Concat(d.Where(), ": poke ", p, " does not match its CRC-32 (/entry/pokes/crc32); "
                             "the file is damaged and was not compressed: restore it from a copy or "
                             "acquire again"));
      }
    };
    std::vector<std::pair<h5::Dataset, h5::Dataset>> data;  // (from, to), crc32 column order
    if (h.full_frames) data.emplace_back(src_pokes.OpenDataset("data"), dst_pokes.OpenDataset("data"));
    for (const std::string& name : names) {
      data.emplace_back(src_channels.OpenGroup(name).OpenDataset("data"),
                        dst_channels.OpenGroup(name).OpenDataset("data"));
    }
    const h5::Dataset src_applied = src_pokes.OpenDataset("applied_command");
    h5::Dataset dst_applied = dst_pokes.OpenDataset("applied_command");
    h5::Dataset dst_crc = dst_pokes.OpenDataset("crc32");
    h5::Dataset dst_time = dst_pokes.OpenDataset("utc_time");
    const std::vector<std::string> times = src_pokes.OpenDataset("utc_time").ReadFixedStrings();
    for (std::uint64_t p = 0; p < planned; ++p) {
      for (size_t d = 0; d < data.size(); ++d) {
        const size_t column = h.full_frames ? d : d + 1;
        check(CopyFrames(data[d].first, data[d].second, p), p, column, data[d].first);
      }
      const std::vector<double> applied = src_applied.ReadSlice<double>(p);
      dst_applied.WriteSlice(p, applied.data());
      dst_crc.WriteSlice(p, crc.data() + p * columns);
      if (p < times.size()) dst_time.WriteStringAt(p, times[p]);
      if (progress) progress({"acquire: compressing", static_cast<long>(p + 1), static_cast<long>(2 * planned), ""});
    }
    const h5::Group src_faults = src.OpenGroup("faults"), dst_faults = dst.OpenGroup("faults");
    const std::int64_t num_faults = src_faults.IntAttribute("num_faults");
    const std::int64_t stored_faults = std::min(num_faults, src_faults.IntAttribute("capacity"));
    for (const char* name : {"poke", "attempt", "recovered"}) {
      const std::vector<std::int64_t> v = src_faults.OpenDataset(name).Read<std::int64_t>();
      h5::Dataset d = dst_faults.OpenDataset(name);
      for (std::int64_t i = 0; i < stored_faults && i < static_cast<std::int64_t>(v.size()); ++i)
        d.WriteSlice(static_cast<std::uint64_t>(i), &v[static_cast<size_t>(i)]);
    }
    for (const char* name : {"kind", "message"}) {
      const std::vector<std::string> v = src_faults.OpenDataset(name).ReadFixedStrings();
      h5::Dataset d = dst_faults.OpenDataset(name);
      for (std::int64_t i = 0; i < stored_faults && i < static_cast<std::int64_t>(v.size()); ++i)
        d.WriteStringAt(static_cast<std::uint64_t>(i), v[static_cast<size_t>(i)]);
    }
    dst_faults.UpdateAttribute("num_faults", num_faults);
    to.Flush();
    // Read back through the filters before the copy replaces the journal.
    for (std::uint64_t p = 0; p < planned; ++p) {
      for (size_t d = 0; d < data.size(); ++d)
        check(StoredCrc(data[d].second, p), p, h.full_frames ? d : d + 1, data[d].second);
      if (progress) progress({"acquire: compressing", static_cast<long>(planned + p + 1), static_cast<long>(2 * planned), ""});
    }
    dst.UpdateAttribute("completed", static_cast<std::int64_t>(planned));
    dst.UpdateAttribute("complete", 1);
  });
  out.compressed = true;
  out.bytes_after = static_cast<double>(std::filesystem::file_size(path));
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

std::vector<RealArray<double>> PokeSetSource::Images(int poke) const {
  NLCS_CHECK(poke >= 0 && static_cast<size_t>(poke) < set_.images.size(), "poke ", poke, " of ",
             set_.images.size());
  return set_.images[static_cast<size_t>(poke)];
}

PokeFileSource::PokeFileSource(const PokeReader& reader, bool allow_incomplete) : reader_(reader) {
  if (!reader.complete() && !allow_incomplete) {
    throw IoError(Concat(reader.path(), ": holds ", reader.num_completed(), " of ",
                         reader.num_planned(), " planned pokes (an unfinished acquisition); "
                         "finish it with nlcs acquire --resume"));
  }
  commands_ = reader.header().commands.topRows(reader.num_completed());
  patterns_ = reader.header().patterns.topRows(reader.num_completed());
}

std::vector<RealArray<double>> PokeFileSource::Images(int poke) const {
  reader_.AppliedCommand(poke);  // the DM did what the plan (commands()) says
  std::vector<RealArray<double>> images;
  for (int c = 0; c < static_cast<int>(reader_.header().channels.size()); ++c)
    images.push_back(reader_.ChannelImage(c, poke));
  return images;
}

PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete) {
  std::vector<int> rows(static_cast<size_t>(reader.num_completed()));
  for (int p = 0; p < reader.num_completed(); ++p) rows[static_cast<size_t>(p)] = p;
  return LoadPokeSet(reader, allow_incomplete, rows);
}

PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete, const std::vector<int>& rows) {
  const PokeFileSource source(reader, allow_incomplete);
  PokeSet set;
  set.pattern = source.pattern();
  set.amplitude = source.amplitude();
  set.commands.resize(static_cast<Eigen::Index>(rows.size()), source.commands().cols());
  set.patterns.resize(static_cast<Eigen::Index>(rows.size()), source.patterns().cols());
  for (size_t i = 0; i < rows.size(); ++i) {
    const int p = rows[i];
    if (p < 0 || p >= source.num_pokes()) {
      throw IoError(Concat(reader.path(), ": poke ", p, " was not acquired (", reader.num_completed(),
                           " of ", reader.num_planned(), " completed)"));
    }
    set.commands.row(static_cast<Eigen::Index>(i)) = source.commands().row(p);
    set.patterns.row(static_cast<Eigen::Index>(i)) = source.patterns().row(p);
    set.images.push_back(source.Images(p));
  }
  return set;
}

}  // namespace nlcs
