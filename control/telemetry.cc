#include "control/telemetry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <vector>

#include "io/h5.h"
#include "core/error.h"
#include "scene/parse.h"

namespace nlcs {
namespace {

using U = std::uint64_t;

// One value per frame, its dimension scaled by the frame times `time`.
template <typename T>
void Series(const h5::Group& g, const std::string& name, const std::vector<T>& v, const std::string& units,
            const h5::Dataset& time) {
  const h5::Dataset d = g.Write(name, v.data(), {U(v.size())}, false);
  d.SetAttribute("units", units);
  d.AttachScale(time, 0);
}

void WriteAll(const h5::File& f, const LoopRecord& r) {
  const LoopResult& res = r.result;
  const h5::Group entry = CreateNlcsEntry(f, kLoopSchema, kLoopSchemaVersion, r.provenance.nlcs_version);
  const LoopOptions& o = r.options;
  entry.SetAttribute("gain", o.gain);
  entry.SetAttribute("leak", o.leak);
  entry.SetAttribute("delay_frames", o.delay);
  entry.SetAttribute("open_loop", r.open_loop ? 1 : 0);
  entry.SetAttribute("noiseless", o.noiseless ? 1 : 0);
  entry.SetAttribute("noise_seed", static_cast<std::int64_t>(o.noise_seed));
  entry.SetAttribute("frames_requested", o.num_frames);
  entry.SetAttribute("frames_run", static_cast<std::int64_t>(res.frames.size()));
  entry.SetAttribute("frame_rate_hz", r.frame_rate);
  entry.SetAttribute("wavelength_m", res.wavelength);
  entry.SetAttribute("diverged", res.diverged ? 1 : 0);
  entry.SetAttribute("diverged_at", res.diverged_at);
  entry.SetAttribute("divergence_reason", res.divergence_reason);
  entry.SetAttribute("seconds", res.seconds);
  entry.SetAttribute("sensor", r.sensor);
  entry.SetAttribute("sensor_iterations", r.sensor_iterations);

  const double nm_per_rad = res.wavelength / (2.0 * M_PI) * 1e9;
  std::vector<double> rad, waves, nm, open, open_nm, fitting, strehl, measured, seconds;
  std::vector<std::int64_t> iterations, saturated;
  for (const LoopFrame& t : res.frames) {
    rad.push_back(t.residual_rms);
    waves.push_back(t.residual_rms / (2.0 * M_PI));
    nm.push_back(t.residual_rms * nm_per_rad);
    open.push_back(t.open_loop_rms);
    open_nm.push_back(t.open_loop_rms * nm_per_rad);
    fitting.push_back(t.fitting_rms);
    strehl.push_back(t.strehl);
    measured.push_back(t.measured_rms);
    seconds.push_back(t.seconds);
    iterations.push_back(t.iterations);
    saturated.push_back(t.saturated);
  }
  // The default plot: the residual (and the open loop's beside it) against time.
  entry.SetAttribute("default", "telemetry");
  const h5::Group g = entry.CreateGroup("telemetry", "NXdata");
  g.SetAttribute("axis", "frame");
  g.SetAttribute("time_step_s", 1.0 / r.frame_rate);
  g.SetAttribute("signal", "residual_rms_nm");
  g.SetAttribute("auxiliary_signals", std::vector<std::string>{"open_loop_rms_nm"});
  g.SetAttribute("axes", std::vector<std::string>{"time"});
  std::vector<double> times(res.frames.size());
  for (size_t k = 0; k < times.size(); ++k) times[k] = static_cast<double>(k) / r.frame_rate;
  const h5::Dataset time = g.Write("time", times.data(), {U(times.size())}, false);
  time.SetAttribute("units", "s");
  time.SetAttribute("description", "frame k is at time k / frame_rate_hz");
  Series(g, "residual_rms_rad", rad, "rad", time);
  Series(g, "residual_rms_waves", waves, "waves", time);
  Series(g, "residual_rms_nm", nm, "nm", time);
  Series(g, "open_loop_rms_rad", open, "rad", time);
  Series(g, "open_loop_rms_nm", open_nm, "nm", time);
  Series(g, "fitting_rms_rad", fitting, "rad", time);  // -1 = not computed
  Series(g, "strehl", strehl, "1", time);
  Series(g, "measured_rms_rad", measured, "rad", time);
  Series(g, "iterations", iterations, "1", time);
  Series(g, "retrieval_seconds", seconds, "s", time);
  Series(g, "saturated_actuators", saturated, "1", time);

  // Eigen is column-major: copy into row-major (frame, actuator) order.
  const Eigen::MatrixXd& c = res.commands;
  std::vector<double> rows(static_cast<size_t>(c.size()));
  for (Eigen::Index i = 0; i < c.rows(); ++i) {
    for (Eigen::Index j = 0; j < c.cols(); ++j) rows[static_cast<size_t>(i * c.cols() + j)] = c(i, j);
  }
  const h5::Dataset dm = entry.Write("dm_command", rows.data(), {U(c.rows()), U(c.cols())});
  dm.SetAttribute("units", "m");
  dm.SetAttribute("plane", "DM surface, per active actuator");
  dm.AttachScale(time, 0);

  if (res.mean_residual.size() > 0) {
    const h5::Dataset mean = entry.Write("mean_residual_phase", res.mean_residual.data(),
                                         {U(res.mean_residual.rows()), U(res.mean_residual.cols())});
    mean.SetAttribute("units", "rad");
    mean.SetAttribute("pitch_m", r.pupil_pitch);
    mean.SetAttribute("plane", "pupil");
    mean.SetAttribute("z_m", 0.0);
    mean.SetAttribute("mean_from", res.mean_from);
  }
  entry.WriteString("scene", r.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, r.provenance);
}

}  // namespace

void WriteLoopTelemetry(const OutputTarget& target, const LoopRecord& record) {
  h5::WriteAtomically(target, [&](const h5::File& f) { WriteAll(f, record); });
}

LoopSummary ReadLoopSummary(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  CheckNlcsSchema(f, path, kLoopSchema, kLoopSchemaVersion, "loop telemetry file");
  const h5::Group entry = f.OpenGroup("entry");
  LoopSummary s;
  s.gain = entry.DoubleAttribute("gain");
  s.leak = entry.DoubleAttribute("leak");
  s.delay_frames = static_cast<int>(entry.IntAttribute("delay_frames"));
  s.open_loop = entry.IntAttribute("open_loop") != 0;
  s.noiseless = entry.IntAttribute("noiseless") != 0;
  s.frames_requested = static_cast<int>(entry.IntAttribute("frames_requested"));
  s.frames_run = static_cast<int>(entry.IntAttribute("frames_run"));
  s.frame_rate = entry.DoubleAttribute("frame_rate_hz");
  s.wavelength = entry.DoubleAttribute("wavelength_m");
  s.diverged = entry.IntAttribute("diverged") != 0;
  s.diverged_at = static_cast<int>(entry.IntAttribute("diverged_at"));
  s.divergence_reason = entry.StringAttribute("divergence_reason");
  s.seconds = entry.DoubleAttribute("seconds");
  s.sensor = entry.StringAttribute("sensor");
  s.sensor_iterations = static_cast<int>(entry.IntAttribute("sensor_iterations"));
  const h5::Group g = entry.OpenGroup("telemetry");
  auto series = [&](const char* name) {
    const h5::Dataset d = g.OpenDataset(name);
    std::vector<double> v = d.Read<double>();
    if (v.size() != static_cast<size_t>(std::max(0, s.frames_run))) {
      throw IoError(Concat(d.Where(), ": ", v.size(), " value(s) for frames_run = ", s.frames_run,
                           " frame(s); the file is damaged: make it again"));
    }
    return v;
  };
  s.residual_rms_nm = series("residual_rms_nm");
  s.open_loop_rms_nm = series("open_loop_rms_nm");
  s.strehl = series("strehl");
  const h5::Dims dm = entry.OpenDataset("dm_command").Shape();
  if (dm.size() == 2) s.num_actuators = static_cast<int>(dm[1]);
  const std::string scene = entry.OpenDataset("scene").ReadString();
  // The file has no title: the name is the stored scene's (verify.h reports a scene that does not parse).
  try {
    if (!scene.empty()) s.scene_name = ParseSceneText(scene, path + ":/entry/scene", {}, ".", RoiRule::kReport).name;
  } catch (const InputError&) {
  }
  s.provenance = ReadProvenance(entry);
  return s;
}

}  // namespace nlcs
