#include "hw/sequencer.h"

#include <chrono>
#include <cmath>
#include <optional>
#include <thread>


namespace nlcs::hw {

PatternKind ParsePattern(const std::string& name) {
  if (name == "pushpull") return PatternKind::kPushPull;
  if (name == "hadamard") return PatternKind::kHadamard;
  if (name == "zernike") return PatternKind::kZernike;
  throw InvalidArgument(Concat("--pattern ", name, ": must be pushpull, hadamard or zernike"));
}

const char* PatternName(PatternKind kind) {
  switch (kind) {
    case PatternKind::kPushPull: return "pushpull";
    case PatternKind::kHadamard: return "hadamard";
    case PatternKind::kZernike: return "zernike";
  }
  return "?";
}

void PlanOptions::Validate() const {
  if (!(amplitude > 0.0) || !std::isfinite(amplitude)) {
    throw InvalidArgument(Concat("plan.amplitude = ", amplitude, " m: must be finite and > 0"));
  }
  if (num_modes < 0 || num_modes > 1000) {
    throw InvalidArgument(Concat("plan.num_modes = ", num_modes, ": must be 0 (automatic) .. 1000"));
  }
}

void SequencerOptions::Validate() const {
  if (frames_per_poke < 1 || frames_per_poke > 100000) {
    throw InvalidArgument(Concat("acquire.frames_per_poke = ", frames_per_poke, ": must be 1..100000"));
  }
  if (!(settle_time >= 0.0) || settle_time > 3600.0) {
    throw InvalidArgument(Concat("acquire.settle_time = ", settle_time, " s: must be in [0, 3600]"));
  }
  if (!(frame_timeout > 0.0) || !std::isfinite(frame_timeout)) {
    throw InvalidArgument(Concat("acquire.frame_timeout = ", frame_timeout, " s: must be finite and > 0"));
  }
  if (max_attempts < 1 || max_attempts > 100) {
    throw InvalidArgument(Concat("acquire.max_attempts = ", max_attempts, ": must be 1..100"));
  }
  if (!(readback_tolerance >= 0.0) || !std::isfinite(readback_tolerance)) {
    throw InvalidArgument(Concat("acquire.readback_tolerance = ", readback_tolerance,
                                 " m: must be finite and >= 0"));
  }
}

namespace {

// Sylvester Hadamard matrix of order n (a power of 2), entries +-1.
Eigen::MatrixXd Hadamard(int n) {
  Eigen::MatrixXd h = Eigen::MatrixXd::Ones(1, 1);
  while (h.rows() < n) {
    const Eigen::Index m = h.rows();
    Eigen::MatrixXd next(2 * m, 2 * m);
    next << h, h, h, -h;
    h = next;
  }
  return h;
}

}  // namespace

AcquisitionPlan MakePlan(const PlanDm& dm, const Eigen::VectorXd& base, const PlanOptions& options) {
  options.Validate();
  const int k = dm.num_actuators;
  if (base.size() != k) {
    throw InvalidArgument(Concat("plan: base command of ", base.size(), " values for ", k, " actuators"));
  }
  std::vector<Eigen::VectorXd> vectors;
  switch (options.pattern) {
    case PatternKind::kPushPull:
      for (int i = 0; i < k; ++i) vectors.push_back(Eigen::VectorXd::Unit(k, i));
      break;
    case PatternKind::kHadamard: {
      int n = 1;
      while (n < k) n *= 2;
      const Eigen::MatrixXd h = Hadamard(n);
      for (int i = 0; i < n; ++i) vectors.push_back(h.row(i).head(k).transpose());
      break;
    }
    case PatternKind::kZernike: {
      if (!dm.zernike_command) {
        throw InvalidArgument("--pattern zernike needs a model of the DM's influence functions; "
                              "this back end has none: use pushpull or hadamard");
      }
      const int modes = options.num_modes > 0 ? options.num_modes : std::min(k - 1, 35);
      for (int j = 2; j < modes + 2; ++j) {
        const Eigen::VectorXd command = dm.zernike_command(j, options.amplitude);
        NLCS_CHECK(command.size() == k, "Zernike command of ", command.size(), " values for ", k,
                   " actuators");
        vectors.push_back(command / options.amplitude);
      }
      break;
    }
  }
  AcquisitionPlan plan;
  plan.pattern = PatternName(options.pattern);
  plan.amplitude = options.amplitude;
  const Eigen::Index rows = 1 + 2 * static_cast<Eigen::Index>(vectors.size());
  plan.commands.resize(rows, k);
  plan.patterns = Eigen::MatrixXd::Zero(rows, k);
  plan.commands.row(0) = base.transpose();
  for (size_t i = 0; i < vectors.size(); ++i) {
    for (int s = 0; s < 2; ++s) {
      const Eigen::Index p = 1 + 2 * static_cast<Eigen::Index>(i) + s;
      plan.patterns.row(p) = (s == 0 ? 1.0 : -1.0) * vectors[i].transpose();
      plan.commands.row(p) = base.transpose() + options.amplitude * plan.patterns.row(p);
    }
  }
  const double stroke = dm.stroke;
  for (Eigen::Index p = 0; p < rows; ++p) {
    for (int a = 0; a < k; ++a) {
      if (std::abs(plan.commands(p, a)) > stroke) {
        throw InvalidArgument(Concat("--amplitude ", options.amplitude * 1e9, " nm: poke ", p,
                                     " asks actuator ", a, " for ", plan.commands(p, a) * 1e9,
                                     " nm, beyond the DM's stroke of +-", stroke * 1e9,
                                     " nm; lower the amplitude"));
      }
    }
  }
  return plan;
}

namespace {

// One attempt at poke p: returns the sums of its frames (the whole frame, or
// each of `regions` when not empty) and the read-back. Throws DeviceFault on
// any failure.
std::pair<std::vector<std::vector<double>>, Eigen::VectorXd> AttemptPoke(
    Camera& camera, DmDevice& dm, const Eigen::VectorXd& command, int poke, int attempt,
    const std::vector<Roi>& regions, const SequencerOptions& options,
    std::optional<std::uint64_t>* last_sequence) {
  AcquisitionTag tag{poke, -1, attempt};
  dm.SetTag(tag);
  dm.Apply(command);
  if (options.settle_time > 0) {
    std::this_thread::sleep_for(std::chrono::duration<double>(options.settle_time));
  }
  const Eigen::VectorXd read = dm.ReadBack();
  const double tolerance = options.readback_tolerance > 0 ? options.readback_tolerance : 1e-3 * dm.stroke();
  if (read.size() != command.size()) {
    throw DeviceFault("dm-readback", Concat("the DM reports ", read.size(), " actuators, expected ",
                                            command.size()));
  }
  std::vector<bool> dead(static_cast<size_t>(command.size()), false);
  for (int d : dm.dead_actuators()) {
    if (d >= 0 && d < command.size()) dead[static_cast<size_t>(d)] = true;
  }
  for (Eigen::Index a = 0; a < command.size(); ++a) {
    if (dead[static_cast<size_t>(a)]) continue;
    if (!std::isfinite(read[a]) || std::abs(read[a] - command[a]) > tolerance) {
      throw DeviceFault("stuck-actuator",
                        Concat("actuator ", a, " reads back ", read[a] * 1e9, " nm, commanded ",
                               command[a] * 1e9, " nm (tolerance ", tolerance * 1e9, " nm)"));
    }
  }
  const int nx = camera.settings().window.width > 0 ? camera.settings().window.width : camera.sensor_nx();
  const int ny = camera.settings().window.height > 0 ? camera.settings().window.height : camera.sensor_ny();
  std::vector<std::vector<double>> sums;
  if (regions.empty()) {
    sums.emplace_back(static_cast<size_t>(nx) * ny, 0.0);
  } else {
    for (const Roi& r : regions) sums.emplace_back(static_cast<size_t>(r.size) * r.size, 0.0);
  }
  for (int f = 0; f < options.frames_per_poke; ++f) {
    tag.frame = f;
    camera.SetTag(tag);
    std::vector<Frame> frames;
    if (regions.empty()) {
      frames.push_back(camera.Acquire(options.frame_timeout));
    } else {
      frames = camera.AcquireRegions(regions, options.frame_timeout);
    }
    // Every region of one read carries its frame's counter.
    const std::uint64_t sequence = frames.empty() ? 0 : frames.front().sequence;
    if (*last_sequence && sequence != **last_sequence + 1) {
      const std::uint64_t previous = **last_sequence;
      *last_sequence = sequence;
      throw DeviceFault("dropped", Concat("the frame counter jumped from ", previous, " to ",
                                          sequence, ": ", sequence - previous - 1,
                                          " frame(s) lost"));
    }
    *last_sequence = sequence;
    if (regions.empty()) {
      CheckFrame(frames.front(), nx, ny, camera.max_adu());
    } else {
      CheckRegions(frames, regions, nx, ny, camera.max_adu());
    }
    for (size_t r = 0; r < sums.size(); ++r) {
      std::vector<double>& sum = sums[r];
      const std::vector<float>& adu = frames[r].adu;
      for (size_t i = 0; i < sum.size(); ++i) sum[i] += adu[i];
    }
  }
  return {std::move(sums), read};
}

}  // namespace

AcquisitionSummary RunAcquisition(Camera& camera, DmDevice& dm, PokeWriter& writer,
                                  const AcquisitionPlan& plan, const SequencerOptions& options,
                                  const ProgressSink& progress) {
  options.Validate();
  const auto start = std::chrono::steady_clock::now();
  AcquisitionSummary summary;
  summary.planned = static_cast<int>(plan.commands.rows());
  summary.already_done = writer.num_completed();
  if (writer.num_planned() != summary.planned) {
    throw InvalidArgument(Concat("the poke file plans ", writer.num_planned(), " pokes, the plan ",
                                 summary.planned));
  }
  for (Eigen::Index p = 0; p < plan.commands.rows(); ++p) {
    CheckCommand(dm, plan.commands.row(p).transpose(), Concat("poke ", p));
  }
  if (camera.settings().window.width != 0) {
    throw InvalidArgument("acquire: the camera must read the whole sensor (the channel ROIs are "
                          "placed on the full detector); reset its window to 0 x 0");
  }
  // Without full frames only the channel ROIs are read (and stored).
  const std::vector<Roi> regions = writer.full_frames() ? std::vector<Roi>() : writer.rois();
  std::optional<std::uint64_t> last_sequence;
  for (int p = writer.num_completed(); p < summary.planned; ++p) {
    const Eigen::VectorXd command = plan.commands.row(p).transpose();
    for (int attempt = 1;; ++attempt) {
      try {
        auto [sums, read] = AttemptPoke(camera, dm, command, p, attempt, regions, options, &last_sequence);
        if (regions.empty()) {
          writer.Append(sums.front(), options.frames_per_poke, read, UtcNow());
        } else {
          writer.AppendRois(sums, options.frames_per_poke, read, UtcNow());
        }
        break;
      } catch (const DeviceFault& fault) {
        ++summary.faults;
        if (fault.frame_sequence()) last_sequence = *fault.frame_sequence();
        writer.RecordFault({p, attempt, fault.kind(), fault.what(), false});
        if (attempt >= options.max_attempts) {
          throw HardwareError(Concat(
              "poke ", p, " of ", summary.planned, " failed ", attempt, " time(s), last: ", fault.kind(),
              ": ", fault.what(), "; ",
              p == 0 ? std::string("no poke was completed") : Concat("pokes 0..", p - 1, " are kept"),
              ": fix the hardware and rerun with --resume"));
        }
      }
    }
    if (progress) {
      progress({"acquire: pokes", p + 1, summary.planned,
                summary.faults > 0 ? Concat(summary.faults, " fault(s) retried") : std::string()});
    }
  }
  summary.completed = writer.num_completed();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace nlcs::hw
