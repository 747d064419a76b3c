#include "hw/replay.h"

#include <sys/stat.h>

#include "io/pokes.h"

namespace nlcs::hw {

Recording LoadPokeFileRecording(const std::string& path) {
  auto reader = std::make_shared<PokeReader>(path);
  if (!reader->complete()) {
    throw IoError(Concat(path, ": holds ", reader->num_completed(), " of ", reader->num_planned(),
                         " planned pokes; replay needs a complete acquisition (finish it with nlcs "
                         "acquire --resume)"));
  }
  const PokeHeader& h = reader->header();
  Recording r;
  r.source = "replay of " + path;
  r.pattern = h.pattern;
  r.amplitude = h.amplitude;
  r.frames_per_poke = h.frames_per_poke;
  r.settle_time = h.settle_time;
  r.commands = h.commands;
  r.patterns = h.patterns;
  r.applied.resize(h.commands.rows(), h.commands.cols());
  for (int p = 0; p < reader->num_completed(); ++p) r.applied.row(p) = reader->AppliedCommand(p).transpose();
  r.nx = h.detector_nx;
  r.ny = h.detector_ny;
  r.pixel_pitch = h.pixel_pitch;
  r.bias = h.bias;
  r.gain = h.gain;
  r.integer_counts = h.integer_counts;
  r.load_frame = [reader](int p) { return reader->MeanFrame(p); };
  r.files = {path};
  return r;
}

ReplayCamera::ReplayCamera(std::shared_ptr<const Recording> recording)
    : recording_(std::move(recording)) {
  settings_.gain = recording_->gain;
}

void ReplayCamera::Configure(const CameraSettings& settings) {
  settings.Validate(sensor_nx(), sensor_ny());
  if (settings.window.width != 0 || settings.gain != recording_->gain) {
    throw InvalidArgument(Concat("replay camera: only the whole sensor at the recorded gain (",
                                 recording_->gain, " e/ADU) can be replayed"));
  }
  settings_ = settings;
}

Frame ReplayCamera::Acquire(double /*timeout*/) {
  if (tag_.poke < 0 || tag_.poke >= recording_->num_pokes()) {
    throw DeviceFault("timeout", Concat("the recording (", recording_->source, ") has no poke ",
                                        tag_.poke));
  }
  Frame f;
  f.width = recording_->nx;
  f.height = recording_->ny;
  f.adu = recording_->load_frame(tag_.poke);
  f.sequence = ++sequence_;
  return f;
}

ReplayDm::ReplayDm(std::shared_ptr<const Recording> recording, double stroke)
    : recording_(std::move(recording)), stroke_(stroke) {
  last_ = Eigen::VectorXd::Zero(num_actuators());
}

void ReplayDm::Apply(const Eigen::VectorXd& command) {
  CheckCommand(*this, command, Concat("DM command for poke ", tag_.poke));
  last_ = command;
}

Eigen::VectorXd ReplayDm::ReadBack() const {
  if (tag_.poke >= 0 && tag_.poke < recording_->applied.rows()) return recording_->applied.row(tag_.poke).transpose();
  return last_;
}

}  // namespace nlcs::hw

namespace nlcs::hw {
namespace {

class ReplayBackEnd : public BackEnd {
 public:
  ReplayBackEnd(std::shared_ptr<const Recording> recording, double stroke)
      : recording_(std::move(recording)), camera_(recording_), dm_(recording_, stroke) {}
  Camera& camera() override { return camera_; }
  DmDevice& dm() override { return dm_; }
  AcquisitionPlan Plan(const PlanOptions& /*options*/) const override {
    AcquisitionPlan plan;
    plan.pattern = recording_->pattern;
    plan.amplitude = recording_->amplitude;
    plan.commands = recording_->commands;
    plan.patterns = recording_->patterns;
    return plan;
  }
  std::string source() override { return recording_->source; }
  std::vector<std::string> inputs() const override { return recording_->files; }
  std::optional<Recorded> recorded() const override {
    return Recorded{recording_->frames_per_poke, recording_->settle_time};
  }
  bool integer_counts() const override { return recording_->integer_counts; }

 private:
  std::shared_ptr<const Recording> recording_;
  ReplayCamera camera_;
  ReplayDm dm_;
};

}  // namespace

std::unique_ptr<BackEnd> MakeReplayBackEnd(const Scene& scene, const std::string& source,
                                           int expected_actuators) {
  struct stat st {};
  const bool folder = ::stat(source.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
  auto recording = std::make_shared<Recording>(folder ? LoadFitsFolderRecording(source, scene.detector)
                                                      : LoadPokeFileRecording(source));
  if (recording->nx != scene.detector.nx || recording->ny != scene.detector.ny) {
    throw IoError(Concat(source, ": frames of ", recording->nx, "x", recording->ny,
                         " pixels, the scene's detector is ", scene.detector.nx, "x", scene.detector.ny,
                         "; replay with the scene the frames were taken with"));
  }
  if (!scene.dm.enabled) {
    throw IoError(Concat("scene ", scene.name, ": has no [dm]; replay needs the DM the pokes were made with"));
  }
  if (expected_actuators > 0 && recording->commands.cols() != expected_actuators) {
    throw IoError(Concat(source, ": commands for ", recording->commands.cols(), " actuators, the scene's DM has ",
                         expected_actuators, "; replay with the scene the pokes were made with"));
  }
  return std::make_unique<ReplayBackEnd>(std::move(recording), scene.dm.stroke);
}

}  // namespace nlcs::hw
