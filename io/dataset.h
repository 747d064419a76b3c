// nlcs run datasets (HDF5, schema in docs/hdf5-schema.md): detector frames,
// per-channel ROI images, truth kept apart from measurements, the fully
// resolved scene and provenance. NeXus-style groups (NX_class, NXdata with
// signal/axes) so h5web and silx show the data without nlcs.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/files.h"
#include "io/h5.h"
#include "optics/grid.h"
#include "scene/layout.h"

namespace nlcs {

inline constexpr const char* kRunSchema = "nlcs.run";
inline constexpr std::int64_t kRunSchemaVersion = 1;

struct Provenance {
  std::string nlcs_version;
  std::string git_commit;
  std::string command_line;
  std::string utc_time;  // ISO 8601, e.g. 2026-12-13T08:00:00Z
  std::vector<std::pair<std::string, std::int64_t>> seeds;  // ("turbulence.seed", 1), ...
};

// The current UTC time as ISO 8601.
std::string UtcNow();

// Writes `provenance` as the NXnote group `parent`/provenance (its seeds as
// seed.NAME attributes, listed in seed_names).
void WriteProvenance(const h5::Group& parent, const Provenance& provenance);
// What WriteProvenance wrote.
Provenance ReadProvenance(const h5::Group& parent);

// The root every nlcs file starts with (NX_class NXroot, default "entry",
// nlcs_schema, nlcs_schema_version, creator); returns the new NXentry /entry.
h5::Group CreateNlcsEntry(const h5::File& file, const std::string& schema, std::int64_t version,
                          const std::string& nlcs_version);
// Throws IoError naming `path` unless the file's schema is `schema` at `version`:
// "not an nlcs <what> (...)", then "; <hint>" when one is given.
void CheckNlcsSchema(const h5::File& file, const std::string& path, const std::string& schema,
                     std::int64_t version, const std::string& what, const std::string& hint = "");

// What a dataset says about one channel (from the scene's layout).
struct ChannelRecord {
  std::string name;
  std::string regime;
  double z = 0.0;                // reduced length, m
  double physical_length = 0.0;  // m
  std::optional<double> z_eff;   // m (absent at focus)
  std::optional<double> scale;   // S (absent at focus)
  double fraunhofer_distance = 0.0;  // B, m
  std::vector<double> abcd;      // A, B, C, D
  Roi roi;
  double pitch = 0.0;            // detector pixel pitch, m
  double flux_fraction = 0.0;
};
std::vector<ChannelRecord> ChannelRecords(const SensorLayout& layout, double pixel_pitch);

struct RunHeader {
  std::string scene_name;
  std::string scene_toml;  // fully resolved
  std::vector<ChannelRecord> channels;
  int detector_nx = 0, detector_ny = 0;
  double pixel_pitch = 0.0;
  Grid pupil_grid;
  bool noiseless = false;
  double bias = 0.0, gain = 1.0;  // ADU -> electrons
  // The detector's largest ADU code, 2^bit_depth - 1 (stored as
  // /entry/detector max_adu). 0 when writing: taken from scene_toml's
  // detector.bit_depth. Readers refuse frames outside [0, max_adu].
  double max_adu = 0.0;
  Provenance provenance;
};

// The largest ADU code of the detector in `scene_toml` (a fully resolved
// scene): 2^detector.bit_depth - 1. Throws IoError naming `where` if the
// scene does not parse.
double SceneMaxAdu(const std::string& scene_toml, const std::string& where);

// Throws IoError "<where>: <what> ... value v at pixel (x, y) ..." unless
// every one of the ny x nx row-major `values` is finite and, when
// `max_adu` > 0, within [0, max_adu]: the ADC's range. `what` names the
// image ("frame 3", "poke 7"); the message says the file is damaged.
void CheckAduImage(const std::vector<double>& values, int nx, double max_adu,
                   const std::string& where, const std::string& what);

// Throws IoError "<where>: <what>: the value at (x, y) is nan ..." unless
// every one of the row-major `values` (nx per row) is finite.
void CheckFinite(const std::vector<double>& values, int nx, const std::string& where,
                 const std::string& what, const std::string& units);

struct RunFrame {
  std::vector<std::uint16_t> adu;        // detector frame (noisy), ny * nx
  std::vector<float> adu_noiseless;      // or the expectation (noiseless), ny * nx
  RealArray<double> pupil_phase;         // truth, rad, on the pupil grid
};

// Streams a run to "<path>.tmp.<pid>" and renames it to `path` in Commit()
// (an AtomicFile); destroyed without Commit (an error, a signal) it removes
// the temporary, so `path` is either absent, the old file, or a complete new
// one. A write that fails (a full disk) throws IoError naming `path`.
class RunWriter {
 public:
  RunWriter(const OutputTarget& target, const RunHeader& header);
  ~RunWriter();
  RunWriter(const RunWriter&) = delete;
  RunWriter& operator=(const RunWriter&) = delete;

  // Static truth: the pupil amplitude and the DM state.
  void WriteTruth(const RealArray<double>& pupil_amplitude, const std::vector<double>& dm_command,
                  const RealArray<double>& dm_surface);
  void Append(const RunFrame& frame);
  void Commit();
  const std::string& temporary_path() const { return output_.temporary_path(); }

 private:
  void WriteHeader(const std::string& name);
  void Discard() noexcept;
  AtomicFile output_;
  RunHeader header_;
  std::optional<h5::File> file_;
  std::optional<h5::Dataset> frames_, phase_;
  std::vector<h5::Dataset> channel_data_;
  std::int64_t num_frames_ = 0;
  bool committed_ = false;
};

// A run opened for reading; the constructor checks the schema and every
// required dataset and attribute, and refuses a file that lacks one with its
// HDF5 path in the message (IoError). The images it returns are checked:
// ADU finite and within [0, max_adu], truth finite (IoError naming the HDF5
// path and the frame); HDF5 verifies each chunk's checksum as it reads.
class RunReader {
 public:
  explicit RunReader(const std::string& path);
  const RunHeader& header() const { return header_; }
  int num_frames() const { return num_frames_; }
  bool has_truth() const { return has_truth_; }
  // ROI image of channel c, frame k, in electrons above bias (ADU converted), size x size.
  RealArray<double> ChannelImage(int channel, int frame) const;
  RealArray<double> TruthPhase(int frame) const;     // rad, on header().pupil_grid
  RealArray<double> PupilAmplitude() const;

 private:
  std::string path_;
  h5::File file_;
  RunHeader header_;
  int num_frames_ = 0;
  bool has_truth_ = false;
};

}  // namespace nlcs
