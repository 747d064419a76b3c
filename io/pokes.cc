#include "io/pokes.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "core/error.h"
#include "core/files.h"
#include "scene/detector.h"

namespace nlcs {
namespace {

// Fixed string widths of the journal's text arrays (bytes, UTF-8).
constexpr std::uint64_t kTimeWidth = 32;      // "2026-12-16T13:00:00Z" and room to spare
constexpr std::uint64_t kKindWidth = 32;
constexpr std::uint64_t kMessageWidth = 256;  // longer messages are truncated

// Room for faults: enough for every poke to fail a few times.
std::int64_t FaultCapacity(std::int64_t planned) { return 64 + 4 * planned; }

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

void Axes(const h5::Group& g, int nx, int ny, double pitch) {
  g.SetAttribute("signal", "data");
  g.SetAttribute("axes", std::vector<std::string>{".", "y", "x"});
  const std::vector<double> x = Coordinates(nx, pitch), y = Coordinates(ny, pitch);
  g.Write("x", x.data(), {x.size()}, false).SetAttribute("units", "m");
  g.Write("y", y.data(), {y.size()}, false).SetAttribute("units", "m");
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

void WriteFile(const std::string& file, const PokeHeader& h) {
  const std::int64_t planned = h.commands.rows();
  const std::uint64_t np = static_cast<std::uint64_t>(planned);
  const std::uint64_t k = static_cast<std::uint64_t>(h.num_actuators);
  const float nan_f = std::numeric_limits<float>::quiet_NaN();
  const double nan_d = std::numeric_limits<double>::quiet_NaN();

  const h5::File f = h5::File::Create(file);
  const h5::Group entry = CreateNlcsEntry(f, kPokeSchema, kPokeSchemaVersion, h.provenance.nlcs_version);
  entry.SetAttribute("default", "pokes");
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

  const h5::Group pokes = entry.CreateGroup("pokes", "NXdata");
  Axes(pokes, h.detector_nx, h.detector_ny, h.pixel_pitch);
  const h5::Dataset data = pokes.CreatePreallocated<float>(
      "data", {np, static_cast<std::uint64_t>(h.detector_ny), static_cast<std::uint64_t>(h.detector_nx)},
      nan_f, /*write_fill=*/false);
  Sampling(data, "ADU", h.pixel_pitch, "detector");
  data.SetAttribute("description", "mean of frames_per_poke detector frames; only pokes [0, completed) hold data");
  pokes.CreatePreallocated<double>("applied_command", {np, k}, nan_d, true, false).SetAttribute("units", "m");
  pokes.CreateFixedStrings("utc_time", np, kTimeWidth);

  const h5::Group plan = entry.CreateGroup("plan", "NXcollection");
  const std::vector<double> commands = RowMajor(h.commands), patterns = RowMajor(h.patterns);
  plan.Write("commands", commands.data(), {np, k}, false).SetAttribute("units", "m");
  plan.Write("patterns", patterns.data(), {np, k}, false).SetAttribute("units", "1");

  const h5::Group detector = entry.CreateGroup("detector", "NXdetector");
  detector.SetAttribute("pixel_pitch_m", h.pixel_pitch);
  detector.SetAttribute("size", std::vector<std::int64_t>{h.detector_nx, h.detector_ny});
  detector.SetAttribute("bias_adu", h.bias);
  detector.SetAttribute("gain_e_per_adu", h.gain);

  const h5::Group channels = entry.CreateGroup("channels", "NXcollection");
  std::vector<std::string> names;
  for (const ChannelRecord& c : h.channels) names.push_back(c.name);
  channels.SetAttribute("order", names);
  for (const ChannelRecord& c : h.channels) {
    const h5::Group g = channels.CreateGroup(c.name, "NXdata");
    Axes(g, c.roi.size, c.roi.size, c.pitch);
    const std::uint64_t n = static_cast<std::uint64_t>(c.roi.size);
    const h5::Dataset d = g.CreatePreallocated<float>("data", {np, n, n}, nan_f, /*write_fill=*/false);
    Sampling(d, "ADU", c.pitch, "detector");
    WriteChannelAttributes(g, c);
    WriteChannelAttributes(d, c);
  }

  const h5::Group faults = entry.CreateGroup("faults", "NXcollection");
  const std::uint64_t cap = static_cast<std::uint64_t>(FaultCapacity(planned));
  faults.SetAttribute("num_faults", std::int64_t{0});
  faults.SetAttribute("capacity", static_cast<std::int64_t>(cap));
  faults.CreatePreallocated<std::int64_t>("poke", {cap}, -1, true, false);
  faults.CreatePreallocated<std::int64_t>("attempt", {cap}, -1, true, false);
  faults.CreatePreallocated<std::int64_t>("recovered", {cap}, -1, true, false);
  faults.CreateFixedStrings("kind", cap, kKindWidth);
  faults.CreateFixedStrings("message", cap, kMessageWidth);

  entry.WriteString("scene", h.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, h.provenance);
  f.Flush();
}

// Opens the journal. HDF5 locks a file while it is open (shared for readers,
// exclusive for a writer), so a viewer holding the file, or a reader meeting
// the writer's brief per-poke open, sees a lock error: wait up to 10 s for it
// to go, then explain.
h5::File OpenJournal(const std::string& path, bool write) {
  constexpr int kTries = 200;
  constexpr auto kWait = std::chrono::milliseconds(50);
  for (int attempt = 1;; ++attempt) {
    try {
      return write ? h5::File::OpenReadWrite(path) : h5::File::OpenReadOnly(path);
    } catch (const IoError& e) {
      const bool locked = std::string(e.what()).find("lock") != std::string::npos;
      if (!locked) throw;
      if (attempt >= kTries) {
        throw IoError(Concat(path, ": another program keeps the file open (", e.what(),
                             "); close it (h5py, HDFView, ...)",
                             write ? " and rerun with --resume" : " and retry"));
      }
      std::this_thread::sleep_for(kWait);
    }
  }
}

void CheckSchema(const h5::File& f, const std::string& path) {
  CheckNlcsSchema(f, path, kPokeSchema, kPokeSchemaVersion, "poke file", "make one with nlcs acquire");
}

}  // namespace

// ------------------------------------------------------------------ writer

PokeWriter::PokeWriter(std::string path) : path_(std::move(path)) {}

PokeWriter PokeWriter::Create(const std::string& path, const PokeHeader& header) {
  if (std::filesystem::exists(path)) {
    throw IoError(Concat(path, ": already exists; nlcs will not overwrite it (finish it with "
                         "--resume, or choose another name)"));
  }
  CheckHeader(path, header);
  AtomicFile file(OutputTarget{path, false, {}, "poke file"});
  WriteFile(file.temporary_path(), header);
  file.CommitNew();  // a file that appeared meanwhile is never replaced
  PokeWriter w(path);
  w.planned_ = static_cast<int>(header.commands.rows());
  w.completed_ = 0;
  return w;
}

PokeWriter PokeWriter::Resume(const std::string& path, const Eigen::MatrixXd& expected_commands) {
  const PokeReader reader(path);
  if (reader.complete()) {
    throw IoError(Concat(path, ": already complete (", reader.num_planned(),
                         " pokes); nothing to resume"));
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
  return w;
}

int PokeWriter::num_planned() const { return planned_; }
int PokeWriter::num_completed() const { return completed_; }

void PokeWriter::Append(const std::vector<float>& mean_adu, const Eigen::VectorXd& applied_command,
                        const std::string& utc_time) {
  NLCS_CHECK(completed_ < planned_, "Append beyond the plan: ", completed_, " of ", planned_);
  const int p = completed_;
  for (float v : mean_adu) {
    if (!std::isfinite(v)) {
      throw InvalidArgument(Concat(path_, ": poke ", p, ": the frame holds a non-finite value; "
                                   "it was not stored"));
    }
  }
  if (!applied_command.allFinite()) {
    throw InvalidArgument(Concat(path_, ": poke ", p, ": the DM command holds a non-finite value"));
  }
  const h5::File f = OpenJournal(path_, true);
  const h5::Group entry = f.OpenGroup("entry");
  const h5::Group pokes = entry.OpenGroup("pokes");
  h5::Dataset data = pokes.OpenDataset("data");
  const h5::Dims shape = data.Shape();
  NLCS_CHECK(shape.size() == 3 && mean_adu.size() == shape[1] * shape[2], "frame of ", mean_adu.size(),
             " pixels for a ", shape.size() == 3 ? shape[1] : 0, "x", shape.size() == 3 ? shape[2] : 0,
             " detector");
  const int nx = static_cast<int>(shape[2]);
  h5::Dataset applied = pokes.OpenDataset("applied_command");
  NLCS_CHECK(applied.Shape().size() == 2 && applied.Shape()[1] == static_cast<std::uint64_t>(applied_command.size()),
             "applied command of ", applied_command.size(), " actuators");
  const std::uint64_t index = static_cast<std::uint64_t>(p);
  data.WriteSlice(index, mean_adu.data());
  applied.WriteSlice(index, applied_command.data());
  pokes.OpenDataset("utc_time").WriteStringAt(index, utc_time);

  const h5::Group channels = entry.OpenGroup("channels");
  for (const std::string& name : channels.StringsAttribute("order")) {
    h5::Dataset d = channels.OpenGroup(name).OpenDataset("data");
    const std::vector<double> roi_attr = d.DoublesAttribute("roi");
    const int x0 = static_cast<int>(roi_attr[0]), y0 = static_cast<int>(roi_attr[1]),
              size = static_cast<int>(roi_attr[2]);
    std::vector<float> roi(static_cast<size_t>(size) * size);
    for (int i = 0; i < size; ++i)
      for (int j = 0; j < size; ++j)
        roi[static_cast<size_t>(i) * size + j] = mean_adu[static_cast<size_t>(y0 + i) * nx + x0 + j];
    d.WriteSlice(index, roi.data());
  }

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
  completed_ = p + 1;
}

void PokeWriter::RecordFault(const PokeFault& fault) {
  const h5::File f = OpenJournal(path_, true);
  const h5::Group faults = f.OpenGroup("entry").OpenGroup("faults");
  const std::int64_t n = faults.IntAttribute("num_faults");
  if (n < faults.IntAttribute("capacity")) {
    const std::uint64_t i = static_cast<std::uint64_t>(n);
    const std::int64_t poke = fault.poke, attempt = fault.attempt, recovered = fault.recovered ? 1 : 0;
    faults.OpenDataset("poke").WriteSlice(i, &poke);
    faults.OpenDataset("attempt").WriteSlice(i, &attempt);
    faults.OpenDataset("recovered").WriteSlice(i, &recovered);
    faults.OpenDataset("kind").WriteStringAt(i, fault.kind);
    faults.OpenDataset("message").WriteStringAt(i, fault.message);
    f.Flush();
  }
  faults.UpdateAttribute("num_faults", n + 1);
  f.Flush();
}

// ------------------------------------------------------------------ reader

PokeReader::PokeReader(const std::string& path) : path_(path) {
  const h5::File f = OpenJournal(path, false);
  CheckSchema(f, path);
  const h5::Group entry = f.OpenGroup("entry");
  PokeHeader& h = header_;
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
  const h5::Dataset data = pokes.OpenDataset("data");
  data.StringAttribute("units");
  data.StringAttribute("plane");
  h.pixel_pitch = data.DoubleAttribute("pitch_m");
  if (!(h.pixel_pitch > 0.0) || !std::isfinite(h.pixel_pitch)) {
    throw IoError(Concat(data.Where(), ": attribute pitch_m = ", h.pixel_pitch, ": must be finite and > 0"));
  }
  const h5::Dims shape = data.Shape();
  if (shape.size() != 3 || static_cast<std::int64_t>(shape[0]) != planned) {
    throw IoError(Concat(data.Where(), ": expected ", planned, " pokes of ny x nx"));
  }
  h.detector_ny = static_cast<int>(shape[1]);
  h.detector_nx = static_cast<int>(shape[2]);
  const h5::Dims applied_shape = pokes.OpenDataset("applied_command").Shape();
  if (applied_shape != h5::Dims{static_cast<std::uint64_t>(planned), static_cast<std::uint64_t>(h.num_actuators)}) {
    throw IoError(Concat(path, ":/entry/pokes/applied_command: expected ", planned, " x ",
                         h.num_actuators));
  }
  pokes.OpenDataset("utc_time");
  const h5::Group detector = entry.OpenGroup("detector");
  h.bias = detector.DoubleAttribute("bias_adu");
  h.gain = detector.DoubleAttribute("gain_e_per_adu");

  const h5::Group channels = entry.OpenGroup("channels");
  for (const std::string& name : channels.StringsAttribute("order")) {
    const h5::Dataset d = channels.OpenGroup(name).OpenDataset("data");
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
    c.roi = {static_cast<int>(roi[0]), static_cast<int>(roi[1]), static_cast<int>(roi[2])};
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
  const std::vector<double> adu = d.ReadSlice<double>(static_cast<std::uint64_t>(poke));
  RealArray<double> image(c.roi.size, c.roi.size);
  for (Eigen::Index k = 0; k < image.size(); ++k) {
    if (!std::isfinite(adu[k])) {
      throw IoError(Concat(d.Where(), ": poke ", poke, " holds a non-finite value although it is "
                           "counted as completed; the file is damaged"));
    }
    image.data()[k] = AduToElectrons(adu[k], header_.bias, header_.gain);
  }
  return image;
}

Eigen::VectorXd PokeReader::AppliedCommand(int poke) const {
  if (poke < 0 || poke >= completed_) {
    throw IoError(Concat(path_, ": poke ", poke, " was not acquired (", completed_, " of ",
                         num_planned(), " completed)"));
  }
  const h5::File f = OpenJournal(path_, false);
  const std::vector<double> v = f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("applied_command")
                                    .ReadSlice<double>(static_cast<std::uint64_t>(poke));
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

std::vector<float> PokeReader::MeanFrame(int poke) const {
  if (poke < 0 || poke >= completed_) {
    throw IoError(Concat(path_, ": poke ", poke, " was not acquired (", completed_, " of ",
                         num_planned(), " completed)"));
  }
  const h5::File f = OpenJournal(path_, false);
  return f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("data").ReadSlice<float>(
      static_cast<std::uint64_t>(poke));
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
  std::vector<PokeFault> out;
  for (std::int64_t i = 0; i < n && i < static_cast<std::int64_t>(poke.size()); ++i) {
    const size_t k = static_cast<size_t>(i);
    out.push_back({static_cast<int>(poke[k]), static_cast<int>(attempt[k]), kind[k], message[k],
                   recovered[k] == 1});
  }
  return out;
}

PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete) {
  if (!reader.complete() && !allow_incomplete) {
    throw IoError(Concat(reader.path(), ": holds ", reader.num_completed(), " of ",
                         reader.num_planned(), " planned pokes (an unfinished acquisition); "
                         "finish it with nlcs acquire --resume"));
  }
  const PokeHeader& h = reader.header();
  const int n = reader.num_completed();
  PokeSet set;
  set.pattern = h.pattern;
  set.amplitude = h.amplitude;
  set.commands = h.commands.topRows(n);
  set.patterns = h.patterns.topRows(n);
  for (int p = 0; p < n; ++p) {
    std::vector<RealArray<double>> images;
    for (int c = 0; c < static_cast<int>(h.channels.size()); ++c) images.push_back(reader.ChannelImage(c, p));
    set.images.push_back(std::move(images));
  }
  return set;
}

}  // namespace nlcs
