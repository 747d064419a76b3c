#include "io/verify.h"

#include <cmath>
#include <functional>
#include <map>
#include <set>

#include "core/error.h"
#include "io/dataset.h"
#include "io/h5.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "io/result.h"

namespace nlcs {
namespace {

class Checker {
 public:
  Checker(std::string path, DataCheck* out) : path_(std::move(path)), out_(out) {}

  void Problem(const std::string& line) {
    // One problem per place: the schema reader and the walk may both meet it.
    const std::string place = line.substr(0, line.find(": "));
    if (!places_.insert(place).second) return;
    ++num_problems_;
    if (num_problems_ < DataCheck::kMaxProblems) {
      out_->problems.push_back(OneLine(line));
    } else if (num_problems_ == DataCheck::kMaxProblems) {
      out_->problems.push_back("");  // replaced by the count in Finish()
    }
  }
  void Finish() {
    if (num_problems_ >= DataCheck::kMaxProblems) {
      out_->problems.back() = Concat(path_, ": ", num_problems_ - DataCheck::kMaxProblems + 1,
                                     " more problem(s) not listed");
    }
  }
  // Runs `step`, recording its IoError (or other input error) as a problem.
  void Try(const std::function<void()>& step) {
    try {
      step();
    } catch (const InputError& e) {
      Problem(e.what());
    }
  }

  // Datasets whose axis 0 counts pokes: only rows [0, limit) hold data.
  void LimitRows(const std::string& hdf5_path, std::uint64_t limit) {
    row_limit_[hdf5_path] = limit;
  }
  // Datasets another check has read (and reported on): the walk only counts
  // them; `crc` when nlcs verified their CRC-32s.
  void Skip(const std::string& hdf5_path, bool crc = false) { skip_[hdf5_path] = crc; }
  void SetAduRange(double max_adu) { max_adu_ = max_adu; }

  void Walk(const h5::Group& group) {
    for (const std::string& name : group.Children()) {
      switch (group.ChildKind(name)) {
        case h5::Group::Kind::kGroup:
          Try([&] { Walk(group.OpenGroup(name)); });
          break;
        case h5::Group::Kind::kDataset:
          Try([&] { CheckDataset(group.OpenDataset(name)); });
          break;
        case h5::Group::Kind::kOther:
          break;
      }
    }
  }

 private:
  void CheckDataset(const h5::Dataset& d) {
    ++out_->datasets;
    const auto skip = skip_.find(d.path());
    if (d.HasChecksum() || (skip != skip_.end() && skip->second)) ++out_->checksummed;
    const h5::Dims shape = d.Shape();
    const auto limit = row_limit_.find(d.path());
    const std::uint64_t rows =
        shape.empty() ? 1
                      : std::min<std::uint64_t>(
                            shape[0], limit == row_limit_.end() ? shape[0] : limit->second);
    if (skip != skip_.end()) {
      std::uint64_t per_row = 1;
      for (size_t i = 1; i < shape.size(); ++i) per_row *= shape[i];
      out_->values += rows * per_row;
      return;
    }
    if (d.IsString()) {
      if (shape.empty()) {
        d.ReadString();
      } else if (rows > 0) {
        d.ReadFixedStrings();
      }
      return;
    }
    d.ElementType();  // numeric, or an IoError saying it is not
    const bool adu = d.HasAttribute("units") && d.StringAttribute("units") == "ADU";
    // Rank >= 2: one entry of axis 0 at a time (bounded memory, and only the rows that hold data).
    const bool sliced = shape.size() >= 2 || limit != row_limit_.end();
    std::uint64_t bad = 0, first_row = 0, first_index = 0;
    double first_value = 0.0;
    for (std::uint64_t row = 0; row < (sliced ? rows : 1); ++row) {
      const std::vector<double> v = sliced ? d.ReadSlice<double>(row) : d.Read<double>();
      out_->values += v.size();
      for (size_t k = 0; k < v.size(); ++k) {
        const bool ok =
            std::isfinite(v[k]) && (!adu || max_adu_ <= 0.0 || (v[k] >= 0.0 && v[k] <= max_adu_));
        if (ok) continue;
        if (bad++ == 0) {
          first_row = row;
          first_index = k;
          first_value = v[k];
        }
      }
    }
    if (bad > 0) {
      Problem(Concat(d.Where(), ": ", bad, " value(s) ",
                     adu ? Concat("not finite or outside the "
                                  "detector's range [0, ",
                                  max_adu_, "] ADU")
                         : std::string("not finite"),
                     " (first ", first_value, " at ",
                     sliced ? Concat("entry ", first_row, ", ") : "", "element ", first_index,
                     "); the file is damaged: restore it from a copy or make it again"));
    }
  }

  std::string path_;
  DataCheck* out_;
  int num_problems_ = 0;
  double max_adu_ = 0.0;
  std::map<std::string, std::uint64_t> row_limit_;
  std::map<std::string, bool> skip_;
  std::set<std::string> places_;
};

void CheckRun(const std::string& path, Checker& c, DataCheck* out) {
  const RunReader run(path);
  const RunHeader& h = run.header();
  out->max_adu = h.max_adu;
  c.SetAduRange(h.max_adu);
  // The reader's own checks, image by image (the walk then reads the frames and the rest).
  for (int k = 0; k < run.num_frames(); ++k) {
    for (int ch = 0; ch < static_cast<int>(h.channels.size()); ++ch) {
      c.Try([&] { run.ChannelImage(ch, k); });
    }
    if (run.has_truth()) c.Try([&] { run.TruthPhase(k); });
  }
  if (run.has_truth()) c.Try([&] { run.PupilAmplitude(); });
  for (const ChannelRecord& ch : h.channels) c.Skip("/entry/channels/" + ch.name + "/data");
  if (run.has_truth()) c.Skip("/entry/truth/pupil_phase");
}

void CheckPokes(const std::string& path, Checker& c, DataCheck* out) {
  // Rows beyond `completed` were never written: set before anything can fail.
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    const h5::Group entry = f.OpenGroup("entry");
    const std::uint64_t completed =
        static_cast<std::uint64_t>(std::max<std::int64_t>(0, entry.IntAttribute("completed")));
    for (const char* d : {"/entry/pokes/data", "/entry/pokes/applied_command", "/entry/pokes/crc32",
                          "/entry/pokes/utc_time"}) {
      c.LimitRows(d, completed);
    }
    const h5::Group channels = entry.OpenGroup("channels");
    for (const std::string& name : channels.Children())
      c.LimitRows("/entry/channels/" + name + "/data", completed);
  }
  const PokeReader reader(path);
  const PokeHeader& h = reader.header();
  out->max_adu = h.max_adu;
  c.SetAduRange(h.max_adu);
  const int n = reader.num_completed();
  for (int p = 0; p < n; ++p) {
    if (reader.has_full_frames()) c.Try([&] { reader.MeanFrame(p); });
    c.Try([&] { reader.AppliedCommand(p); });
    for (int ch = 0; ch < static_cast<int>(h.channels.size()); ++ch) {
      c.Try([&] { reader.ChannelImage(ch, p); });
    }
  }
  c.Try([&] { reader.Faults(); });
  // Read above with their CRC-32s (when the file has them); the walk reads the rest.
  bool crc = false;
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    crc = f.OpenGroup("entry").OpenGroup("pokes").Has("crc32");
  }
  c.Skip("/entry/pokes/data", crc);
  for (const ChannelRecord& ch : h.channels) c.Skip("/entry/channels/" + ch.name + "/data", crc);
  c.Skip("/entry/pokes/applied_command");
}

}  // namespace

DataCheck CheckFileData(const std::string& path) {
  DataCheck out;
  const h5::File f = h5::File::OpenReadOnly(path);
  if (!f.HasAttribute("nlcs_schema")) {
    throw IoError(Concat(path,
                         ":/: not an nlcs file (no attribute nlcs_schema); nlcs info reads the "
                         "files nlcs writes"));
  }
  out.schema = f.StringAttribute("nlcs_schema");
  // The versions each schema's reader takes (nlcs.loop's reader is control/telemetry.h, above io/).
  const std::map<std::string, std::pair<std::int64_t, std::int64_t>> versions = {
      {kRunSchema, {kRunSchemaVersion, kRunSchemaVersion}}, {kPokeSchema, {1, kPokeSchemaVersion}},
      {kImatSchema, {kImatSchemaVersion, kImatSchemaVersion}},
      {kResultSchema, {kResultSchemaVersion, kResultSchemaVersion}}, {"nlcs.loop", {1, 1}}};
  const auto known = versions.find(out.schema);
  if (known == versions.end()) {
    throw IoError(Concat(path, ":/: nlcs_schema \"", out.schema, "\" is not one this nlcs reads (",
                         kRunSchema, ", ", kPokeSchema, ", ", kImatSchema, ", ", kResultSchema,
                         ", nlcs.loop); a newer nlcs may have written it"));
  }
  if (!f.HasAttribute("nlcs_schema_version")) {
    throw IoError(Concat(path, ":/: ", out.schema,
                         " file without the attribute nlcs_schema_version; the file is damaged: make "
                         "it again"));
  }
  out.schema_version = f.IntAttribute("nlcs_schema_version");
  if (out.schema_version < known->second.first || out.schema_version > known->second.second) {
    throw IoError(Concat(path, ":/: ", out.schema, " schema version ", out.schema_version,
                         ", this nlcs reads version ",
                         known->second.first == known->second.second
                             ? Concat(known->second.first)
                             : Concat(known->second.first, " to ", known->second.second),
                         "; read it with the nlcs that wrote it"));
  }
  Checker c(path, &out);
  if (out.schema == kRunSchema) {
    c.Try([&] { CheckRun(path, c, &out); });
  } else if (out.schema == kPokeSchema) {
    c.Try([&] { CheckPokes(path, c, &out); });
  } else if (out.schema == kImatSchema) {
    c.Try([&] { ReadImat(path); });
  } else if (out.schema == kResultSchema) {
    c.Try([&] { ReadResult(path, false); });
  }
  // The stored scene must parse back (every file nlcs commands write carries
  // one; files made by other programs may leave it empty).
  c.Try([&] {
    const std::string scene = f.OpenGroup("entry").OpenDataset("scene").ReadString();
    if (!scene.empty()) SceneMaxAdu(scene, path + ":/entry/scene");
  });
  c.Try([&] { c.Walk(f); });
  c.Finish();
  return out;
}

}  // namespace nlcs
