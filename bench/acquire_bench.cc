// Seconds per poke of the simulated camera on the lab scene
// (scenes/lab-f500.toml: 140 actuators, push-pull, 281 pokes; four 870-pixel
// ROIs on a 2448 x 2048 detector), issue 17 item 2. A plain timed program
// (one measurement takes a minute): it prints
//  * the baseline, timed in this process: the optics of one poke, i.e. the
//    four channels' matrix Collins products (SystemSimulator::ChannelElectrons);
//  * the camera (hw/simulated.h) per poke: a new DM command then one frame of
//    the whole sensor, one frame of a window on the first channel's ROI, and
//    one frame read as the four channel ROIs (Camera::AcquireRegions);
//  * `nlcs acquire`'s own path (hw::Acquire into a poke file in a temporary
//    folder, ROIs only) over the first POKES pokes of the plan;
// each with its ratio to the baseline. Measures, never asserts.
//
//   bench_acquire [POKES]   (default 8; 281 plays the whole plan)
#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <string>

#include "hw/acquire.h"
#include "hw/simulated.h"
#include "optics/collins_kernel.h"
#include "scene/parse.h"
#include "sim/system.h"

namespace {

using namespace nlcs;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Processor seconds of every thread of this process (a loaded machine's wall
// clock says little; on an idle one, wall = CPU / threads in the parallel parts).
double CpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

// The simulated back end with its plan cut to the first `pokes` pokes.
class FirstPokes : public hw::BackEnd {
 public:
  FirstPokes(std::unique_ptr<hw::BackEnd> inner, int pokes)
      : inner_(std::move(inner)), pokes_(pokes) {}
  hw::Camera& camera() override { return inner_->camera(); }
  hw::DmDevice& dm() override { return inner_->dm(); }
  hw::AcquisitionPlan Plan(const hw::PlanOptions& options) const override {
    hw::AcquisitionPlan plan = inner_->Plan(options);
    const Eigen::Index rows = std::min<Eigen::Index>(pokes_, plan.commands.rows());
    plan.commands = Eigen::MatrixXd(plan.commands.topRows(rows));
    plan.patterns = Eigen::MatrixXd(plan.patterns.topRows(rows));
    return plan;
  }
  std::vector<std::pair<std::string, std::int64_t>> seeds() const override {
    return inner_->seeds();
  }

 private:
  std::unique_ptr<hw::BackEnd> inner_;
  int pokes_;
};

}  // namespace

int main(int argc, char** argv) {
  const int pokes = argc > 1 ? std::max(2, std::atoi(argv[1])) : 8;
  const Scene scene = LoadScene(std::string(NLCS_SOURCE_DIR) + "/scenes/lab-f500.toml");

  auto start = Clock::now();
  std::unique_ptr<hw::BackEnd> back_end = hw::MakeSimulatedBackEnd(scene, {});
  const double setup = Seconds(start);
  const hw::AcquisitionPlan plan = back_end->Plan({});
  hw::Camera& camera = back_end->camera();
  hw::DmDevice& dm = back_end->dm();

  // Baseline: the optics of one poke, on the simulator the back end uses.
  const SystemSimulator sim(scene, 1);
  const double simulator_setup = Seconds(start) - setup;
  const RealArray<double> phase = sim.DmPhaseOf(plan.commands.row(1).transpose());
  sim.ChannelElectrons(phase);  // warm
  start = Clock::now();
  double cpu = CpuSeconds();
  const int repeats = 3;
  for (int r = 0; r < repeats; ++r) sim.ChannelElectrons(phase);
  const double optics = Seconds(start) / repeats;
  const double optics_cpu = (CpuSeconds() - cpu) / repeats;

  // The camera alone: a new command, then one full frame, per poke.
  const int n = std::min<int>(pokes, static_cast<int>(plan.commands.rows()));
  start = Clock::now();
  cpu = CpuSeconds();
  for (int p = 0; p < n; ++p) {
    dm.SetTag({p, -1, 1});
    dm.Apply(plan.commands.row(p).transpose());
    camera.SetTag({p, 0, 1});
    camera.Acquire(1.0);
  }
  const double full = Seconds(start) / n;
  const double full_cpu = (CpuSeconds() - cpu) / n;
  // A window on the first channel's ROI (the optics is cached: new commands again).
  const Roi roi = sim.layout().channels[0].roi;
  hw::CameraSettings window = camera.settings();
  window.window = {roi.x, roi.y, roi.size, roi.size};
  camera.Configure(window);
  start = Clock::now();
  cpu = CpuSeconds();
  for (int p = n; p < 2 * n && p < plan.commands.rows(); ++p) {
    dm.SetTag({p, -1, 1});
    dm.Apply(plan.commands.row(p).transpose());
    camera.SetTag({p, 0, 1});
    camera.Acquire(1.0);
  }
  const double windowed = Seconds(start) / n;
  const double windowed_cpu = (CpuSeconds() - cpu) / n;
  // The four channel ROIs as readout regions (what the sequencer reads without full frames).
  camera.Configure(hw::CameraSettings{{}, window.exposure, window.gain});
  std::vector<Roi> regions;
  for (const ChannelLayout& ch : sim.layout().channels) regions.push_back(ch.roi);
  start = Clock::now();
  cpu = CpuSeconds();
  int read = 0;  // new commands again: pokes 2n.. (from 1 if the plan is shorter)
  for (int p = 2 * n < plan.commands.rows() ? 2 * n : 1; read < n && p < plan.commands.rows(); ++p, ++read) {
    dm.SetTag({p, -1, 1});
    dm.Apply(plan.commands.row(p).transpose());
    camera.SetTag({p, 0, 1});
    camera.AcquireRegions(regions, 1.0);
  }
  const double in_regions = Seconds(start) / read;
  const double in_regions_cpu = (CpuSeconds() - cpu) / read;

  // nlcs acquire's path: the sequencer into a poke file.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("nlcs-bench-acquire-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  hw::AcquireRequest request;
  request.output = (dir / "pokes.h5").string();
  request.force = true;  // the disk check: a bench measures, the journal is removed below
  start = Clock::now();
  cpu = CpuSeconds();
  const hw::AcquireOutcome outcome = hw::Acquire(scene, request, [&](const Scene& s) {
    return std::make_unique<FirstPokes>(hw::MakeSimulatedBackEnd(s, {}), pokes);
  });
  const double acquire = Seconds(start);
  const double acquire_cpu = CpuSeconds() - cpu;
  const double file_bytes = static_cast<double>(std::filesystem::file_size(request.output));
  std::filesystem::remove_all(dir);

  std::printf(
      "lab-f500: %d ROIs of %d px on a %dx%d detector, %d-sample pupil, %dx oversampling, "
      "%d OpenMP threads, %s Collins products\n",
      static_cast<int>(sim.layout().channels.size()), roi.size, scene.detector.nx,
      scene.detector.ny, scene.simulation.pupil_samples, scene.simulation.pixel_oversample,
      omp_get_max_threads(), collins_kernel::InstructionSet());
  std::printf("set-up: simulated back end %.2f s, simulator %.2f s\n", setup, simulator_setup);
  std::printf("baseline: the optics of one poke (4 channels) %.3f s wall, %.3f s CPU\n", optics,
              optics_cpu);
  const auto line = [&](const char* what, double wall, double cpu_s) {
    std::printf("%s: per poke %.3f s wall (%.2f x baseline), %.3f s CPU (%.2f x)\n", what, wall,
                wall / optics, cpu_s, cpu_s / optics_cpu);
  };
  line("camera, new command + full frame", full, full_cpu);
  line(("camera, new command + " + std::to_string(roi.size) + "^2 window").c_str(), windowed,
       windowed_cpu);
  line("camera, new command + the 4 ROIs as regions", in_regions, in_regions_cpu);
  const int done = outcome.summary.completed;
  std::printf(
      "acquire (sequencer + poke file): %d pokes, %.2f s wall in all with set-up, file %.2f GB\n",
      done, acquire, file_bytes / 1e9);
  line("acquire", outcome.summary.seconds / done, acquire_cpu / done);
  return 0;
}
