#include "io/dataset.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "core/error.h"
#include "scene/parse.h"
#include "scene/detector.h"

namespace nlcs {
namespace {

std::vector<double> Coordinates(int n, double pitch) {
  std::vector<double> c(n);
  for (int i = 0; i < n; ++i) c[i] = (i - n / 2) * pitch;
  return c;
}

// Sampling attributes every array carries (STYLE.md habit 3).
void Sampling(const h5::Object& o, const char* units, double pitch, const char* plane) {
  o.SetAttribute("units", units);
  o.SetAttribute("pitch_m", pitch);
  o.SetAttribute("plane", plane);
}

// The NXdata axes of `g`'s signal `data`: x and y pixel-centre coordinates,
// attached to the signal's last two dimensions as dimension scales.
void Axes(const h5::Group& g, const h5::Dataset& data, int nx, int ny, double pitch, bool framed) {
  g.SetAttribute("signal", "data");
  g.SetAttribute("axes", framed ? std::vector<std::string>{".", "y", "x"}
                                : std::vector<std::string>{"y", "x"});
  const std::vector<double> x = Coordinates(nx, pitch), y = Coordinates(ny, pitch);
  const h5::Dataset xd = g.Write("x", x.data(), {x.size()}, false);
  const h5::Dataset yd = g.Write("y", y.data(), {y.size()}, false);
  xd.SetAttribute("units", "m");
  yd.SetAttribute("units", "m");
  const unsigned first = framed ? 1 : 0;
  data.AttachScale(yd, first);
  data.AttachScale(xd, first + 1);
}

// A reader never hands on a NaN or an infinity: the file is refused instead.
// `what` names the part read ("frame 3"), `items` what it holds ("pixels").
void RequireFiniteValues(const double* v, Eigen::Index n, const h5::Dataset& d, const std::string& what,
                         const char* items = "values") {
  for (Eigen::Index k = 0; k < n; ++k) {
    if (!std::isfinite(v[k])) {
      throw IoError(Concat(d.Where(), ": ", what, " holds NaN or infinite ", items, "; the file is damaged"));
    }
  }
}

}  // namespace

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

void WriteProvenance(const h5::Group& parent, const Provenance& provenance) {
  const h5::Group prov = parent.CreateGroup("provenance", "NXnote");
  prov.SetAttribute("nlcs_version", provenance.nlcs_version);
  prov.SetAttribute("git_commit", provenance.git_commit);
  prov.SetAttribute("command_line", provenance.command_line);
  prov.SetAttribute("utc_time", provenance.utc_time);
  std::vector<std::string> names;
  for (const auto& [name, seed] : provenance.seeds) {
    prov.SetAttribute("seed." + name, seed);
    names.push_back(name);
  }
  // HDF5 refuses an empty string array: no seeds, no list.
  if (!names.empty()) prov.SetAttribute("seed_names", names);
}

Provenance ReadProvenance(const h5::Group& parent) {
  const h5::Group prov = parent.OpenGroup("provenance");
  Provenance p;
  p.nlcs_version = prov.StringAttribute("nlcs_version");
  p.git_commit = prov.StringAttribute("git_commit");
  p.utc_time = prov.StringAttribute("utc_time");
  p.command_line = prov.StringAttribute("command_line");
  if (prov.HasAttribute("seed_names")) {
    for (const std::string& name : prov.StringsAttribute("seed_names")) {
      p.seeds.emplace_back(name, prov.IntAttribute("seed." + name));
    }
  }
  return p;
}

h5::Group CreateNlcsEntry(const h5::File& file, const std::string& schema, std::int64_t version,
                          const std::string& nlcs_version) {
  file.SetAttribute("NX_class", "NXroot");
  file.SetAttribute("default", "entry");
  file.SetAttribute("nlcs_schema", schema);
  file.SetAttribute("nlcs_schema_version", version);
  file.SetAttribute("creator", "nlcs " + nlcs_version);
  return file.CreateGroup("entry", "NXentry");
}

void CheckNlcsSchema(const h5::File& file, const std::string& path, const std::string& schema,
                     std::int64_t version, const std::string& what, const std::string& hint) {
  if (!file.HasAttribute("nlcs_schema") || file.StringAttribute("nlcs_schema") != schema) {
    throw IoError(Concat(path, ":/: not an nlcs ", what, " (attribute nlcs_schema != \"", schema,
                         "\")", hint.empty() ? "" : "; ", hint));
  }
  const std::int64_t found = file.IntAttribute("nlcs_schema_version");
  if (found != version) {
    throw IoError(Concat(path, ":/: schema version ", found, ", this nlcs reads version ", version));
  }
}

double SceneMaxAdu(const std::string& scene_toml, const std::string& where) {
  try {
    return ParseSceneText(scene_toml, where, {}, ".", RoiRule::kReport).detector.MaxAdu();
  } catch (const InputError& e) {
    throw IoError(Concat(where,
                         ": the stored scene does not parse, so the detector's ADC range is "
                         "unknown (",
                         OneLine(e.what()), ")"));
  }
}

void CheckFinite(const std::vector<double>& values, int nx, const std::string& where,
                 const std::string& what, const std::string& units) {
  for (size_t k = 0; k < values.size(); ++k) {
    if (std::isfinite(values[k])) continue;
    const size_t x = nx > 0 ? k % static_cast<size_t>(nx) : k,
                 y = nx > 0 ? k / static_cast<size_t>(nx) : 0;
    throw IoError(Concat(where, ": ", what, ": the value at (x ", x, ", y ", y, ") is ", values[k],
                         units.empty() ? "" : " ", units,
                         "; the file is damaged: restore it from a "
                         "copy or make it again"));
  }
}

void CheckAduImage(const std::vector<double>& values, int nx, double max_adu,
                   const std::string& where, const std::string& what) {
  for (size_t k = 0; k < values.size(); ++k) {
    const double v = values[k];
    const bool finite = std::isfinite(v);
    if (finite && (max_adu <= 0.0 || (v >= 0.0 && v <= max_adu))) continue;
    const size_t x = nx > 0 ? k % static_cast<size_t>(nx) : k,
                 y = nx > 0 ? k / static_cast<size_t>(nx) : 0;
    throw IoError(Concat(where, ": ", what, ": pixel (x ", x, ", y ", y, ") ",
                         finite ? Concat("= ", v, " ADU is outside the detector's range [0, ", max_adu, "]")
                                : Concat("is ", v, ", not a finite ADU value"),
                         "; the file is damaged: restore it from a copy or make it again"));
  }
}

std::vector<ChannelRecord> ChannelRecords(const SensorLayout& layout, double pixel_pitch) {
  std::vector<ChannelRecord> out;
  for (const ChannelLayout& c : layout.channels) {
    const Abcd& m = c.optics.matrix;
    out.push_back({c.name, RegimeName(c.optics.regime), c.reduced_length, c.physical_length,
                   c.optics.z_eff, c.optics.scale, c.optics.fraunhofer_distance,
                   {m.a, m.b, m.c, m.d}, c.roi, pixel_pitch, c.flux_fraction});
  }
  return out;
}

// ------------------------------------------------------------------ writer

RunWriter::RunWriter(const OutputTarget& target, const RunHeader& header)
    : output_(target), header_(header) {
  if (!(header_.max_adu > 0.0))
    header_.max_adu = SceneMaxAdu(header_.scene_toml, target.path + ":/entry/scene");
  try {
    WriteHeader(target.path);
  } catch (...) {
    Discard();
    throw;
  }
}

void RunWriter::WriteHeader(const std::string& name) {
  const RunHeader& header = header_;
  file_.emplace(h5::File::Create(output_.temporary_path(), name));
  const h5::File& f = *file_;
  const h5::Group entry = CreateNlcsEntry(f, kRunSchema, kRunSchemaVersion, header.provenance.nlcs_version);
  entry.SetAttribute("default", "frames");
  entry.SetAttribute("title", header.scene_name);

  const h5::Group frames = entry.CreateGroup("frames", "NXdata");
  const h5::Dims frame_shape = {static_cast<std::uint64_t>(header.detector_ny),
                                static_cast<std::uint64_t>(header.detector_nx)};
  frames_ = header.noiseless ? frames.CreateFrames<float>("data", frame_shape)
                             : frames.CreateFrames<std::uint16_t>("data", frame_shape);
  Axes(frames, *frames_, header.detector_nx, header.detector_ny, header.pixel_pitch, true);
  Sampling(*frames_, "ADU", header.pixel_pitch, "detector");
  frames_->SetAttribute("noiseless", static_cast<std::int64_t>(header.noiseless));

  const h5::Group detector = entry.CreateGroup("detector", "NXdetector");
  detector.SetAttribute("pixel_pitch_m", header.pixel_pitch);
  detector.SetAttribute("size", std::vector<std::int64_t>{header.detector_nx, header.detector_ny});
  detector.SetAttribute("bias_adu", header.bias);
  detector.SetAttribute("gain_e_per_adu", header.gain);
  detector.SetAttribute("max_adu", header.max_adu);

  const h5::Group channels = entry.CreateGroup("channels", "NXcollection");
  channels.SetAttribute("order", [&] {
    std::vector<std::string> names;
    for (const ChannelRecord& c : header.channels) names.push_back(c.name);
    return names;
  }());
  for (const ChannelRecord& c : header.channels) {
    const h5::Group g = channels.CreateGroup(c.name, "NXdata");
    const std::uint64_t n = static_cast<std::uint64_t>(c.roi.size);
    h5::Dataset d = g.CreateFrames<float>("data", {n, n});
    Axes(g, d, c.roi.size, c.roi.size, c.pitch, true);
    Sampling(d, "ADU", c.pitch, "detector");
    d.SetAttribute("z_m", c.z);
    for (const h5::Object* o : {static_cast<const h5::Object*>(&g), static_cast<const h5::Object*>(&d)}) {
      o->SetAttribute("z_m", c.z);
      o->SetAttribute("physical_length_m", c.physical_length);
      o->SetAttribute("regime", c.regime);
      o->SetAttribute("abcd", c.abcd);
      o->SetAttribute("roi", std::vector<std::int64_t>{c.roi.x, c.roi.y, c.roi.size});
      o->SetAttribute("flux_fraction", c.flux_fraction);
      o->SetAttribute("fraunhofer_distance_m", c.fraunhofer_distance);
      if (c.z_eff) o->SetAttribute("z_eff_m", *c.z_eff);
      if (c.scale) o->SetAttribute("S", *c.scale);
    }
    channel_data_.push_back(d);
  }

  const h5::Group truth = entry.CreateGroup("truth", "NXcollection");
  truth.SetAttribute("description", "simulation truth, kept apart from the measurements");
  const std::uint64_t np = static_cast<std::uint64_t>(header.pupil_grid.nx);
  phase_ = truth.CreateFrames<double>("pupil_phase", {np, np});
  Sampling(*phase_, "rad", header.pupil_grid.dx, "pupil");
  phase_->SetAttribute("z_m", 0.0);

  entry.WriteString("scene", header.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, header.provenance);
}

void RunWriter::Discard() noexcept {
  frames_.reset();
  phase_.reset();
  channel_data_.clear();
  if (file_) file_->Discard();  // before output_ removes the temporary
  file_.reset();
}

RunWriter::~RunWriter() {
  if (!committed_) Discard();
}

void RunWriter::WriteTruth(const RealArray<double>& pupil_amplitude,
                           const std::vector<double>& dm_command,
                           const RealArray<double>& dm_surface) {
  NLCS_CHECK(!committed_ && file_, "WriteTruth after Commit");
  const h5::Group truth = file_->OpenGroup("entry").OpenGroup("truth");
  const Grid& g = header_.pupil_grid;
  const h5::Dims shape = {static_cast<std::uint64_t>(g.ny), static_cast<std::uint64_t>(g.nx)};
  Sampling(truth.Write("pupil_amplitude", pupil_amplitude.data(), shape), "1", g.dx, "pupil");
  truth.Write("dm_command", dm_command.data(), {dm_command.size()}, false)
      .SetAttribute("units", "m");
  Sampling(truth.Write("dm_surface", dm_surface.data(), shape), "m", g.dx, "pupil");
}

void RunWriter::Append(const RunFrame& frame) {
  NLCS_CHECK(!committed_ && file_, "Append after Commit");
  const int nx = header_.detector_nx;
  const size_t pixels = static_cast<size_t>(nx) * header_.detector_ny;
  std::vector<float> as_float;
  if (header_.noiseless) {
    NLCS_CHECK(frame.adu_noiseless.size() == pixels, "noiseless frame size");
    frames_->Append(frame.adu_noiseless.data());
    as_float = frame.adu_noiseless;
  } else {
    NLCS_CHECK(frame.adu.size() == pixels, "frame size");
    frames_->Append(frame.adu.data());
    as_float.assign(frame.adu.begin(), frame.adu.end());
  }
  for (size_t c = 0; c < header_.channels.size(); ++c) {
    const Roi& r = header_.channels[c].roi;
    std::vector<float> roi(static_cast<size_t>(r.size) * r.size);
    CutRoi(as_float.data(), nx, header_.detector_ny, r, roi.data());
    channel_data_[c].Append(roi.data());
  }
  NLCS_CHECK(frame.pupil_phase.rows() == header_.pupil_grid.ny, "truth phase shape");
  phase_->Append(frame.pupil_phase.data());
  ++num_frames_;
}

void RunWriter::Commit() {
  NLCS_CHECK(!committed_ && file_, "Commit twice");
  file_->OpenGroup("entry").SetAttribute("num_frames", num_frames_);
  frames_.reset();
  phase_.reset();
  channel_data_.clear();
  file_->Flush();  // a full disk shows here (the destructor then discards the file)
  file_->Close();  // before the file gets its final name
  file_.reset();
  output_.Commit();
  committed_ = true;
}

// ------------------------------------------------------------------ reader

RunReader::RunReader(const std::string& path) : path_(path), file_(h5::File::OpenReadOnly(path)) {
  CheckNlcsSchema(file_, path, kRunSchema, kRunSchemaVersion, "run dataset");
  const h5::Group entry = file_.OpenGroup("entry");
  header_.scene_name = entry.StringAttribute("title");
  num_frames_ = static_cast<int>(entry.IntAttribute("num_frames"));
  header_.scene_toml = entry.OpenDataset("scene").ReadString();

  const h5::Group frames = entry.OpenGroup("frames");
  const h5::Dataset data = frames.OpenDataset("data");
  header_.pixel_pitch = data.DoubleAttribute("pitch_m");
  data.StringAttribute("units");
  header_.noiseless = data.IntAttribute("noiseless") != 0;
  const h5::Dims shape = data.Shape();
  if (shape.size() != 3 || static_cast<int>(shape[0]) != num_frames_) {
    throw IoError(Concat(data.Where(), ": expected ", num_frames_, " frames of ny x nx"));
  }
  header_.detector_ny = static_cast<int>(shape[1]);
  header_.detector_nx = static_cast<int>(shape[2]);
  const h5::Group detector = entry.OpenGroup("detector");
  header_.bias = detector.DoubleAttribute("bias_adu");
  header_.gain = detector.DoubleAttribute("gain_e_per_adu");
  // Files written before max_adu was stored: the scene's bit depth.
  header_.max_adu = detector.HasAttribute("max_adu")
                        ? detector.DoubleAttribute("max_adu")
                        : SceneMaxAdu(header_.scene_toml, path + ":/entry/scene");
  if (!(header_.max_adu > 0.0) || !std::isfinite(header_.max_adu)) {
    throw IoError(Concat(detector.Where(), ": attribute max_adu = ", header_.max_adu,
                         ": must be finite and > 0; the file is damaged"));
  }
  if (!std::isfinite(header_.bias) || !std::isfinite(header_.gain) || !(header_.gain > 0.0)) {
    throw IoError(Concat(detector.Where(), ": bias_adu = ", header_.bias, ", gain_e_per_adu = ", header_.gain,
                         ": must be finite, the gain > 0; the file is damaged"));
  }

  const h5::Group channels = entry.OpenGroup("channels");
  // The layout's channel order (HDF5 itself lists children by name).
  const std::vector<std::string> children = channels.StringsAttribute("order");
  for (const std::string& name : children) {
    const h5::Group g = channels.OpenGroup(name);
    const h5::Dataset d = g.OpenDataset("data");
    ChannelRecord c;
    c.name = name;
    c.pitch = d.DoubleAttribute("pitch_m");
    if (!(c.pitch > 0.0) || !std::isfinite(c.pitch)) {
      throw IoError(Concat(d.Where(), ": attribute pitch_m = ", c.pitch, ": must be finite and > 0"));
    }
    d.StringAttribute("units");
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
    c.flux_fraction = d.DoubleAttribute("flux_fraction");
    c.fraunhofer_distance = d.DoubleAttribute("fraunhofer_distance_m");
    if (d.HasAttribute("z_eff_m")) c.z_eff = d.DoubleAttribute("z_eff_m");
    if (d.HasAttribute("S")) c.scale = d.DoubleAttribute("S");
    const h5::Dims s = d.Shape();
    if (s.size() != 3 || static_cast<int>(s[0]) != num_frames_ || static_cast<int>(s[1]) != c.roi.size ||
        static_cast<int>(s[2]) != c.roi.size) {
      throw IoError(Concat(d.Where(), ": shape does not match ", num_frames_, " frames of the ",
                           c.roi.size, "-pixel ROI"));
    }
    header_.channels.push_back(std::move(c));
  }
  if (header_.channels.empty()) throw IoError(Concat(channels.Where(), ": holds no channel"));

  if (entry.Has("truth")) {
    const h5::Group truth = entry.OpenGroup("truth");
    if (truth.Has("pupil_phase")) {
      const h5::Dataset phase = truth.OpenDataset("pupil_phase");
      const double pitch = phase.DoubleAttribute("pitch_m");
      const h5::Dims s = phase.Shape();
      if (s.size() != 3) throw IoError(Concat(phase.Where(), ": expected frames x n x n"));
      header_.pupil_grid = Grid::Make(static_cast<int>(s[2]), static_cast<int>(s[1]), pitch, pitch,
                                      phase.Where());
      has_truth_ = static_cast<int>(s[0]) == num_frames_;
    }
  }
  header_.provenance = ReadProvenance(entry);
}

RealArray<double> RunReader::ChannelImage(int channel, int frame) const {
  NLCS_CHECK(channel >= 0 && channel < static_cast<int>(header_.channels.size()), "channel ", channel);
  const ChannelRecord& c = header_.channels[channel];
  const h5::Dataset d = file_.OpenGroup("entry").OpenGroup("channels").OpenGroup(c.name).OpenDataset("data");
  const std::vector<double> adu = d.ReadSlice<double>(static_cast<std::uint64_t>(frame));
  CheckAduImage(adu, c.roi.size, header_.max_adu, d.Where(), Concat("frame ", frame));
  RealArray<double> image(c.roi.size, c.roi.size);
  for (Eigen::Index k = 0; k < image.size(); ++k) image.data()[k] = AduToElectrons(adu[k], header_.bias, header_.gain);
  RequireFiniteValues(image.data(), image.size(), d, Concat("frame ", frame), "pixels");
  return image;
}

RealArray<double> RunReader::TruthPhase(int frame) const {
  if (!has_truth_) throw IoError(Concat(path_, ":/entry/truth/pupil_phase: the dataset holds no truth"));
  const h5::Dataset d = file_.OpenGroup("entry").OpenGroup("truth").OpenDataset("pupil_phase");
  const std::vector<double> v = d.ReadSlice<double>(static_cast<std::uint64_t>(frame));
  CheckFinite(v, header_.pupil_grid.nx, d.Where(), Concat("frame ", frame), "rad");
  RealArray<double> out(header_.pupil_grid.ny, header_.pupil_grid.nx);
  std::copy(v.begin(), v.end(), out.data());
  RequireFiniteValues(out.data(), out.size(), d, Concat("frame ", frame));
  return out;
}

RealArray<double> RunReader::PupilAmplitude() const {
  const h5::Dataset d = file_.OpenGroup("entry").OpenGroup("truth").OpenDataset("pupil_amplitude");
  const h5::Dims expect = {static_cast<std::uint64_t>(header_.pupil_grid.ny),
                           static_cast<std::uint64_t>(header_.pupil_grid.nx)};
  const std::vector<double> v = d.Read<double>(&expect);
  CheckFinite(v, header_.pupil_grid.nx, d.Where(), "the amplitude", "");
  for (size_t k = 0; k < v.size(); ++k) {
    // A transmission: 0 (opaque) .. 1 (clear); the anti-aliased edge stays inside.
    if (v[k] < 0.0 || v[k] > 1.0) {
      throw IoError(Concat(d.Where(), ": the amplitude at (x ", k % header_.pupil_grid.nx, ", y ",
                           k / header_.pupil_grid.nx, ") = ", v[k],
                           " is outside [0, 1]; the file is "
                           "damaged: restore it from a copy or make it again"));
    }
  }
  RealArray<double> out(header_.pupil_grid.ny, header_.pupil_grid.nx);
  std::copy(v.begin(), v.end(), out.data());
  RequireFiniteValues(out.data(), out.size(), d, "the amplitude");
  return out;
}

}  // namespace nlcs
