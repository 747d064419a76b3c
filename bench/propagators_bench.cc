// Propagator throughput next to the raw FFT it is built on (issue 2).
//
// Each propagator's ForwardInPlace is timed at N x N = 256, 512, 1024, in
// double and float, with 1 and 2 FFTW threads, next to an Fft2 Forward +
// InverseUnscaled pair at the same size, precision and thread count. Only the
// propagation is timed (manual timing around the call): the input field is
// re-copied before every iteration outside the clock, for the FFT pair too.
// Propagators are built, and their FFTW plans measured (each propagator is
// set to FftRigor::kMeasure, as is the FFT pair), before any timing.
//
// Counter x_fft = propagator time / FFT-pair time. The pair is timed in the
// same iterations as the propagator (alternating calls), so the slow drifts
// of a shared VM cancel in the ratio; fft_pair rows time the pair alone.
// After the run a markdown table is printed (docs/performance.md).
// Benchmarks measure; they never assert (STYLE.md habit 14).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "optics/abcd.h"
#include "optics/fft.h"
#include "optics/field.h"
#include "optics/propagator.h"

namespace nlcs {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kWavelength = 633e-9;  // m, HeNe
constexpr double kPitch = 4e-6;         // m
constexpr double kDistance = 0.1;       // m, free-space propagators
constexpr double kFocalLength = 0.3;    // m, Fraunhofer lens
constexpr int kSizes[] = {256, 512, 1024};
constexpr int kThreadCounts[] = {1, 2};
constexpr FftRigor kRigor = FftRigor::kMeasure;  // planning happens before timing: the fastest plans are free
// Manual seconds per benchmark; keeps the whole program near two minutes on 2 cores.
constexpr double kMinTime = 0.2;

enum class Method {
  kFftPair,
  kFresnelTransferFunction,
  kAngularSpectrumDefault,  // band-limited, 2x padded
  kAngularSpectrumPlain,    // band_limit = false, pad_factor = 1
  kFresnelSingleFft,
  kFraunhofer,
  kMatrixCollins,
};

constexpr Method kMethods[] = {
    Method::kFftPair,
    Method::kFresnelTransferFunction,
    Method::kAngularSpectrumDefault,
    Method::kAngularSpectrumPlain,
    Method::kFresnelSingleFft,
    Method::kFraunhofer,
    Method::kMatrixCollins,
};

// Short id for benchmark names (filter-friendly: no spaces or parentheses).
const char* MethodId(Method method) {
  switch (method) {
    case Method::kFftPair:
      return "fft_pair";
    case Method::kFresnelTransferFunction:
      return "fresnel_tf";
    case Method::kAngularSpectrumDefault:
      return "as_bandlimited_pad2";
    case Method::kAngularSpectrumPlain:
      return "as_plain";
    case Method::kFresnelSingleFft:
      return "fresnel_single_fft";
    case Method::kFraunhofer:
      return "fraunhofer";
    case Method::kMatrixCollins:
      return "matrix_collins";
  }
  return "?";
}

struct Case {
  Method method;
  int threads;
  int n;
};

template <typename T>
const char* PrecisionName() {
  return sizeof(T) == sizeof(double) ? "double" : "float";
}

// One row of the summary table; written by the last (reported) run of a benchmark.
struct Row {
  std::string propagator;
  std::string precision;
  int threads = 0;
  int n = 0;
  double seconds = 0.0;  // per Forward
  double x_fft = 0.0;
};

std::vector<std::string>& RowOrder() {
  static std::vector<std::string> order;
  return order;
}
std::map<std::string, Row>& Rows() {
  static std::map<std::string, Row> rows;
  return rows;
}

double Seconds(Clock::time_point start, Clock::time_point stop) {
  return std::chrono::duration<double>(stop - start).count();
}

// Uniform random amplitude and phase inside a disk of diameter N/2 (room for
// the propagated spread), zero outside; seeded so every run sees the same field.
template <typename T>
BasicField<T> RandomDiskField(int n) {
  BasicField<T> field(Grid::Square(n, kPitch), kWavelength);
  std::mt19937 rng(20240601u + static_cast<unsigned>(n));
  std::uniform_real_distribution<double> amplitude(0.0, 1.0);
  std::uniform_real_distribution<double> phase(-std::numbers::pi, std::numbers::pi);
  const double radius = 0.25 * field.grid.ExtentX();
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = field.grid.X(j);
      const double y = field.grid.Y(i);
      if (x * x + y * y > radius * radius) continue;
      field.data(i, j) = std::complex<T>(std::polar(amplitude(rng), phase(rng)));
    }
  }
  return field;
}

template <typename T>
std::unique_ptr<Propagator<T>> MakeBenchPropagator(Method method, const Grid& grid) {
  switch (method) {
    case Method::kFresnelTransferFunction:
      return std::make_unique<FresnelTransferFunction<T>>(grid, kWavelength, kDistance);
    case Method::kAngularSpectrumDefault:
      return std::make_unique<AngularSpectrum<T>>(grid, kWavelength, kDistance);
    case Method::kAngularSpectrumPlain:
      return std::make_unique<AngularSpectrum<T>>(
          grid, kWavelength, kDistance,
          AngularSpectrumOptions{.band_limit = false, .pad_factor = 1});
    case Method::kFresnelSingleFft:
      return std::make_unique<FresnelSingleFft<T>>(grid, kWavelength, kDistance);
    case Method::kFraunhofer:
      return std::make_unique<Fraunhofer<T>>(grid, kWavelength, kFocalLength);
    case Method::kMatrixCollins:
      return std::make_unique<MatrixCollins<T>>(grid, grid, kWavelength, FreeSpace(kDistance),
                                                kDistance);
    case Method::kFftPair:
      break;
  }
  return nullptr;
}

// The objects of the benchmark that ran last, kept across the runner's
// repeated calls of one benchmark so construction and planning happen once.
template <typename T>
struct Prepared {
  std::string name;
  BasicField<T> input;
  std::unique_ptr<Propagator<T>> propagator;  // null for the FFT pair alone
  std::unique_ptr<Fft2<T>> fft;               // N x N, the x_fft baseline
};

template <typename T>
Prepared<T>& Prepare(const std::string& name, const Case& c) {
  static Prepared<T> slot;
  if (slot.name == name) return slot;
  slot = Prepared<T>{};  // free the previous benchmark's kernels first
  slot.input = RandomDiskField<T>(c.n);
  slot.fft = std::make_unique<Fft2<T>>(c.n, c.n, kRigor);  // the propagators' plans
  if (c.method != Method::kFftPair) {
    slot.propagator = MakeBenchPropagator<T>(c.method, slot.input.grid);
    slot.propagator->set_fft_rigor(kRigor);
    // Propagators fetch their Fft2 plans on first use: warm up so planning is never timed.
    BasicField<T> warm = slot.input;
    slot.propagator->ForwardInPlace(warm);
  }
  slot.name = name;
  return slot;
}

// Seconds of one Forward + InverseUnscaled pair on a fresh copy of `input`
// (the copy is untimed: the unscaled pair grows the data by N every call).
template <typename T>
double TimeFftPair(const Fft2<T>& fft, const ComplexArray<T>& input, ComplexArray<T>& work) {
  work = input;
  const auto start = Clock::now();
  fft.Forward(work.data());
  fft.InverseUnscaled(work.data());
  const auto stop = Clock::now();
  benchmark::DoNotOptimize(work.data());
  return Seconds(start, stop);
}

template <typename T>
void RunCase(benchmark::State& state, const std::string& name, const Case& c) {
  // Propagators build their Fft2 per call from the current setting, so set it every run.
  SetFftThreads(c.threads);
  Prepared<T>& prepared = Prepare<T>(name, c);
  ComplexArray<T> pair_work = prepared.input.data;
  double total = 0.0;       // timed seconds, this benchmark
  double pair_total = 0.0;  // the FFT pair's seconds in the same iterations
  std::string label = "fft-pair";
  if (c.method == Method::kFftPair) {
    for (auto _ : state) {
      const double seconds = TimeFftPair(*prepared.fft, prepared.input.data, pair_work);
      state.SetIterationTime(seconds);
      total += seconds;
    }
    pair_total = total;
  } else {
    label = prepared.propagator->Name();
    BasicField<T> work = prepared.input;
    for (auto _ : state) {
      // Untimed pair first: a pair right after a long single-threaded call (matrix
      // products, padding copies) ran up to 3x slower with 2 threads here.
      TimeFftPair(*prepared.fft, prepared.input.data, pair_work);
      pair_total += TimeFftPair(*prepared.fft, prepared.input.data, pair_work);
      work = prepared.input;  // untimed: Forward may change the grid or reallocate
      const auto start = Clock::now();
      prepared.propagator->ForwardInPlace(work);
      const auto stop = Clock::now();
      benchmark::DoNotOptimize(work.data.data());
      state.SetIterationTime(Seconds(start, stop));
      total += Seconds(start, stop);
    }
  }
  const double iterations = static_cast<double>(state.iterations());
  const double x_fft = total / pair_total;
  state.counters["x_fft"] = x_fft;
  state.counters["fft_pair_ms"] = 1e3 * pair_total / iterations;
  state.SetLabel(label);
  Rows()[name] = Row{label, PrecisionName<T>(), c.threads, c.n, total / iterations, x_fft};
}

template <typename T>
void RegisterAll() {
  for (int threads : kThreadCounts) {
    for (int n : kSizes) {
      // Grouped by threads and N so each group's FFTW plans are measured together.
      for (Method method : kMethods) {
        const Case c{method, threads, n};
        const std::string name = std::string(MethodId(method)) + "/" + PrecisionName<T>() +
                                 "/threads:" + std::to_string(threads) + "/N:" + std::to_string(n);
        RowOrder().push_back(name);
        auto* bench = benchmark::RegisterBenchmark(
            name.c_str(), [name, c](benchmark::State& state) { RunCase<T>(state, name, c); });
        bench->UseManualTime()->Unit(benchmark::kMillisecond);
        // Two N^3 matrix products: about a second per call at 1024, so few iterations.
        // The padded angular spectrum at 1024 (~0.25 s) would get one iteration from kMinTime.
        if (method == Method::kMatrixCollins && n >= 1024) {
          bench->Iterations(3);
        } else if (method == Method::kMatrixCollins && n >= 512) {
          bench->Iterations(10);
        } else if (method == Method::kAngularSpectrumDefault && n >= 1024) {
          bench->Iterations(5);
        } else {
          bench->MinTime(kMinTime);
        }
      }
    }
  }
}

// Grouped by propagator so scaling in N, threads and precision reads down a block.
void PrintTable(double wall_seconds) {
  std::vector<std::string> order;
  for (Method method : kMethods) {
    for (const std::string& name : RowOrder()) {
      if (name.starts_with(std::string(MethodId(method)) + "/") && Rows().contains(name)) {
        order.push_back(name);
      }
    }
  }
  std::printf("\n| propagator | precision | threads | N | ms | ratio to FFT pair |\n");
  std::printf("|---|---|---:|---:|---:|---:|\n");
  for (const std::string& name : order) {
    const Row& row = Rows().at(name);
    std::printf("| %s | %s | %d | %d | %.3f | %.2f |\n", row.propagator.c_str(),
                row.precision.c_str(), row.threads, row.n, 1e3 * row.seconds, row.x_fft);
  }
  std::printf("\nTotal wall time: %.1f s\n", wall_seconds);
}

}  // namespace
}  // namespace nlcs

int main(int argc, char** argv) {
  const auto start = nlcs::Clock::now();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  nlcs::RegisterAll<double>();
  nlcs::RegisterAll<float>();
  benchmark::RunSpecifiedBenchmarks();
  nlcs::PrintTable(nlcs::Seconds(start, nlcs::Clock::now()));
  benchmark::Shutdown();
  return 0;
}
