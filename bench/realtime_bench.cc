// The real-time path (issue 7, item 3): reconstructions per second and
// latency percentiles of retrieval/realtime.h on frozen-flow frames of the
// lab-like loop scene (scenes/loop-lab.toml: 128^2 float grid, the
// binned camera), with the reconstruction error each achieves against the
// truth. A plain timed program; it measures and never asserts.
//
// Per frame ("frame -> DM increment"): the stretch of the four ROIs, the GS
// iterations, the unwrapped pupil phase and the control-matrix product
// dc = C y (C: actuators x pupil samples, float; random here, seeded, since
// only its size matters for time). Frames are noisy (seeded) open-loop
// turbulence, made and converted to float before timing: the camera delivers
// them binned. Baseline, timed in this process: the same FFTs alone (10 per
// GS iteration, in place, the same plans), the floor any GS on this grid pays.
//
// Runs: 1 thread (each frame warm-started from the previous one) and the
// 2-worker pipeline (RealtimePipeline: frame k on worker k mod 2, warm from
// frame k - 2; latency = submit to collect).
//
//   bench_realtime [ITERATIONS=5] [FRAMES=1000]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "optics/fft.h"
#include "optics/resample.h"
#include "retrieval/realtime.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * (v.size() - 1) + 0.5));
  return v[i];
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown CPU";
}

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

struct Stats {
  double rate = 0.0, p50 = 0.0, p99 = 0.0, max = 0.0, error_mean = 0.0, error_max = 0.0;
};

void Print(const char* name, const Stats& s, double fft_floor) {
  std::printf("%-34s %8.0f /s   p50 %6.3f ms  p99 %6.3f ms  max %6.3f ms   p50 / FFT floor %.2f   "
              "error %.4f waves RMS (worst %.4f)\n",
              name, s.rate, s.p50 * 1e3, s.p99 * 1e3, s.max * 1e3, s.p50 / fft_floor, s.error_mean, s.error_max);
}

}  // namespace

int main(int argc, char** argv) {
  const int iterations = argc > 1 ? std::atoi(argv[1]) : 5;
  const int num_frames = argc > 2 ? std::atoi(argv[2]) : 1000;
  if (iterations < 1 || num_frames < 20) {
    std::fprintf(stderr, "usage: bench_realtime [ITERATIONS >= 1] [FRAMES >= 20]\n");
    return 2;
  }
  const Scene scene = LoadScene(std::string(NLCS_SOURCE_DIR) + "/scenes/loop-lab.toml");
  std::printf("machine: %s, %u hardware threads, load average %s\n", CpuModel().c_str(),
              std::thread::hardware_concurrency(), LoadAverage().c_str());

  // Frames (untimed): noisy open-loop frozen flow, floats above dark; truth at the pupil samples.
  auto t = Clock::now();
  const SystemSimulator sim(scene, num_frames);
  const Sensor sensor(scene);
  const Grid grid = sensor.grid();
  const RealArray<double>& pupil = sensor.pupil();
  RealtimeOptions options;
  options.iterations = iterations;
  const RealtimeRetrieval retrieval(grid, scene.source.wavelength, sensor.RealtimeChannels(), pupil, options);
  const std::vector<int>& samples = retrieval.pupil_samples();
  const int m = static_cast<int>(samples.size()), k = sim.dm()->num_actuators();
  std::mt19937_64 noise(7);
  std::vector<std::vector<std::vector<float>>> frames(num_frames);
  std::vector<Eigen::VectorXd> truth(num_frames);
  double truth_rms = 0.0;
  for (int f = 0; f < num_frames; ++f) {
    const RealArray<double> phase = sim.PupilPhase(f);
    for (const RealArray<double>& roi : sim.ExposeChannels(sim.ChannelElectrons(phase), noise)) {
      frames[f].emplace_back(roi.data(), roi.data() + roi.size());
    }
    Image image(sim.pupil_grid());
    image.data = phase;
    const RealArray<double> on_grid = SampleScaled(image, grid, 1.0);
    truth[f].resize(m);
    for (int i = 0; i < m; ++i) truth[f](i) = on_grid.data()[samples[i]];
    truth[f].array() -= truth[f].mean();
    truth_rms += std::sqrt(truth[f].squaredNorm() / m) / (2 * M_PI) / num_frames;
  }
  auto pointers = [&](int f) {
    std::vector<const float*> p;
    for (const auto& roi : frames[f]) p.push_back(roi.data());
    return p;
  };
  std::printf("%s: %d x %d grid (float), %d pupil samples, %d channels (ROIs %d px), %d actuators; %d frames of "
              "noisy open-loop frozen flow (%.3f waves RMS on average) made in %.1f s\n",
              scene.name.c_str(), grid.nx, grid.ny, m, retrieval.num_channels(), retrieval.roi_size(0), k,
              num_frames, truth_rms, Since(t));
  std::printf("GS iterations per frame: %d warm-started (frame 0 cold: %d)\n\n", iterations,
              options.cold_iterations);

  std::mt19937_64 seeded(11);
  std::normal_distribution<float> normal(0.0f, 1e-9f);
  Eigen::MatrixXf control(k, m);
  for (Eigen::Index i = 0; i < control.size(); ++i) control.data()[i] = normal(seeded);
  Eigen::VectorXf command = Eigen::VectorXf::Zero(k);
  const float gain = 0.3f;
  auto error_waves = [&](const Eigen::VectorXf& phase, int f) {
    return std::sqrt((phase.cast<double>() - truth[f]).squaredNorm() / m) / (2 * M_PI);
  };

  // Baseline: the FFTs alone, 10 per iteration, on the same plans.
  const Fft2<float> fft(grid.ny, grid.nx, options.fft_rigor);
  ComplexArray<float> buffer = ComplexArray<float>::Constant(grid.ny, grid.nx, std::complex<float>(1e-3f, 0.0f));
  std::vector<double> floor_times;
  for (int f = 0; f < std::min(num_frames, 300); ++f) {
    t = Clock::now();
    for (int i = 0; i < 5 * iterations; ++i) {
      fft.Forward(buffer.data());
      fft.InverseUnscaled(buffer.data());
      buffer *= 1.0f / static_cast<float>(grid.nx * grid.ny);
    }
    floor_times.push_back(Since(t));
  }
  const double fft_floor = Percentile(floor_times, 50);
  std::printf("FFT-only floor: %d transforms of %dx%d complex float per frame, p50 %.3f ms (%.0f /s)\n\n",
              10 * iterations, grid.nx, grid.ny, fft_floor * 1e3, 1.0 / fft_floor);

  // One thread.
  {
    auto w = retrieval.NewWorkspace();
    Eigen::VectorXf phase;
    retrieval.Reconstruct(*w, pointers(0).data(), phase);  // cold, untimed
    std::vector<double> latency;
    double error_sum = 0.0, error_max = 0.0;
    int counted = 0;
    const auto start = Clock::now();
    for (int f = 1; f < num_frames; ++f) {
      const std::vector<const float*> images = pointers(f);
      t = Clock::now();
      retrieval.Reconstruct(*w, images.data(), phase);
      command.noalias() -= gain * (control * phase);
      latency.push_back(Since(t));
      if (f >= 10) {
        const double e = error_waves(phase, f);
        error_sum += e;
        error_max = std::max(error_max, e);
        ++counted;
      }
    }
    const double total = Since(start);
    Stats s{(num_frames - 1) / total, Percentile(latency, 50), Percentile(latency, 99),
            *std::max_element(latency.begin(), latency.end()), error_sum / counted, error_max};
    Print("1 thread, warm from frame k-1", s, fft_floor);
  }

  // Two workers, pipelined.
  {
    RealtimePipeline pipeline(retrieval, 2);
    Eigen::VectorXf phase;
    std::vector<Clock::time_point> submitted(num_frames);
    std::vector<double> latency;
    double error_sum = 0.0, error_max = 0.0;
    int counted = 0, collected = 0;
    // Frames 0 and 1 are each worker's cold frame: untimed.
    for (int f = 0; f < 2; ++f) pipeline.Submit(pointers(f).data());
    for (int f = 0; f < 2; ++f, ++collected) pipeline.Collect(phase);
    const auto start = Clock::now();
    auto collect = [&] {
      pipeline.Collect(phase);
      latency.push_back(Since(submitted[collected]));
      command.noalias() -= gain * (control * phase);
      if (collected >= 10) {
        const double e = error_waves(phase, collected);
        error_sum += e;
        error_max = std::max(error_max, e);
        ++counted;
      }
      ++collected;
    };
    for (int f = 2; f < num_frames; ++f) {
      if (f - collected >= 2) collect();
      const std::vector<const float*> images = pointers(f);
      submitted[f] = Clock::now();
      pipeline.Submit(images.data());
    }
    while (collected < num_frames) collect();
    const double total = Since(start);
    Stats s{(num_frames - 2) / total, Percentile(latency, 50), Percentile(latency, 99),
            *std::max_element(latency.begin(), latency.end()), error_sum / counted, error_max};
    Print("2 workers, warm from frame k-2", s, fft_floor);
  }
  std::printf("\n(command norm %.3g: keeps the control product from being optimised away)\n", command.norm());
  return 0;
}
