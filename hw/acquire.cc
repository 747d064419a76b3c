#include "hw/acquire.h"

#include <sys/stat.h>

#include <cmath>

#include "core/error.h"
#include "core/files.h"
#include "core/log.h"
#include "core/resources.h"

namespace nlcs::hw {
namespace {

bool Exists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

// A resume must finish the journal with the system that began it.
void CheckSameSystem(const std::string& path, const PokeHeader& before, const PokeHeader& now) {
  for (const auto& [name, seed] : before.provenance.seeds) {
    for (const auto& [now_name, now_seed] : now.provenance.seeds) {
      if (name == now_name && seed != now_seed) {
        throw IoError(Concat(path, ": was acquired with ", name, " = ", seed, ", this run has ",
                             now_seed, "; resume with the same seed"));
      }
    }
  }
  if (before.scene_toml != now.scene_toml) {
    throw IoError(Concat(path,
                         ": was acquired with another scene (or other --set values); resume with "
                         "the same scene and overrides"));
  }
  if (before.source != now.source) {
    throw IoError(Concat(path, ": was acquired from '", before.source, "', this run from '",
                         now.source, "'; resume with the same back end"));
  }
  if (before.frames_per_poke != now.frames_per_poke) {
    throw IoError(Concat(path, ": averages ", before.frames_per_poke, " frames per poke, this run ",
                         now.frames_per_poke, "; resume with the same --frames"));
  }
}

class CameraBackEnd : public BackEnd {
 public:
  CameraBackEnd(std::unique_ptr<BackEnd> dm_side, std::unique_ptr<Camera> camera)
      : dm_side_(std::move(dm_side)), camera_(std::move(camera)) {}
  Camera& camera() override { return *camera_; }
  DmDevice& dm() override { return dm_side_->dm(); }
  AcquisitionPlan Plan(const PlanOptions& options) const override {
    return dm_side_->Plan(options);
  }

 private:
  std::unique_ptr<BackEnd> dm_side_;
  std::unique_ptr<Camera> camera_;
};
// The DM takes the flat (and reads it back) before the poke file is made or
// reopened: a mirror that refuses its first command costs no file.
void CheckDmAnswers(DmDevice& dm, const AcquisitionPlan& plan) {
  dm.SetTag(AcquisitionTag{});
  try {
    dm.Apply(plan.commands.row(0).transpose());
    const Eigen::VectorXd read = dm.ReadBack();
    if (read.size() != dm.num_actuators()) {
      throw DeviceFault("dm-readback", Concat("the DM reports ", read.size(), " actuators, expected ",
                                              dm.num_actuators()));
    }
  } catch (const DeviceFault& e) {
    throw HardwareError(Concat(dm.Describe(), " failed the flat command before the acquisition began (",
                               e.kind(), ": ", e.what(), "); no poke file was written or changed: fix the "
                               "DM and rerun"));
  }
}

}  // namespace

std::unique_ptr<BackEnd> WithCamera(std::unique_ptr<BackEnd> dm_side,
                                    std::unique_ptr<Camera> camera) {
  NLCS_CHECK(dm_side != nullptr && camera != nullptr, "a back end needs a DM and a camera");
  return std::make_unique<CameraBackEnd>(std::move(dm_side), std::move(camera));
}

void AcquireRequest::Validate() const {
  if (output.empty()) throw InvalidArgument("acquire: no poke file given (-o POKES.h5)");
  if (resume && force) {
    throw InvalidArgument(
        "--resume finishes the poke file and --force replaces it: give one of them");
  }
  if (pattern) ParsePattern(*pattern);
  PlanOptions plan;
  plan.amplitude = amplitude.value_or(plan.amplitude);
  plan.num_modes = num_modes;
  plan.Validate();
  SequencerOptions seq;
  seq.frames_per_poke = frames_per_poke.value_or(seq.frames_per_poke);
  seq.settle_time = settle_time.value_or(seq.settle_time);
  seq.frame_timeout = frame_timeout;
  seq.max_attempts = max_attempts;
  seq.Validate();
}

double PokeFileBytes(const PokeHeader& header) {
  const double pokes = static_cast<double>(header.commands.rows());
  const double bytes = PokeStorageType(header) == h5::Type::kUint16 ? 2.0 : 4.0;
  double per_poke =
      header.full_frames ? static_cast<double>(header.detector_nx) * header.detector_ny * bytes : 0.0;
  for (const ChannelRecord& c : header.channels)
    per_poke += static_cast<double>(c.roi.size) * c.roi.size * bytes;
  // Planned command, pattern and applied command (double), the time stamp.
  per_poke += 3.0 * static_cast<double>(header.commands.cols()) * 8.0 + 32.0;
  constexpr double kHeader = 1e6;  // scene text, attributes, fault table, HDF5's structures
  return pokes * per_poke + kHeader;
}

namespace {

// Compresses the complete journal `path` into `outcome`; a failure leaves
// the journal as it was, complete, and is warned about.
void Compress(const std::string& path, const ProgressSink& progress, AcquireOutcome* outcome) {
  try {
    outcome->compression = CompressPokeFile(path, progress);
  } catch (const IoError& e) {
    outcome->compression_error = e.what();
    Warn(Concat(path, ": complete, but not compressed (", e.what(),
                "); it is usable as it is; nlcs acquire --resume compresses it later"));
  }
}

}  // namespace

AcquireOutcome Acquire(Scene scene, const AcquireRequest& request,
                       const BackEndFactory& make_back_end) {
  request.Validate();
  scene.turbulence.enabled = false;  // calibration pokes are taken without turbulence
  const std::string& path = request.output;

  // The journal first: a refusal here costs nothing.
  std::optional<FileLock> lock;
  std::optional<PokeReader> previous;
  if (request.resume) {
    if (!Exists(path)) {
      throw IoError(Concat(path, ": does not exist, nothing to resume (drop --resume to start)"));
    }
    CheckOutput(OutputTarget{path, true, request.inputs, "poke file"});
    lock.emplace(path, "poke file");
    previous.emplace(path);
    if (previous->complete() && (previous->header().compressed || !request.compress ||
                                 previous->header().schema_version != kPokeSchemaVersion)) {
      throw IoError(Concat(path, ": already complete (", previous->num_planned(),
                           " pokes); nothing to resume"));
    }
    if (previous->complete()) {  // killed while compressing, or --no-compress before
      AcquireOutcome outcome;
      outcome.pattern = previous->header().pattern;
      outcome.amplitude = previous->header().amplitude;
      outcome.frames_per_poke = previous->header().frames_per_poke;
      outcome.summary.planned = outcome.summary.already_done = outcome.summary.completed =
          previous->num_planned();
      previous.reset();
      Compress(path, request.progress, &outcome);
      return outcome;
    }
  } else {
    if (Exists(path) && !request.force) {
      throw IoError(Concat(path,
                           ": already exists; nlcs will not overwrite it (finish it with --resume, "
                           "replace it with --force, or choose another name)"));
    }
    CheckOutput(OutputTarget{path, request.force, request.inputs, "poke file"});
  }

  // A resume finishes the journal's plan: unless given, its settings are the journal's.
  PlanOptions plan_options;
  SequencerOptions seq;
  std::string pattern = request.pattern.value_or("pushpull");
  plan_options.amplitude = request.amplitude.value_or(plan_options.amplitude);
  seq.frames_per_poke = request.frames_per_poke.value_or(seq.frames_per_poke);
  seq.settle_time = request.settle_time.value_or(seq.settle_time);
  if (previous) {
    const PokeHeader& h = previous->header();
    if (!request.pattern && h.pattern != "replay") pattern = h.pattern;
    if (!request.amplitude) plan_options.amplitude = h.amplitude;
    if (!request.frames_per_poke) seq.frames_per_poke = h.frames_per_poke;
    if (!request.settle_time) seq.settle_time = h.settle_time;
  }
  plan_options.pattern = ParsePattern(pattern);
  plan_options.num_modes = request.num_modes;
  seq.frame_timeout = request.frame_timeout;
  seq.max_attempts = request.max_attempts;

  const std::unique_ptr<BackEnd> back_end = make_back_end(scene);
  NLCS_CHECK(back_end != nullptr, "no acquisition back end");
  Camera& camera = back_end->camera();
  DmDevice& dm = back_end->dm();
  std::vector<std::string> inputs = request.inputs;
  for (const std::string& file : back_end->inputs()) inputs.push_back(file);
  const AcquisitionPlan plan = back_end->Plan(plan_options);

  CheckDmAnswers(dm, plan);

  NLCS_CHECK(plan.commands.cols() == dm.num_actuators(), "a plan of ", plan.commands.cols(),
             " actuators for a DM of ", dm.num_actuators());
  PokeAcquisition acquisition;
  acquisition.pattern = plan.pattern;
  acquisition.amplitude = plan.amplitude;
  acquisition.commands = plan.commands;
  acquisition.patterns = plan.patterns;
  acquisition.frames_per_poke = seq.frames_per_poke;
  acquisition.settle_time = seq.settle_time;
  acquisition.full_frames = previous ? previous->header().full_frames : request.full_frames;
  acquisition.integer_counts = previous ? previous->header().integer_counts : back_end->integer_counts();
  acquisition.source = back_end->source();
  acquisition.provenance = request.provenance;
  acquisition.provenance.seeds = back_end->seeds();
  if (const std::optional<BackEnd::Recorded> recorded = back_end->recorded()) {
    acquisition.frames_per_poke = recorded->frames_per_poke;
    acquisition.settle_time = recorded->settle_time;
    seq.frames_per_poke = 1;  // a recorded frame is already the mean of its frames
    seq.settle_time = 0.0;
  }
  const PokeCamera sensor{camera.sensor_nx(), camera.sensor_ny(), camera.pixel_pitch(), camera.bias_adu(),
                          camera.settings().gain};
  const PokeHeader header = NewPokeHeader(scene, sensor, acquisition);

  std::optional<PokeWriter> writer;
  if (previous) {
    CheckSameSystem(path, previous->header(), header);
    CheckOutput(OutputTarget{path, true, inputs, "poke file"});  // not one of the back end's files
    writer.emplace(PokeWriter::Resume(path, plan.commands));
  } else {
    ResourceEstimate journal;
    journal.disk_bytes = PokeFileBytes(header);
    journal.disk_drivers = {
        Concat(plan.commands.rows(), " pokes"),
        Concat("detector.size = [", header.detector_nx, ", ", header.detector_ny, "]")};
    CheckResources(journal, "the poke file", path, request.force);
    writer.emplace(
        PokeWriter::Create(OutputTarget{path, request.force, inputs, "poke file"}, header));
    lock.emplace(path, "poke file");
  }

  AcquireOutcome outcome;
  outcome.pattern = plan.pattern;
  outcome.amplitude = plan.amplitude;
  outcome.frames_per_poke = header.frames_per_poke;
  if (request.progress) request.progress({"acquire: pokes", writer->num_completed(), writer->num_planned(), ""});
  outcome.summary = RunAcquisition(camera, dm, *writer, plan, seq, request.progress);
  if (request.compress && writer->num_completed() == writer->num_planned())
    Compress(path, request.progress, &outcome);
  return outcome;
}

}  // namespace nlcs::hw
