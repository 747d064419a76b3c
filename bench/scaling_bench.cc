// How the retrieval's cost grows with the grid (issue 21, item 4), and what
// a second FFTW thread buys at 1024^2.
//
// One physical problem sampled ever finer: a 2 mm beam (disk pupil) on a
// 4.096 mm grid of N x N samples (pitch 4.096 mm / N), N = 128 .. MAX_N, at
// 633 nm, with planes at the paper's z_eff = 0.15, 0.2625, 0.45, 0.825 m.
// The pupil phase is a fixed 0.2 waves RMS mix of Z4..Z11 (the same at
// every N; at 0.35 waves the retrieval from flat stalls at 0.18 waves for
// N <= 256, run out or not: its coarse bands are fractions of the grid's
// Nyquist, so coarser grids start from fewer cycles across the pupil); the planes are the solver's own forward model of it
// (MultiPlaneRetrieval::ForwardToPlane), so every N poses the same problem
// and the retrieval's error is its own, not a model mismatch.
// Timed per N, double precision, timed (FFTW_MEASURE) plans, 1 thread:
//  * fft: the FFT floor, one in-place forward + inverse pair on the
//    retrieval's own plans (the baseline every ratio is against);
//  * gs iteration: MultiPlaneRetrieval "gs", 20 iterations, tolerance 0,
//    marginal cost (t(20) - t(1)) / 19;
//  * retrieval: the default coarse-to-fine L-BFGS from flat with its
//    convergence rule, whole, with its evaluations and residual; for
//    N <= 512 also with the stages run out (no rule), the old default.
// Then the exponent p of t ~ (N^2 log2 N)^p fitted by least squares over N
// (p = 1: the FFT's own growth), and at N = 1024 the gs iteration with 1
// and 2 FFTW threads. Plans come from the process's FFT wisdom store (the
// CLI's), so only a shape's first run times them.
// usage: bench_scaling [MAX_N=2048]   (prints markdown; docs/performance.md)
// Benchmarks measure; they never assert (STYLE.md habit 14).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "optics/aperture.h"
#include "optics/fft.h"
#include "optics/grid.h"
#include "optics/zernike.h"
#include "retrieval/metrics.h"
#include "retrieval/solver.h"
#include "retrieval/stretch.h"

namespace nlcs {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kWavelength = 633e-9;          // m
constexpr double kExtent = 4.096e-3;            // m, the grid's side at every N
constexpr double kBeamRadius = 1e-3;            // m
constexpr double kWavesRms = 0.2;               // the pupil phase, waves RMS
constexpr double kZ[] = {0.15, 0.2625, 0.45, 0.825};  // m

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct Problem {
  Grid grid;
  RealArray<double> pupil, phase;
  std::vector<Plane> planes;
};

Problem MakeProblem(int n) {
  Problem p;
  p.grid = Grid::Square(n, kExtent / n);
  p.pupil = CircularAperture(p.grid, kBeamRadius);
  // rad: Z4..Z11 with fixed weights, kWavesRms in all.
  const double weights[] = {0.6, -0.4, 0.3, 0.35, -0.25, 0.2, -0.15, 0.1};
  double norm = 0.0;
  for (double w : weights) norm += w * w;
  p.phase = RealArray<double>::Zero(n, n);
  for (int k = 0; k < 8; ++k) {
    p.phase += ZernikeOnGrid(4 + k, p.grid, kBeamRadius) * (weights[k] / std::sqrt(norm) * kWavesRms * 2 * M_PI);
  }
  // The planes: the solver's forward model of the pupil field.
  for (double z : kZ) {
    Plane plane;
    plane.name = "z" + std::to_string(z);
    plane.z_eff = z;
    plane.amplitude = RealArray<double>::Ones(n, n);
    plane.weight = RealArray<double>::Ones(n, n);
    p.planes.push_back(plane);
  }
  RetrievalOptions o;
  o.fft_rigor = FftRigor::kEstimate;
  const MultiPlaneRetrieval<double> model(p.grid, kWavelength, p.planes, p.pupil, o);
  const double power = std::sqrt(p.pupil.square().sum());
  ComplexArray<double> u(n, n);
  for (Eigen::Index k = 0; k < u.size(); ++k) u.data()[k] = std::polar(p.pupil.data()[k] / power, p.phase.data()[k]);
  for (size_t i = 0; i < p.planes.size(); ++i) {
    const ComplexArray<double> f = model.ForwardToPlane(u, static_cast<int>(i));
    p.planes[i].amplitude = f.abs();
  }
  return p;
}

struct Row {
  int n = 0;
  double fft_s = 0, gs_s = 0, retrieval_s = 0, residual_waves = 0;
  int evaluations = 0;
  double run_out_s = 0, run_out_residual_waves = 0;  // the stages run out (N <= 512)
  int run_out_evaluations = 0;
};

double GsIteration(const Problem& p) {
  RetrievalOptions o;
  o.algorithm = "gs";
  o.tolerance = 0.0;
  o.iterations = 20;
  const MultiPlaneRetrieval<double> twenty(p.grid, kWavelength, p.planes, p.pupil, o);
  o.iterations = 1;
  const MultiPlaneRetrieval<double> one(p.grid, kWavelength, p.planes, p.pupil, o);
  one.Run();  // first touch of the buffers, untimed
  twenty.Run();
  double best = 1e300;
  for (int r = 0; r < 3; ++r) {
    auto t = Clock::now();
    one.Run();
    const double t1 = Since(t);
    t = Clock::now();
    twenty.Run();
    best = std::min(best, (Since(t) - t1) / 19.0);
  }
  return best;
}

Row Measure(int n) {
  Row row;
  row.n = n;
  const Problem p = MakeProblem(n);
  {
    const Fft2<double> fft(n, n, RetrievalOptions{}.fft_rigor);
    ComplexArray<double> u = ComplexArray<double>::Ones(n, n);
    fft.Forward(u.data());
    fft.InverseUnscaled(u.data());
    const int reps = std::max(3, (1 << 22) / (n * n));
    double best = 1e300;
    for (int r = 0; r < 3; ++r) {
      u.setOnes();
      const auto t = Clock::now();
      for (int k = 0; k < reps; ++k) {
        fft.Forward(u.data());
        fft.InverseUnscaled(u.data());
        u *= 1.0 / (double(n) * n);
      }
      best = std::min(best, Since(t) / reps);
    }
    row.fft_s = best;
  }
  row.gs_s = GsIteration(p);
  {
    const MultiPlaneRetrieval<double> retrieval(p.grid, kWavelength, p.planes, p.pupil, RetrievalOptions{});
    const auto t = Clock::now();
    const RetrievalResult r = retrieval.Run();
    row.retrieval_s = Since(t);
    row.evaluations = r.summary.iterations;
    row.residual_waves = ComparePhase(r.phase, p.phase, p.pupil, p.grid).rms_rad / (2 * M_PI);
  }
  if (n <= 512) {  // the stages run out (no convergence rule): ~1000 evaluations
    RetrievalOptions o;
    o.stage_tolerance = o.final_stage_tolerance = 0.0;
    const MultiPlaneRetrieval<double> retrieval(p.grid, kWavelength, p.planes, p.pupil, o);
    const auto t = Clock::now();
    const RetrievalResult r = retrieval.Run();
    row.run_out_s = Since(t);
    row.run_out_evaluations = r.summary.iterations;
    row.run_out_residual_waves = ComparePhase(r.phase, p.phase, p.pupil, p.grid).rms_rad / (2 * M_PI);
  }
  return row;
}

// p of t = c (N^2 log2 N)^p, least squares in logs.
double Exponent(const std::vector<Row>& rows, double Row::*field) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const Row& r : rows) {
    const double x = std::log(double(r.n) * r.n * std::log2(double(r.n)));
    const double y = std::log(r.*field);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  const double k = static_cast<double>(rows.size());
  return (k * sxy - sx * sy) / (k * sxx - sx * sx);
}

}  // namespace
}  // namespace nlcs

int main(int argc, char** argv) {
  using namespace nlcs;
  const int max_n = argc > 1 ? std::atoi(argv[1]) : 2048;
  SetFftWisdomStore(DefaultFftWisdomStore());
  SetFftThreads(1);
  std::vector<Row> rows;
  std::printf("| N | FFT pair (ms) | GS iteration (ms) | GS / FFT pair | retrieval (s) | evaluations | retrieval / FFT pair | residual (waves RMS) | run out: s, evaluations, residual |\n");
  std::printf("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |\n");
  for (int n = 128; n <= max_n; n *= 2) {
    const Row r = Measure(n);
    rows.push_back(r);
    const std::string run_out = r.run_out_evaluations == 0 ? std::string("-")
        : std::to_string(r.run_out_s).substr(0, 5) + " s, " + std::to_string(r.run_out_evaluations) + ", " +
              std::to_string(r.run_out_residual_waves).substr(0, 7);
    std::printf("| %d | %.3f | %.3f | %.2f | %.3f | %d | %.0f | %.5f | %s |\n", r.n, 1e3 * r.fft_s, 1e3 * r.gs_s,
                r.gs_s / r.fft_s, r.retrieval_s, r.evaluations, r.retrieval_s / r.fft_s, r.residual_waves,
                run_out.c_str());
    std::fflush(stdout);
  }
  if (rows.size() >= 2) {
    std::printf("\nexponent p of t ~ (N^2 log2 N)^p over N = 128..%d: FFT pair %.3f, GS iteration %.3f, "
                "retrieval %.3f\n",
                max_n, Exponent(rows, &Row::fft_s), Exponent(rows, &Row::gs_s), Exponent(rows, &Row::retrieval_s));
  }
  if (max_n >= 1024) {
    const Problem p = MakeProblem(1024);
    const double one = GsIteration(p);
    SetFftThreads(2);
    const double two = GsIteration(p);
    std::printf("GS iteration at 1024^2: %.2f ms with 1 FFTW thread, %.2f ms with 2: %.2fx\n", 1e3 * one, 1e3 * two,
                one / two);
  }
  return 0;
}
