// A calibration acquisition as `nlcs acquire` runs it, whatever plays it: the
// poke journal's rules (a new journal never replaces a file without --force;
// --resume finishes the same plan from the same system), the lock that keeps
// a second process off the journal for the whole acquisition, the disk the
// journal may take, its header, and the sequencer
// (hw/sequencer.h) run through a back end: simulated (hw/simulated.h) or
// replayed (hw/replay.h).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/resources.h"
#include "hw/device.h"
#include "hw/sequencer.h"
#include "io/pokes.h"
#include "scene/scene.h"

namespace nlcs::hw {

// What an acquisition plays through.
class BackEnd {
 public:
  virtual ~BackEnd() = default;
  virtual Camera& camera() = 0;
  virtual DmDevice& dm() = 0;
  // The plan for `options`; a replay plays its recording's plan whatever they say.
  virtual AcquisitionPlan Plan(const PlanOptions& options) const = 0;
  // Where the frames come from, as the journal records it: the camera's
  // description, or "replay of PATH".
  virtual std::string source() { return camera().Describe(); }
  // Seeds the frames depend on: recorded in the header, compared on --resume.
  virtual std::vector<std::pair<std::string, std::int64_t>> seeds() const { return {}; }
  // Files it reads (a recording's manifest and frames): never the journal.
  virtual std::vector<std::string> inputs() const { return {}; }
  // A recording's frames are already averaged: its frames per poke and
  // settle time go to the header, and the sequencer takes one frame per
  // poke without settling. Live and simulated back ends: nullopt.
  struct Recorded {
    int frames_per_poke = 1;
    double settle_time = 0.0;  // s
  };
  virtual std::optional<Recorded> recorded() const { return std::nullopt; }
  // Whether the camera's frames are counts (whole ADU, stored as integer
  // sums) or expected values (a noiseless simulation, a recording of float
  // means: stored as float32 means), io/pokes.h PokeHeader::integer_counts.
  virtual bool integer_counts() const { return true; }
};

// A back end taking its frames from `camera` (e.g. a real camera, hw/aravis_camera.h)
// and its DM and plan from `dm_side` (e.g. the simulated bench): the journal
// records the camera's description as the source, and no seeds (a real
// camera's frames depend on none).
std::unique_ptr<BackEnd> WithCamera(std::unique_ptr<BackEnd> dm_side, std::unique_ptr<Camera> camera);

// Builds the back end for the scene the acquisition uses (turbulence off).
using BackEndFactory = std::function<std::unique_ptr<BackEnd>(const Scene& scene)>;

struct AcquireRequest {
  std::string output;   // the poke journal (io/pokes.h)
  bool resume = false;  // finish an unfinished journal
  // Replace an existing journal (not with resume), and acquire even where
  // the journal's size exceeds the free disk.
  bool force = false;
  std::vector<std::string> inputs;  // files the command reads: never the journal
  // Unset: the defaults, or with resume the journal's own settings.
  std::optional<std::string> pattern;  // "pushpull", "hadamard", "zernike"
  std::optional<double> amplitude;     // m of DM surface per unit pattern value (50 nm)
  std::optional<int> frames_per_poke;  // frames averaged per poke (1)
  std::optional<double> settle_time;   // s after each DM command (1 ms)
  // Store whole detector frames beside the channel ROIs (--full-frames); a
  // resume keeps the journal's choice.
  bool full_frames = false;
  // Rewrite the journal compressed once it is complete (CompressPokeFile;
  // --no-compress keeps the journal's layout).
  bool compress = true;
  int num_modes = 0;                   // zernike: 0 = min(actuators - 1, 35)
  double frame_timeout = 1.0;          // s
  int max_attempts = 3;                // per poke
  Provenance provenance;
  // Hears stage "acquire: pokes" before the first poke and after each.
  ProgressSink progress;

  // The values given, by their command-line names; throws InvalidArgument
  // ("acquire.frames_per_poke = 0: must be 1..100000").
  void Validate() const;
};

struct AcquireOutcome {
  AcquisitionSummary summary;
  // The compression of the complete journal; nullopt when not attempted.
  std::optional<PokeCompression> compression;
  // Why compressing failed (the journal is then complete and usable as it
  // is, and warned about); empty otherwise.
  std::string compression_error;
  std::string pattern;
  double amplitude = 0.0;  // m
  int frames_per_poke = 1;
};

// Runs the acquisition of `scene` (turbulence is turned off: calibration
// pokes are taken without it) into request.output through the back end
// `make_back_end` builds. Before it is built: the journal is checked
// (CheckOutput; with resume it must exist, be unfinished, and is locked for
// the whole acquisition, so a second process is refused in one line). A new
// journal is created only if its size (PokeFileBytes) fits the free disk.
// The back end's DM then takes the plan's flat and reads it back, before
// the journal is made or reopened: a DM that fails it throws HardwareError
// and no file is written. Throws IoError / InvalidArgument / HardwareError
// with one line; every completed poke stays in the journal. Once the last
// poke is in, the journal is compressed (request.compress); a resume of a
// complete journal not yet compressed (a run killed while compressing, or
// acquired with --no-compress) only compresses it. A compression that fails
// leaves the complete journal, warns and reports it in the outcome.
AcquireOutcome Acquire(Scene scene, const AcquireRequest& request,
                       const BackEndFactory& make_back_end);

// At most the bytes a new journal for `header` takes on disk once complete:
// every planned poke's ROI images (and detector frame, with full_frames)
// uncompressed, in the sum type io/pokes.h chooses (uint16 or uint32), the
// commands and patterns in double: the journal's size, allocated at
// creation. Compressing the complete journal writes a copy beside it, at
// most this size again and usually far less (docs/hdf5-schema.md gives the
// lab figure), but noise does not compress, so no smaller bound holds for
// every camera.
double PokeFileBytes(const PokeHeader& header);

}  // namespace nlcs::hw
