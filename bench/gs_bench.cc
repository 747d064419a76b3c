// Multi-plane Gerchberg-Saxton cost per iteration next to its FFT floor (issue 5, item 7).
//
// For N x N = 128, 256, 512, 1024, in float and double, with 1 FFTW thread:
//  * gs: MultiPlaneRetrieval<T>::Run() with algorithm "gs", kIterations
//    iterations and tolerance 0 (so it never stops early), on 4 synthetic
//    free-space planes. Per GS iteration that is 5 hops (pupil -> p0 -> p1 ->
//    p2 -> p3 -> pupil), each a Forward + InverseUnscaled FFT and a complex
//    multiply, 4 amplitude replacements and the pupil amplitude constraint.
//    The whole Run() is timed (start field, result phase and amplitude
//    included) and divided by kIterations.
//    The retrieval runs with its default, timed plans (RetrievalOptions::
//    fft_rigor = kMeasure; optics/fft.h).
//  * gs estimate: the same retrieval on FFTW_ESTIMATE plans, which repeat
//    from run to run without a wisdom store; x_estimate = gs estimate / gs
//    is what they would cost.
//  * fft-only: the same number of in-place transforms per iteration, 10 (5 x
//    Forward + InverseUnscaled), with Fft2<T>(N, N, kRigor), which fetches
//    the very FFTW plans the retrieval uses. Each block of 10
//    transforms starts from a fresh copy of the pupil field (untimed copy: the
//    unscaled pairs grow the data by N^2 each), kIterations blocks per
//    benchmark iteration. This is the floor issue 5 sets the 1.15x target on.
//  * fft-band: the retrieval's own transforms. It runs the first forward and
//    the last inverse of an iteration (the two at the pupil plane) as
//    Fft2Band transforms over the pupil's rows (half the grid here), so this
//    floor is lower; GS / fft-band is the GS's own overhead.
//  * gs marginal: a second retrieval object with 1 iteration is timed too;
//    (t(kIterations) - t(1)) / (kIterations - 1) is the cost of one more
//    iteration with Run()'s set-up and result conversion taken out.
//  * parts: for attribution, the GS loop's non-FFT work, calling the very
//    kernels solver.cc calls (retrieval/internal/gs_kernels.h): the 5
//    separable hop multiplies, the 4 amplitude replacements with their misfit
//    sums (unit weights, as here, skip the weight array) and the pupil
//    constraint (over the pupil's rows, as in the solver), each timed on its
//    own from a fresh copy of a field that is non-zero everywhere; the
//    breakdown adds them to the fft-band floor.
// All four are timed in the same benchmark iterations, alternating, so slow
// drifts of a shared machine cancel in the ratios (counters x_fft and
// x_fft_marginal = GS / FFT-only, x_fft_band = GS / fft-band; x_fft_median
// and x_fft_marginal_median are the medians of each benchmark iteration's own
// ratios, which a short burst of load from another tenant of a shared VM
// moves less than it moves the ratio of the totals). The benchmark's Time
// column is GS ms per iteration. Retrieval objects are built, and FFTW plans made, before any
// timing, and each is run once untimed (first touch of its work buffers).
// After the run a markdown table is printed (docs/performance.md).
//
// Inputs: wavelength 633 nm, pitch 16 um at every N, planes at
// z_eff = 0.15, 0.2625, 0.45, 0.825 m with weight 1 everywhere, amplitudes a
// Gaussian envelope times exp of a sum of 8 random low-frequency cosines
// (splitmix64, fixed seeds; bench/gs_reference.py builds the same arrays),
// unit power; pupil amplitude a disk of diameter N/2 samples.
// Benchmarks measure; they never assert (STYLE.md habit 14).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "optics/fft.h"
#include "optics/grid.h"
#include "retrieval/internal/gs_kernels.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"

namespace nlcs {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kWavelength = 633e-9;  // m
constexpr double kPitch = 16e-6;        // m, at every N
constexpr double kZ[] = {0.15, 0.2625, 0.45, 0.825};  // m, z_eff of the 4 planes
constexpr int kIterations = 20;        // GS iterations per Run()
constexpr int kTransformsPerIteration = 2 * (std::size(kZ) + 1);  // 5 hops x (forward + inverse)
constexpr int kSizes[] = {128, 256, 512, 1024};
const FftRigor kRigor = RetrievalOptions{}.fft_rigor;  // the retrieval's default plans

// Benchmark iterations (each = one 20-iteration Run, one 1-iteration Run and
// 20 FFT-only blocks); sized so the program stays well under 3 minutes.
int BenchIterations(int n) {
  switch (n) {
    case 128: return 60;
    case 256: return 16;
    case 512: return 5;
    default: return 2;
  }
}

template <typename T>
const char* PrecisionName() {
  return sizeof(T) == sizeof(double) ? "double" : "float";
}

double Seconds(Clock::time_point start, Clock::time_point stop) {
  return std::chrono::duration<double>(stop - start).count();
}

// splitmix64: tiny, and identical in bench/gs_reference.py.
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t Next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

// Normalised coordinate of sample k: (k - n/2) / n in [-0.5, 0.5).
double Normalised(int k, int n) { return static_cast<double>(k - n / 2) / n; }

// A smooth, positive, unit-power amplitude: Gaussian envelope (sigma grows with
// the plane index) times exp(0.5 s), s a sum of 8 random cosines of up to 6
// cycles across the grid, divided by sqrt(8).
RealArray<double> SmoothAmplitude(int n, int plane) {
  SplitMix64 rng{20260601u + static_cast<std::uint64_t>(plane)};
  constexpr int kModes = 8;
  double fx[kModes], fy[kModes], phase[kModes];
  for (int m = 0; m < kModes; ++m) {
    fx[m] = 12.0 * (rng.Uniform() - 0.5);
    fy[m] = 12.0 * (rng.Uniform() - 0.5);
    phase[m] = 2.0 * std::numbers::pi * rng.Uniform();
  }
  const double sigma = 0.15 + 0.03 * plane;
  RealArray<double> a(n, n);
  for (int i = 0; i < n; ++i) {
    const double y = Normalised(i, n);
    for (int j = 0; j < n; ++j) {
      const double x = Normalised(j, n);
      double s = 0.0;
      for (int m = 0; m < kModes; ++m) {
        s += std::cos(2.0 * std::numbers::pi * (fx[m] * x + fy[m] * y) + phase[m]);
      }
      a(i, j) = std::exp(-(x * x + y * y) / (2.0 * sigma * sigma)) *
                std::exp(0.5 * s / std::sqrt(double(kModes)));
    }
  }
  return a / std::sqrt(a.square().sum());
}

std::vector<Plane> MakePlanes(int n) {
  std::vector<Plane> planes;
  for (int p = 0; p < static_cast<int>(std::size(kZ)); ++p) {
    Plane plane;
    plane.name = "p" + std::to_string(p);
    plane.z_eff = kZ[p];
    plane.amplitude = SmoothAmplitude(n, p);
    plane.weight = RealArray<double>::Ones(n, n);
    planes.push_back(std::move(plane));
  }
  return planes;
}

// 1 inside a disk of diameter N/2 samples, 0 outside (the retrieval normalises it).
RealArray<double> DiskPupil(int n) {
  RealArray<double> a(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = Normalised(j, n), y = Normalised(i, n);
      a(i, j) = x * x + y * y <= 0.25 * 0.25 ? 1.0 : 0.0;
    }
  }
  return a;
}

struct Row {
  int n = 0;
  std::string precision;
  double gs_ms = 0.0;        // per GS iteration, Run() / kIterations
  double fft_ms = 0.0;       // per block of 10 transforms
  double band_ms = 0.0;      // the same with the retrieval's two pupil-plane band transforms
  double marginal_ms = 0.0;  // per extra GS iteration
  double estimate_ms = 0.0;  // per GS iteration on FFTW_ESTIMATE plans
  double hop_ms = 0.0, project_ms = 0.0, pupil_ms = 0.0;  // parts
  int iterations_done = 0;   // GS iterations Run() reported (should be kIterations)
  // Medians over the benchmark iterations of each one's own GS / FFT-only
  // ratio (whole Run() and marginal): a burst of load from another tenant
  // of the machine moves one round's ratio, not the median.
  double median_ratio = 0.0, median_marginal_ratio = 0.0;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 == 1 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

std::vector<std::string>& RowOrder() {
  static std::vector<std::string> order;
  return order;
}
std::map<std::string, Row>& Rows() {
  static std::map<std::string, Row> rows;
  return rows;
}

// The objects of the benchmark that ran last, kept across the runner's calls.
template <typename T>
struct Prepared {
  std::string name;
  RealArray<double> start;  // flat start phase
  std::unique_ptr<MultiPlaneRetrieval<T>> gs;     // kIterations
  std::unique_ptr<MultiPlaneRetrieval<T>> gs_one; // 1 iteration
  std::unique_ptr<MultiPlaneRetrieval<T>> gs_estimate;  // kIterations, FFTW_ESTIMATE plans
  std::unique_ptr<Fft2<T>> fft;
  std::unique_ptr<Fft2Band<T>> band;  // the pupil's rows, as the retrieval takes them
  ComplexArray<T> fft_input, fft_work;
  // Parts: the solver's arrays rebuilt here (its Prepared is private).
  std::vector<std::vector<std::complex<T>>> hop_y, hop_x;
  std::vector<RealArray<T>> amplitude, weight;
  RealArray<T> pupil;
  ComplexArray<T> part_input, part_work;
};

// solver.cc's separable hop: exp(-i pi lambda z fy^2) / N (y) and exp(-i pi lambda z fx^2) (x),
// FFT order.
template <typename T>
void SeparableHop(int n, double z, std::vector<std::complex<T>>* hy, std::vector<std::complex<T>>* hx) {
  hy->resize(n);
  hx->resize(n);
  for (int k = 0; k < n; ++k) {
    const double f = FftFrequency(k, n) / (n * kPitch);
    const double phase = -std::numbers::pi * kWavelength * z * f * f;
    (*hy)[k] = std::complex<T>(std::polar(1.0 / (double(n) * n), phase));
    (*hx)[k] = std::complex<T>(std::polar(1.0, phase));
  }
}

template <typename T>
Prepared<T>& Prepare(const std::string& name, int n) {
  static Prepared<T> slot;
  if (slot.name == name) return slot;
  slot = Prepared<T>{};  // free the previous size first (1024^2 double holds ~300 MB each)
  SetFftThreads(1);
  const Grid grid = Grid::Square(n, kPitch);
  const std::vector<Plane> planes = MakePlanes(n);
  const RealArray<double> pupil = DiskPupil(n);
  RetrievalOptions options;
  options.algorithm = "gs";
  options.tolerance = 0.0;
  options.iterations = kIterations;
  slot.gs = std::make_unique<MultiPlaneRetrieval<T>>(grid, kWavelength, planes, pupil, options);
  options.iterations = 1;
  slot.gs_one = std::make_unique<MultiPlaneRetrieval<T>>(grid, kWavelength, planes, pupil, options);
  options.iterations = kIterations;
  options.fft_rigor = FftRigor::kEstimate;
  slot.gs_estimate = std::make_unique<MultiPlaneRetrieval<T>>(grid, kWavelength, planes, pupil, options);
  slot.fft = std::make_unique<Fft2<T>>(n, n, kRigor);  // the retrieval's cached plans
  // The pupil's rows, as the solver takes them (the bench pupil lights half the rows).
  slot.band = std::make_unique<Fft2Band<T>>(*internal::PupilRowBand<T>(pupil, kRigor));
  slot.start = RealArray<double>::Zero(n, n);
  slot.fft_input = (pupil / std::sqrt(pupil.square().sum())).cast<std::complex<T>>();
  slot.fft_work = slot.fft_input;
  double previous = 0.0;
  for (const Plane& plane : planes) {
    slot.hop_y.emplace_back();
    slot.hop_x.emplace_back();
    SeparableHop<T>(n, plane.z_eff - previous, &slot.hop_y.back(), &slot.hop_x.back());
    previous = plane.z_eff;
    slot.amplitude.push_back(plane.amplitude.template cast<T>());
    slot.weight.push_back(plane.weight.template cast<T>());
  }
  slot.hop_y.emplace_back();
  slot.hop_x.emplace_back();
  SeparableHop<T>(n, -previous, &slot.hop_y.back(), &slot.hop_x.back());
  slot.pupil = (pupil / std::sqrt(pupil.square().sum())).template cast<T>();
  // Non-zero everywhere, like a propagated field: plane 0's amplitude, a tilt phase.
  slot.part_input.resize(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      slot.part_input(i, j) = std::polar(static_cast<T>(planes[0].amplitude(i, j)),
                                         static_cast<T>(0.05 * (3 * i + j)));
    }
  }
  slot.part_work = slot.part_input;
  // Untimed warm-up: first touch of every work buffer.
  benchmark::DoNotOptimize(slot.gs->Run(slot.start).summary.iterations);
  benchmark::DoNotOptimize(slot.gs_one->Run(slot.start).summary.iterations);
  benchmark::DoNotOptimize(slot.gs_estimate->Run(slot.start).summary.iterations);
  slot.name = name;
  return slot;
}

// Seconds of kIterations blocks of the GS's transforms, without the GS: all
// whole-grid (band == nullptr, the FFT-only loop) or, as the retrieval runs
// them, with the first forward and the last inverse over the pupil's rows.
template <typename T>
double TimeTransforms(const Fft2<T>& fft, const Fft2Band<T>* band, const ComplexArray<T>& input,
                      ComplexArray<T>& work) {
  constexpr int kPairs = kTransformsPerIteration / 2;
  double total = 0.0;
  for (int it = 0; it < kIterations; ++it) {
    work = input;  // untimed; zero outside the band, as band->Forward needs
    const auto start = Clock::now();
    for (int t = 0; t < kPairs; ++t) {
      if (t == 0 && band != nullptr) band->Forward(work.data());
      else fft.Forward(work.data());
      if (t == kPairs - 1 && band != nullptr) band->InverseUnscaled(work.data());
      else fft.InverseUnscaled(work.data());
    }
    const auto stop = Clock::now();
    benchmark::DoNotOptimize(work.data());
    total += Seconds(start, stop);
  }
  return total;
}

struct PartSeconds {
  double hop = 0.0, project = 0.0, pupil = 0.0;
};

// Seconds of kIterations iterations' worth of each non-FFT part (fresh copy before each part).
template <typename T>
void TimeParts(Prepared<T>& p, PartSeconds& total) {
  double sink = 0.0;
  for (int it = 0; it < kIterations; ++it) {
    p.part_work = p.part_input;
    auto start = Clock::now();
    const int n = static_cast<int>(p.part_work.rows());
    for (size_t h = 0; h < p.hop_y.size(); ++h) {
      internal::MultiplySeparable(p.part_work.data(), p.hop_y[h].data(), p.hop_x[h].data(), n, n);
    }
    total.hop += Seconds(start, Clock::now());
    benchmark::DoNotOptimize(p.part_work.data());

    p.part_work = p.part_input;
    start = Clock::now();
    for (size_t i = 0; i < p.amplitude.size(); ++i) {
      sink += internal::ReplaceAmplitude(p.part_work.data(), p.amplitude[i].data(),
                                         static_cast<const T*>(nullptr), p.part_work.size());
    }
    total.project += Seconds(start, Clock::now());
    benchmark::DoNotOptimize(p.part_work.data());

    p.part_work = p.part_input;
    start = Clock::now();
    // Over the pupil's rows, as solver.cc does once the band inverse has zeroed the rest.
    const std::ptrdiff_t offset = std::ptrdiff_t(p.band->row_begin()) * n;
    internal::ReplacePupilAmplitude(p.part_work.data() + offset, p.pupil.data() + offset,
                                    std::ptrdiff_t(p.band->row_end() - p.band->row_begin()) * n);
    total.pupil += Seconds(start, Clock::now());
    benchmark::DoNotOptimize(p.part_work.data());
  }
  benchmark::DoNotOptimize(sink);
}

template <typename T>
void RunCase(benchmark::State& state, const std::string& name, int n) {
  Prepared<T>& p = Prepare<T>(name, n);
  double gs_total = 0.0, one_total = 0.0, fft_total = 0.0, band_total = 0.0, estimate_total = 0.0;
  PartSeconds parts;
  std::vector<double> ratios, marginal_ratios;  // per benchmark iteration
  int done = 0;
  for (auto _ : state) {
    auto start = Clock::now();
    const RetrievalResult result = p.gs->Run(p.start);
    const double gs_seconds = Seconds(start, Clock::now());
    done = result.summary.iterations;
    benchmark::DoNotOptimize(result.phase.data());
    start = Clock::now();
    const RetrievalResult one = p.gs_one->Run(p.start);
    const double one_seconds = Seconds(start, Clock::now());
    one_total += one_seconds;
    benchmark::DoNotOptimize(one.phase.data());
    start = Clock::now();
    const RetrievalResult estimated = p.gs_estimate->Run(p.start);
    estimate_total += Seconds(start, Clock::now());
    benchmark::DoNotOptimize(estimated.phase.data());
    const double fft_seconds = TimeTransforms<T>(*p.fft, nullptr, p.fft_input, p.fft_work);
    fft_total += fft_seconds;
    ratios.push_back(gs_seconds / fft_seconds);  // both kIterations iterations' worth
    marginal_ratios.push_back((gs_seconds - one_seconds) / (kIterations - 1) / (fft_seconds / kIterations));
    band_total += TimeTransforms(*p.fft, p.band.get(), p.fft_input, p.fft_work);
    TimeParts(p, parts);
    gs_total += gs_seconds;
    state.SetIterationTime(gs_seconds / kIterations);  // Time column: per GS iteration
  }
  if (done != kIterations) {
    state.SkipWithError(("GS stopped after " + std::to_string(done) + " iterations").c_str());
  }
  const double runs = static_cast<double>(state.iterations());
  Row row;
  row.n = n;
  row.precision = PrecisionName<T>();
  row.gs_ms = 1e3 * gs_total / (runs * kIterations);
  row.fft_ms = 1e3 * fft_total / (runs * kIterations);
  row.band_ms = 1e3 * band_total / (runs * kIterations);
  row.marginal_ms = 1e3 * (gs_total - one_total) / (runs * (kIterations - 1));
  row.estimate_ms = 1e3 * estimate_total / (runs * kIterations);
  row.iterations_done = done;
  row.median_ratio = Median(ratios);
  row.median_marginal_ratio = Median(marginal_ratios);
  const double per = 1e3 / (runs * kIterations);
  row.hop_ms = per * parts.hop;
  row.project_ms = per * parts.project;
  row.pupil_ms = per * parts.pupil;
  state.counters["gs_ms"] = row.gs_ms;
  state.counters["fft_only_ms"] = row.fft_ms;
  state.counters["x_fft"] = row.gs_ms / row.fft_ms;
  state.counters["fft_band_ms"] = row.band_ms;
  state.counters["x_fft_band"] = row.gs_ms / row.band_ms;
  state.counters["gs_marginal_ms"] = row.marginal_ms;
  state.counters["x_fft_marginal"] = row.marginal_ms / row.fft_ms;
  state.counters["x_fft_median"] = row.median_ratio;
  state.counters["x_fft_marginal_median"] = row.median_marginal_ratio;
  state.counters["hop_ms"] = row.hop_ms;
  state.counters["project_ms"] = row.project_ms;
  state.counters["pupil_ms"] = row.pupil_ms;
  state.counters["gs_estimate_ms"] = row.estimate_ms;
  state.counters["x_estimate"] = row.estimate_ms / row.gs_ms;
  Rows()[name] = row;
}

template <typename T>
void RegisterAll() {
  for (int n : kSizes) {
    const std::string name = std::string("gs/") + PrecisionName<T>() + "/N:" + std::to_string(n);
    RowOrder().push_back(name);
    benchmark::RegisterBenchmark(name.c_str(),
                                 [name, n](benchmark::State& state) { RunCase<T>(state, name, n); })
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond)
        ->Iterations(BenchIterations(n));
  }
}

void PrintTable(double wall_seconds) {
  std::printf("\nGS: %d iterations per Run(), 4 planes, 1 FFTW thread; FFT-only = %d in-place "
              "transforms per iteration.\n\n",
              kIterations, kTransformsPerIteration);
  std::printf("| N | precision | GS ms/iter (Run()/%d) | FFT-only ms/iter | ratio | "
              "GS marginal ms/iter | marginal ratio | fft-band ms/iter | GS / fft-band | "
              "median ratio | median marginal ratio |\n",
              kIterations);
  std::printf("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& name : RowOrder()) {
    if (!Rows().contains(name)) continue;
    const Row& r = Rows().at(name);
    std::printf("| %d | %s | %.3f | %.3f | %.2f | %.3f | %.2f | %.3f | %.2f | %.2f | %.2f |%s\n", r.n,
                r.precision.c_str(), r.gs_ms, r.fft_ms, r.gs_ms / r.fft_ms, r.marginal_ms,
                r.marginal_ms / r.fft_ms, r.band_ms, r.gs_ms / r.band_ms, r.median_ratio,
                r.median_marginal_ratio,
                r.iterations_done == kIterations ? "" : " (stopped early!)");
  }
  std::printf("\nWhere a GS iteration goes (ms per iteration; parts timed separately, calling "
              "solver.cc's kernels):\n\n");
  std::printf("| N | precision | 10 transforms (fft-band) | 5 hop multiplies | 4 replacements (with misfit) | "
              "pupil constraint | sum | GS marginal | sum / GS |\n");
  std::printf("|---:|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& name : RowOrder()) {
    if (!Rows().contains(name)) continue;
    const Row& r = Rows().at(name);
    const double sum = r.band_ms + r.hop_ms + r.project_ms + r.pupil_ms;
    std::printf("| %d | %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f |\n", r.n,
                r.precision.c_str(), r.band_ms, r.hop_ms, r.project_ms, r.pupil_ms, sum,
                r.marginal_ms, sum / r.marginal_ms);
  }
  std::printf("\nThe retrieval's timed plans (FFTW_%s) against FFTW_ESTIMATE plans:\n\n",
              kRigor == FftRigor::kPatient ? "PATIENT" : "MEASURE");
  std::printf("| N | precision | GS ms/iter, %s plans | GS ms/iter, estimate plans | estimate / %s |\n",
              FftRigorName(kRigor), FftRigorName(kRigor));
  std::printf("|---:|---|---:|---:|---:|\n");
  for (const std::string& name : RowOrder()) {
    if (!Rows().contains(name)) continue;
    const Row& r = Rows().at(name);
    std::printf("| %d | %s | %.3f | %.3f | %.2f |\n", r.n, r.precision.c_str(), r.gs_ms,
                r.estimate_ms, r.estimate_ms / r.gs_ms);
  }
  std::printf("\nTotal wall time: %.1f s\n", wall_seconds);
}

}  // namespace
}  // namespace nlcs

int main(int argc, char** argv) {
  const auto start = nlcs::Clock::now();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  nlcs::SetFftThreads(1);
  nlcs::RegisterAll<float>();
  nlcs::RegisterAll<double>();
  benchmark::RunSpecifiedBenchmarks();
  nlcs::PrintTable(nlcs::Seconds(start, nlcs::Clock::now()));
  benchmark::Shutdown();
  return 0;
}
