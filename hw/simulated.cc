#include "hw/simulated.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "hw/dm_plugin.h"
#include "optics/fft.h"
#include "optics/zernike.h"
#include "scene/layout.h"
#include "sim/estimate.h"
#include "sim/pupil.h"

namespace nlcs::hw {

const std::vector<std::string>& FaultKinds() {
  static const std::vector<std::string> kinds = {"timeout", "dropped", "corrupted", "dm-refused",
                                                 "stuck-actuator"};
  return kinds;
}

FaultSpec ParseFaultSpec(const std::string& text) {
  const auto fail = [&](const std::string& why) -> FaultSpec {
    std::string kinds;
    for (const std::string& k : FaultKinds()) kinds += (kinds.empty() ? "" : ", ") + k;
    throw InvalidArgument(Concat("--inject-fault ", text, ": ", why, " (expected KIND@POKE or ",
                                 "KIND@POKExCOUNT, KIND one of ", kinds, ")"));
  };
  const size_t at = text.find('@');
  if (at == std::string::npos) return fail("no '@'");
  FaultSpec spec;
  spec.kind = text.substr(0, at);
  if (std::find(FaultKinds().begin(), FaultKinds().end(), spec.kind) == FaultKinds().end()) {
    return fail("unknown kind '" + spec.kind + "'");
  }
  const std::string rest = text.substr(at + 1);
  const size_t x = rest.find('x');
  const auto number = [&](const std::string& s, const char* what) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) {
      fail(Concat(what, " '", s, "' is not a non-negative integer"));
    }
    return std::stoi(s);
  };
  spec.poke = number(rest.substr(0, x), "poke");
  if (x != std::string::npos) {
    spec.count = number(rest.substr(x + 1), "count");
    if (spec.count < 1) fail("count must be >= 1");
  }
  return spec;
}

FaultInjector::FaultInjector(std::vector<FaultSpec> faults) : faults_(std::move(faults)) {}

bool FaultInjector::Fire(const std::string& kind, int poke) {
  int budget = 0;
  for (const FaultSpec& f : faults_) {
    if (f.kind == kind && f.poke == poke) budget += f.count;
  }
  int& fired = fired_[{kind, poke}];
  if (fired >= budget) return false;
  ++fired;
  return true;
}

int FaultInjector::Fired(const std::string& kind, int poke) const {
  const auto it = fired_.find({kind, poke});
  return it == fired_.end() ? 0 : it->second;
}

// ------------------------------------------------------------------ DM

SimulatedDm::SimulatedDm(const SystemSimulator& sim, std::shared_ptr<FaultInjector> faults)
    : sim_(sim), faults_(std::move(faults)) {
  if (sim.dm() == nullptr) {
    throw InvalidArgument(Concat("scene ", sim.scene().name,
                                 " has no [dm]: an acquisition pokes a "
                                 "deformable mirror, add a [dm] table"));
  }
  state_ = Eigen::VectorXd::Zero(sim.dm()->num_actuators());
}

std::string SimulatedDm::Describe() const {
  return Concat("simulated DM (", sim_.dm()->config().actuators_across, "x",
                sim_.dm()->config().actuators_across, ", ", num_actuators(), " actuators)");
}
int SimulatedDm::num_actuators() const { return sim_.dm()->num_actuators(); }
double SimulatedDm::stroke() const { return sim_.dm()->config().stroke; }
std::vector<int> SimulatedDm::dead_actuators() const { return sim_.dm()->config().dead_actuators; }

void SimulatedDm::Apply(const Eigen::VectorXd& command) {
  CheckCommand(*this, command, Concat("DM command for poke ", tag_.poke));
  if (faults_ && faults_->Fire("dm-refused", tag_.poke)) {
    throw DeviceFault("dm-refused", Concat("the DM refused the command (injected fault)"));
  }
  Eigen::VectorXd next = command;
  for (int k : dead_actuators()) next[k] = 0.0;
  if (faults_ && faults_->Fire("stuck-actuator", tag_.poke)) {
    Eigen::Index k = 0;
    (next - state_).cwiseAbs().maxCoeff(&k);
    next[k] = state_[k];
  }
  state_ = next;
}

// ------------------------------------------------------------------ camera

SimulatedCamera::SimulatedCamera(const SystemSimulator& sim, const DmDevice& dm,
                                 const SimulatedBenchOptions& options,
                                 std::shared_ptr<FaultInjector> faults)
    : sim_(sim), dm_(dm), options_(options), faults_(std::move(faults)) {
  settings_.exposure = sim.scene().detector.exposure;
  settings_.gain = sim.scene().detector.gain;
  detector_.emplace(sim.scene().detector);
}

std::string SimulatedCamera::Describe() const {
  return Concat("simulated camera ", sensor_nx(), "x", sensor_ny(), " (scene ", sim_.scene().name,
                options_.noiseless ? ", noiseless" : Concat(", noise seed ", options_.noise_seed),
                ")");
}
int SimulatedCamera::sensor_nx() const { return sim_.scene().detector.nx; }
int SimulatedCamera::sensor_ny() const { return sim_.scene().detector.ny; }
double SimulatedCamera::pixel_pitch() const { return sim_.scene().detector.pixel_pitch; }
double SimulatedCamera::bias_adu() const { return sim_.scene().detector.bias; }
double SimulatedCamera::max_adu() const { return detector_->MaxAdu(); }

void SimulatedCamera::Configure(const CameraSettings& settings) {
  settings.Validate(sensor_nx(), sensor_ny());
  DetectorConfig config = sim_.scene().detector;
  config.exposure = settings.exposure;
  config.gain = settings.gain;
  detector_.emplace(config);
  settings_ = settings;
}

Frame SimulatedCamera::Acquire(double timeout) {
  // What a camera's ROI readout does: only the window's pixels are made (the
  // whole sensor without one); off the channel ROIs they hold no light.
  const Window& w = settings_.window;
  const Window read = w.width == 0 ? Window{0, 0, sensor_nx(), sensor_ny()} : w;
  return std::move(Read({read}, timeout).front());
}

std::vector<Frame> SimulatedCamera::AcquireRegions(const std::vector<Roi>& regions, double timeout) {
  std::vector<Window> windows;
  for (const Roi& r : regions) windows.push_back({r.x, r.y, r.size, r.size});
  return Read(windows, timeout);
}

std::vector<Frame> SimulatedCamera::Read(const std::vector<Window>& windows, double timeout) {
  const int poke = tag_.poke;
  if (faults_ && faults_->Fire("timeout", poke)) {
    throw DeviceFault("timeout", Concat("no frame within ", timeout, " s (injected fault)"));
  }
  NLCS_CHECK(!windows.empty(), "a frame read as no window");
  const Eigen::VectorXd command = dm_.ReadBack();
  if (cached_command_.size() != command.size() || cached_command_ != command) {
    cached_channels_ = sim_.ChannelElectrons(sim_.DmPhaseOf(command));
    cached_command_ = command;
  }
  // The noise of each pixel is keyed by (seed, poke, frame) and its place on
  // the sensor: a window reads exactly the pixels of the whole frame.
  const std::uint64_t seed = options_.noise_seed;
  const std::uint64_t untagged = tag_.poke < 0 ? untagged_++ : 0;
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(poke + 1),
                    static_cast<std::uint32_t>(tag_.frame + 1),
                    static_cast<std::uint32_t>(untagged)};
  const std::uint64_t key = std::mt19937_64(seq)();
  sequence_ += (faults_ && faults_->Fire("dropped", poke)) ? 2 : 1;

  std::vector<Frame> frames(windows.size());
  for (size_t r = 0; r < windows.size(); ++r) {
    const Window& w = windows[r];
    NLCS_CHECK(w.x >= 0 && w.y >= 0 && w.width > 0 && w.height > 0 && w.x + w.width <= sensor_nx() &&
                   w.y + w.height <= sensor_ny(),
               "region (", w.x, ", ", w.y, ", ", w.width, "x", w.height, ") off the sensor");
    // Photo-electrons grow with the exposure; the scene's flux is per its exposure.
    const RealArray<double> electrons =
        sim_.WindowElectrons(cached_channels_, w.x, w.y, w.width, w.height) *
        (settings_.exposure / sim_.scene().detector.exposure);
    Frame& frame = frames[r];
    frame.width = w.width;
    frame.height = w.height;
    if (options_.noiseless) {
      frame.adu = detector_->ExposeNoiselessWindow(electrons, w.x, w.y);
    } else {
      const std::vector<std::uint16_t> adu = detector_->ExposeWindow(electrons, w.x, w.y, key);
      frame.adu.assign(adu.begin(), adu.end());
    }
    frame.sequence = sequence_;
  }
  if (faults_ && faults_->Fire("corrupted", poke)) {
    Frame& frame = frames.front();
    switch ((faults_->Fired("corrupted", poke) - 1) % 3) {
      case 0:
        frame.adu[frame.adu.size() / 2] = std::numeric_limits<float>::quiet_NaN();
        break;
      case 1:
        std::fill(frame.adu.begin(), frame.adu.end(), 0.0f);
        break;
      default:
        frame.adu.resize(frame.adu.size() / 2);
        frame.height /= 2;
        break;
    }
  }
  return frames;
}

SimulatedBench MakeSimulatedBench(const SystemSimulator& sim,
                                  const SimulatedBenchOptions& options) {
  SimulatedBench bench;
  bench.faults = std::make_shared<FaultInjector>(options.faults);
  bench.dm = std::make_unique<SimulatedDm>(sim, bench.faults);
  bench.camera = std::make_unique<SimulatedCamera>(sim, *bench.dm, options, bench.faults);
  return bench;
}

PlanDm PlanDmOf(const DeformableMirror& dm) {
  PlanDm plan;
  plan.num_actuators = dm.num_actuators();
  plan.stroke = dm.config().stroke;
  plan.zernike_command = [&dm](int noll, double amplitude) {
    const RealArray<double>& mask = dm.pupil_mask();
    RealArray<double> z = ZernikeOnGrid(noll, dm.pupil_grid(), 0.5 * dm.pupil_diameter());
    const double rms = std::sqrt((z * z * mask).sum() / mask.sum());
    z *= ReflectionFactor(dm.config().incidence_angle) * amplitude / rms;
    return Eigen::VectorXd(dm.FitWavefront(z).command);
  };
  return plan;
}

AcquisitionPlan MakePlan(const DeformableMirror& dm, const Eigen::VectorXd& base,
                         const PlanOptions& options) {
  return MakePlan(PlanDmOf(dm), base, options);
}

int SceneDmActuators(const Scene& scene) {
  if (!scene.dm.enabled) return 0;
  const DeformableMirror dm(scene.dm,
                            PupilGrid(scene.relay.beam_diameter, scene.simulation.pupil_samples),
                            scene.relay.beam_diameter);
  return dm.num_actuators();
}

namespace {

class SimulatedBackEnd : public BackEnd {
 public:
  // A plugin DM is opened (and checked) first: its failures cost no simulator.
  SimulatedBackEnd(const Scene& scene, const SimulatedBackEndOptions& options)
      : plugin_dm_(scene.dm.driver == "plugin" ? OpenPluginDm(scene) : nullptr), sim_(scene, 1),
        noiseless_(options.noiseless) {
    SimulatedBenchOptions bench;
    bench.noise_seed = scene.simulation.noise_seed;
    bench.noiseless = options.noiseless;
    bench.faults = options.faults;
    if (plugin_dm_) {
      bench_.faults = std::make_shared<FaultInjector>(bench.faults);
      bench_.camera = std::make_unique<SimulatedCamera>(sim_, *plugin_dm_, bench, bench_.faults);
    } else {
      bench_ = MakeSimulatedBench(sim_, bench);
    }
  }
  Camera& camera() override { return *bench_.camera; }
  DmDevice& dm() override { return plugin_dm_ ? *plugin_dm_ : *bench_.dm; }
  AcquisitionPlan Plan(const PlanOptions& options) const override {
    return MakePlan(*sim_.dm(), sim_.BaseCommand(), options);
  }
  std::vector<std::pair<std::string, std::int64_t>> seeds() const override {
    return {
        {"simulation.noise_seed", static_cast<std::int64_t>(sim_.scene().simulation.noise_seed)}};
  }
  bool integer_counts() const override { return !noiseless_; }  // noiseless: expected ADU

 private:
  std::unique_ptr<DmDevice> plugin_dm_;  // dm.driver = "plugin"
  SystemSimulator sim_;
  bool noiseless_ = false;
  SimulatedBench bench_;  // without a DM when plugin_dm_ drives the mirror
};

}  // namespace

std::unique_ptr<BackEnd> MakeSimulatedBackEnd(const Scene& scene, const SimulatedBackEndOptions& options) {
  if (!scene.dm.enabled) throw InvalidArgument("the scene has no [dm]: a calibration acquisition needs one");
  if (scene.dm.driver != "simulated") {
    for (const FaultSpec& f : options.faults) {
      if (f.kind == "dm-refused" || f.kind == "stuck-actuator") {
        throw InvalidArgument(Concat("--inject-fault ", f.kind, "@", f.poke, ": DM faults are injected into "
                                     "dm.driver = \"simulated\", this scene's DM is a plugin (", scene.dm.plugin,
                                     "); drop it or use the simulated driver"));
      }
    }
  }
  CheckResources(EstimateSimulation(scene, DeriveLayout(scene)), "the simulated bench", "", options.force);
  return std::make_unique<SimulatedBackEnd>(scene, options);
}

}  // namespace nlcs::hw
