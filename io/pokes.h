// nlcs poke datasets (HDF5, schema nlcs.pokes v1 in docs/hdf5-schema.md): a
// calibration acquisition, i.e. a flat reference then DM poke patterns, each
// the average of N detector frames, with the commands that made them.
//
// Unlike a run file, a poke file is a journal: it is written in place as the
// acquisition goes, and the file is closed (everything flushed) after every
// completed poke, so a run killed at any moment leaves a valid file holding
// every completed poke. `completed` counts them and is written last; a reader
// trusts only pokes [0, completed). `complete` turns true when all planned
// pokes are in. Consumers (calibrate, imat) refuse an incomplete file unless
// told otherwise; `nlcs acquire --resume` finishes it.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "io/dataset.h"
#include "optics/grid.h"

namespace nlcs {

inline constexpr const char* kPokeSchema = "nlcs.pokes";
inline constexpr std::int64_t kPokeSchemaVersion = 1;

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
  int frames_per_poke = 1;        // frames averaged per poke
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
  // Stores poke `num_completed()`: its averaged frame (ADU, float, ny x nx
  // row-major), the command read back from the DM, and the UTC time. Then
  // updates `completed`, and `complete` after the last one.
  void Append(const std::vector<float>& mean_adu, const Eigen::VectorXd& applied_command,
              const std::string& utc_time);
  // Records a fault in /entry/faults (kept even if the poke later succeeds).
  void RecordFault(const PokeFault& fault);

 private:
  explicit PokeWriter(std::string path);
  void StorePoke(const h5::File& f, int p, const std::vector<float>& mean_adu,
                 const Eigen::VectorXd& applied_command, const std::string& utc_time) const;
  std::string path_;
  int planned_ = 0;
  int completed_ = 0;
  double max_adu_ = 0.0;  // 0: unknown (only finiteness is checked)
};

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
  // The whole averaged detector frame of poke p (ADU, ny x nx row-major), as stored.
  std::vector<float> MeanFrame(int poke) const;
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
// Loads every completed poke, each checked as PokeReader reads it (images
// and the read-back commands); throws IoError naming the file if it is
// incomplete and `allow_incomplete` is false.
PokeSet LoadPokeSet(const PokeReader& reader, bool allow_incomplete = false);

}  // namespace nlcs
