// nlcs poke datasets (HDF5, schema nlcs.pokes v2 in docs/hdf5-schema.md): a
// calibration acquisition, i.e. a flat reference then DM poke patterns, each
// the sum of N detector frames in integer ADU, with the commands that made
// them. Version 1 files (float32 means, full frames always) are still read.
//
// Unlike a run file, a poke file is a journal: it is written in place as the
// acquisition goes, and the file is closed (everything flushed) after every
// completed poke, so a run killed at any moment leaves a valid file holding
// every completed poke. `completed` counts them and is written last; a reader
// trusts only pokes [0, completed). `complete` turns true when all planned
// pokes are in. Consumers (calibrate, imat) refuse an incomplete file unless
// told otherwise; `nlcs acquire --resume` finishes it.
//
// Storage (v2): each channel's ROI, and the whole detector frame only when
// asked (PokeHeader::full_frames), as the SUM of the poke's frames_per_poke
// frames in the narrowest unsigned type that holds frames_per_poke x max_adu
// (uint16 for a 12-bit camera up to 16 frames or a 16-bit camera's single
// frame, else uint32): integers, so nothing the camera gave is lost or
// rounded. A back end whose frames are expected values, not counts (a
// noiseless simulation, a recording of float means), is stored as float32
// means instead (PokeHeader::integer_counts). One chunk per poke, each
// checked by its own CRC-32 (/entry/pokes/crc32).
//
// While the acquisition runs the chunks are allocated at creation and
// unfiltered, so storing a poke never changes the file's structure and a
// kill cannot damage it. Once the last poke is in, CompressPokeFile rewrites
// the file with every chunk shuffled, deflated and Fletcher-32 checksummed,
// under a temporary name renamed over the journal: the lab set (281 pokes of
// four 870^2 ROIs) goes from 1.70 GB to under 0.5 GB (docs/hdf5-schema.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/progress.h"
#include "io/dataset.h"
#include "optics/grid.h"
#include "scene/scene.h"

namespace nlcs {

inline constexpr const char* kPokeSchema = "nlcs.pokes";
inline constexpr std::int64_t kPokeSchemaVersion = 2;

// One fault met during acquisition and what became of it.
struct PokeFault {
  int poke = 0;          // poke index
  int attempt = 0;       // 1-based attempt that failed
  std::string kind;      // "timeout", "dropped", "corrupted", "dm-refused", ...
  std::string message;   // the back end's one-line message
  bool recovered = false;  // a later attempt succeeded
};

struct PokeHeader {
  std::string scene_name;
  std::string scene_toml;  // fully resolved
  std::vector<ChannelRecord> channels;
  int detector_nx = 0, detector_ny = 0;
  double pixel_pitch = 0.0;
  double bias = 0.0, gain = 1.0;  // ADU -> electrons
  // The detector's largest ADU code (/entry/detector max_adu). 0 when
  // writing: 2^bit_depth - 1 of scene_toml's detector. Frames outside
  // [0, max_adu] are neither stored nor read. 0 after reading: unknown (a
  // file without a scene), and only finiteness is checked.
  double max_adu = 0.0;
  // How far a read-back command may stray from the planned one, m
  // (/entry/pokes/applied_command readback_tolerance_m). 0 when writing: the
  // sequencer's default, 1e-3 x scene_toml's DM stroke. 0 after reading: unknown.
  double readback_tolerance = 0.0;
  // Actuators the stored scene marks dead (held at 0, so their read-back is
  // not compared with the plan), indices in the active list.
  std::vector<int> dead_actuators;
  std::string pattern;            // "pushpull", "hadamard", "zernike", "replay"
  // Where the frames came from: "simulation", a camera's description, or
  // "replay of PATH" (added for hw/; empty in files that lack it).
  std::string source;
  double amplitude = 0.0;         // m of DM surface per unit pattern value
  int frames_per_poke = 1;        // frames summed (stored) or averaged (read) per poke
  // Whether whole detector frames are stored beside the channel ROIs
  // (/entry/pokes/data; `nlcs acquire --full-frames`). Always true in v1 files.
  bool full_frames = false;
  // Frames are camera counts (whole ADU): stored as integer sums. False: they
  // are expected values (noiseless simulation) or float recordings, stored
  // as float32 means. Read back: true when the file holds integer sums.
  bool integer_counts = true;
  // The frames are shuffled + deflated (/entry compressed = 1: written by
  // CompressPokeFile once complete), not the acquisition's journal layout.
  bool compressed = false;
  int schema_version = kPokeSchemaVersion;  // as read (1 or 2); written: always the current
  double settle_time = 0.0;       // s waited after each DM command
  int num_actuators = 0;
  // The planned sequence: row p is poke p's absolute DM command (m of
  // surface, one column per active actuator). Row 0 is the flat reference.
  Eigen::MatrixXd commands;
  // Row p: poke p's pattern coefficients (the command minus the flat, over
  // `amplitude`): +-1 on one actuator for push-pull, a Hadamard row, or the
  // Zernike fit's actuator values. Row 0 is zero.
  Eigen::MatrixXd patterns;
  Provenance provenance;
};

// The camera a poke journal records (/entry/detector).
struct PokeCamera {
  int nx = 0, ny = 0;        // sensor pixels
  double pixel_pitch = 0.0;  // m
  double bias = 0.0;         // ADU of a dark pixel
  double gain = 1.0;         // e- per ADU
};
// The camera the scene describes (its detector's size, pitch, bias, gain):
// what a lab's own acquisition records when it drives the scene's camera.
PokeCamera ScenePokeCamera(const Scene& scene);

// What a new poke journal records of its acquisition beyond the scene and the camera.
struct PokeAcquisition {
  // "pushpull", "hadamard", "zernike", "replay", or a lab's own name for its plan.
  std::string pattern;
  double amplitude = 0.0;     // m of DM surface per unit pattern value
  // Row p: poke p's absolute DM command (m of surface, one column per
  // active actuator); row 0 the flat reference.
  Eigen::MatrixXd commands;
  // Row p: (commands row p - row 0) / amplitude. Empty: derived so.
  Eigen::MatrixXd patterns;
  int frames_per_poke = 1;     // frames summed into each stored poke
  double settle_time = 0.0;    // s waited after each DM command
  bool full_frames = false;    // PokeHeader::full_frames
  bool integer_counts = true;  // PokeHeader::integer_counts
  std::string source;          // PokeHeader::source
  Provenance provenance;       // with the seeds the frames depend on
};

// The header of a new poke journal of `scene` as given (turbulence
// included; `nlcs acquire` turns it off first): the scene's name, its fully
// resolved text, its channels and ROIs (scene/layout.h, at the scene's pixel
// pitch), its detector's largest code, then `camera` and `acquisition`.
// What every journal writer (hw/acquire.h, the Python module) starts from.
// Throws InvalidArgument in one line for a plan that is not the flat +
// amplitude x patterns (to 1e-9 of the largest command), patterns to derive
// with amplitude <= 0, or no command; PokeWriter::Create checks the rest.
PokeHeader NewPokeHeader(const Scene& scene, const PokeCamera& camera, const PokeAcquisition& acquisition);

// Writes a new poke file or reopens an unfinished one. Every call that
// completes a poke leaves the file closed and valid on disk.
class PokeWriter {
 public:
  // Creates `path` (written first under a temporary name and renamed into
  // place once the header is on disk). Throws IoError if `path` exists.
  static PokeWriter Create(const std::string& path, const PokeHeader& header);
  // The same at `target` (core/files.h CheckOutput): an existing file is
  // replaced only if target.overwrite, never one of target.inputs.
  static PokeWriter Create(const OutputTarget& target, const PokeHeader& header);
  // Reopens an unfinished file for --resume. Throws IoError if the file is not
  // an nlcs.pokes file, is already complete, or its planned commands differ
  // from `expected_commands` (a resume must finish the same plan).
  static PokeWriter Resume(const std::string& path, const Eigen::MatrixXd& expected_commands);

  int num_planned() const;
  int num_completed() const;
  // Stores poke `num_completed()`: `sum_adu`, the sum of `num_frames`
  // detector frames (ADU, ny x nx row-major), the command read back from the
  // DM, and the UTC time. The file holds the sum of the header's
  // frames_per_poke frames: sum_adu x frames_per_poke / num_frames (a
  // recording replays one frame per poke, already averaged), which must be a
  // whole number of ADU (to float rounding) within [0, frames_per_poke x
  // max_adu]; else InvalidArgument and nothing is stored. Then updates
  // `completed`, and `complete` after the last one.
  void Append(const std::vector<double>& sum_adu, int num_frames,
              const Eigen::VectorXd& applied_command, const std::string& utc_time);
  // The same from the channel ROIs alone, for a journal without full frames
  // (full_frames() false): roi_sums[c] is the sum over `num_frames` frames
  // of rois()[c] (roi.size^2 ADU, row-major), what Append stores from a
  // whole frame cut by CutRoi (scene/detector.h), so the file is the same.
  void AppendRois(const std::vector<std::vector<double>>& roi_sums, int num_frames,
                  const Eigen::VectorXd& applied_command, const std::string& utc_time);
  // Whether the journal stores whole detector frames (PokeHeader::full_frames).
  bool full_frames() const { return full_frames_; }
  // The channels' ROIs on the detector, in the header's channel order.
  const std::vector<Roi>& rois() const { return rois_; }
  // Records a fault in /entry/faults (kept even if the poke later succeeds).
  void RecordFault(const PokeFault& fault);

 private:
  explicit PokeWriter(std::string path);
  // Checks and converts `frame` (when the journal holds full frames: a
  // whole detector frame, else null) and `rois` (sums of num_frames frames)
  // to the stored type, then stores poke completed_.
  void Store(const std::vector<double>* frame, const std::vector<std::vector<double>>& rois,
             int num_frames, const Eigen::VectorXd& applied_command, const std::string& utc_time);
  template <typename T>
  void StorePoke(const h5::File& f, int p, const std::vector<T>* frame,
                 const std::vector<std::vector<T>>& rois, const Eigen::VectorXd& applied_command,
                 const std::string& utc_time) const;
  std::string path_;
  int planned_ = 0;
  int completed_ = 0;
  double max_adu_ = 0.0;  // 0: unknown (only finiteness is checked)
  int frames_per_poke_ = 1;
  h5::Type storage_ = h5::Type::kUint16;  // uint16 or uint32 sums, or float32 means
  bool full_frames_ = false;
  int detector_nx_ = 0, detector_ny_ = 0;
  std::vector<Roi> rois_;
};

// The element type of a v2 file's integer sums of `frames_per_poke` frames
// of a detector whose largest code is `max_adu` (0 = unknown: taken as 16
// bits): false = uint16, true = uint32. Throws InvalidArgument if even
// uint32 cannot hold the sum.
bool PokeSumsAreWide(int frames_per_poke, double max_adu);
// The element type a v2 journal for `header` stores its frames in.
h5::Type PokeStorageType(const PokeHeader& header);

// A poke file opened for reading; checks the schema, every required dataset
// and attribute, and refuses a bad file with its HDF5 path in the message.
// The plan must be consistent (row p = row 0 + amplitude x pattern p, to
// 1e-9 of the largest command). Each poke's data is checked as it is read:
// its frame checksums (CRC-32, /entry/pokes/crc32), every ADU finite and
// within [0, max_adu], the read-back command within readback_tolerance of the
// planned one (dead actuators aside); an IoError names the poke, the channel
// or actuator, and the HDF5 path.
class PokeReader {
 public:
  explicit PokeReader(const std::string& path);
  const std::string& path() const { return path_; }
  const PokeHeader& header() const { return header_; }
  int num_planned() const { return static_cast<int>(header_.commands.rows()); }
  int num_completed() const { return completed_; }
  bool complete() const { return completed_ == num_planned(); }
  // ROI image of channel c for poke p < num_completed(), in electrons above
  // bias, size x size.
  RealArray<double> ChannelImage(int channel, int poke) const;
  // The command the DM reported for poke p.
  Eigen::VectorXd AppliedCommand(int poke) const;
  // The whole averaged detector frame of poke p (ADU, ny x nx row-major): the
  // stored frame over frames_per_poke, or, in a file without full frames,
  // the channel ROIs on a frame at the bias level (what a replay needs:
  // it stores the same ROIs again).
  std::vector<float> MeanFrame(int poke) const;
  bool has_full_frames() const { return header_.full_frames; }
  std::vector<PokeFault> Faults() const;

 private:
  std::string path_;
  PokeHeader header_;
  int completed_ = 0;
};

// A poke set in memory, the input of calibration and interaction matrices:
// what a PokeReader holds, or what a test simulates directly.
struct PokeSet {
  std::string pattern;
  double amplitude = 0.0;
  Eigen::MatrixXd commands;  // row p = absolute command of poke p; row 0 = flat
  Eigen::MatrixXd patterns;  // row p = pattern coefficients; row 0 = 0
  // images[p][c]: channel c's ROI image for poke p, electrons above bias.
  std::vector<std::vector<RealArray<double>>> images;
};
// Pokes one at a time, whether in memory or in a file: what the interaction
// matrix streams, so a lab set (281 pokes x 4 ROIs of 870^2) never has to be
// in memory at once.
class PokeSource {
 public:
  virtual ~PokeSource() = default;
  virtual const std::string& pattern() const = 0;
  virtual double amplitude() const = 0;
  virtual const Eigen::MatrixXd& commands() const = 0;  // row p = absolute command of poke p
  virtual const Eigen::MatrixXd& patterns() const = 0;  // row p = pattern coefficients
  int num_pokes() const { return static_cast<int>(commands().rows()); }
  // Channel images of poke p < num_pokes(), electrons above bias.
  virtual std::vector<RealArray<double>> Images(int poke) const = 0;
};

// A PokeSet in memory as a source (it must outlive the view).
class PokeSetSource : public PokeSource {
 public:
  explicit PokeSetSource(const PokeSet& set) : set_(set) {}
  const std::string& pattern() const override { return set_.pattern; }
  double amplitude() const override { return set_.amplitude; }
  const Eigen::MatrixXd& commands() const override { return set_.commands; }
  const Eigen::MatrixXd& patterns() const override { return set_.patterns; }
  std::vector<RealArray<double>> Images(int poke) const override;
  const PokeSet& set() const { return set_; }

 private:
  const PokeSet& set_;
};

// A poke file's completed pokes as a source, read and checked (images and
// read-back commands, as LoadPokeSet does) one poke at a time. Throws
// IoError as LoadPokeSet for an incomplete file unless `allow_incomplete`.
// `reader` must outlive the source.
class PokeFileSource : public PokeSource {
 public:
  explicit PokeFileSource(const PokeReader& reader, bool allow_incomplete = false);
  const std::string& pattern() const override { return reader_.header().pattern; }
  double amplitude() const override { return reader_.header().amplitude; }
  const Eigen::MatrixXd& commands() const override { return commands_; }
  const Eigen::MatrixXd& patterns() const override { return patterns_; }
  std::vector<RealArray<double>> Images(int poke) const override;

 private:
  const PokeReader& reader_;
  Eigen::MatrixXd commands_, patterns_;  // the completed pokes' rows
};

// What CompressPokeFile did.
struct PokeCompression {
  bool compressed = false;  // false: the file already was (nothing written)
  double bytes_before = 0.0, bytes_after = 0.0;
  double seconds = 0.0;
};

// Rewrites the complete version-2 poke file `path` with every poke's frames
// shuffled, deflated and Fletcher-32 checksummed (one chunk per poke), the
// rest as it was. The copy is written under a temporary name beside it,
// every poke read back from it and checked against its CRC-32, and only
// then renamed over `path`: if anything fails (a full disk, a kill) `path`
// is left as it was. `progress` hears stage "acquire: compressing", once
// per poke. Throws IoError for an incomplete file (finish it first with
// nlcs acquire --resume) or a version-1 file; returns {false} for one
// already compressed.
PokeCompression CompressPokeFile(const std::string& path, const ProgressSink& progress = {});

// Loads every completed poke, each checked as PokeReader reads it (images
// and the read-back commands); throws IoError naming the file if it is
// incomplete and `allow_incomplete` is false.
PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete = false);
// The same for the completed pokes `rows` only, in that order (the flat and
// the few pokes a calibration fits: a lab set's 281 pokes are 6.8 GB of
// images in double). Throws IoError for a poke that was not acquired.
PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete, const std::vector<int>& rows);

}  // namespace nlcs
