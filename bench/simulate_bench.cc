// Frames per second of the full-system simulator at the paper's parameters
// (scenes/paper-sim-f300.toml: turbulence, 4 channels, noisy detector), beside
// the floor it cannot beat in the same run: the four channels' matrix-Collins
// products alone.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

#include "scene/parse.h"
#include "sim/system.h"

namespace {

using namespace nlcs;

const Scene& PaperScene() {
  static const Scene scene =
      LoadScene((std::filesystem::path(NLCS_SOURCE_DIR) / "scenes/paper-sim-f300.toml").string());
  return scene;
}

void BM_SimulateFrame(benchmark::State& state) {
  const SystemSimulator sim(PaperScene(), 64);
  std::mt19937_64 rng(1);
  int k = 0;
  for (auto _ : state) {
    SimulatedFrame frame = sim.Frame(k++ % 64, false, rng);
    benchmark::DoNotOptimize(frame.adu.data());
  }
  state.counters["frames_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

void BM_ChannelOperatorsOnly(benchmark::State& state) {
  const SystemSimulator sim(PaperScene(), 1);
  const RealArray<double> phase = sim.PupilPhase(0);
  for (auto _ : state) {
    std::vector<RealArray<double>> images = sim.ChannelElectrons(phase);
    benchmark::DoNotOptimize(images.data());
  }
  state.counters["frames_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_ChannelOperatorsOnly)->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK(BM_SimulateFrame)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
