// The L-BFGS evaluation (MultiPlaneRetrieval<T>::CostAndGradient: cost and
// adjoint gradient) with the likelihood misfit against the amplitude misfit
// (retrieval/solver.h, issue 22), in float and double, on 128^2 and 256^2
// grids with 4 free-space planes (z_eff 0.15, 0.2625, 0.45, 0.825 m, pitch
// 16 um, 633 nm), a disk pupil of diameter N/2, and noisy counts (seeded:
// ~20 e- per cell plus Gaussian noise of 8 e-, cell variance 6 e-^2). The
// two misfits are timed alternately in the same rounds, so that a shared
// machine's drifts cancel in the ratio; medians over the rounds are printed
// as a markdown table. A plain timed program: it measures, never asserts.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "retrieval/solver.h"

using namespace nlcs;

namespace {

constexpr int kRounds = 15;
constexpr int kEvaluations = 20;  // per timed block

std::vector<Plane> Planes(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01;
  std::vector<Plane> planes;
  for (double z : {0.15, 0.2625, 0.45, 0.825}) {
    Plane p;
    p.name = "z";
    p.z_eff = z;
    p.electrons = RealArray<double>::NullaryExpr(n, n, [&] { return 40.0 * u01(rng) + 8.0 * g(rng); });
    p.weight = RealArray<double>::Ones(n, n);
    p.amplitude = (p.electrons.max(0.0) / p.electrons.max(0.0).sum()).sqrt();
    p.cell_variance = 6.0;
    planes.push_back(p);
  }
  return planes;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

template <typename T>
void Measure(int n, const char* precision) {
  std::mt19937_64 rng(22);
  std::normal_distribution<double> g;
  const Grid grid = Grid::Square(n, 16e-6);
  const std::vector<Plane> planes = Planes(n, rng);
  RealArray<double> pupil(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) pupil(i, j) = std::hypot(i - n / 2, j - n / 2) < n / 4 ? 1.0 : 0.0;
  const RealArray<double> phase = RealArray<double>::NullaryExpr(n, n, [&] { return 0.5 * g(rng); });
  RetrievalOptions amplitude, likelihood;
  likelihood.misfit = "likelihood";
  const MultiPlaneRetrieval<T> a(grid, 633e-9, planes, pupil, amplitude);
  const MultiPlaneRetrieval<T> l(grid, 633e-9, planes, pupil, likelihood);
  RealArray<double> gradient;
  a.CostAndGradient(phase, &gradient);  // first touch of the work buffers
  l.CostAndGradient(phase, &gradient);
  std::vector<double> ms[2], ratio;
  for (int round = 0; round < kRounds; ++round) {
    double t[2];
    for (int k = 0; k < 2; ++k) {
      const MultiPlaneRetrieval<T>& r = k == 0 ? a : l;
      const auto start = std::chrono::steady_clock::now();
      for (int e = 0; e < kEvaluations; ++e) r.CostAndGradient(phase, &gradient);
      t[k] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() /
             kEvaluations;
      ms[k].push_back(t[k]);
    }
    ratio.push_back(t[1] / t[0]);
  }
  std::printf("| %d^2 | %s | %.2f | %.2f | %.2f |\n", n, precision, Median(ms[0]), Median(ms[1]), Median(ratio));
}

}  // namespace

int main() {
  std::printf("| grid | precision | amplitude (ms per evaluation) | likelihood (ms) | likelihood / amplitude |\n");
  std::printf("| --- | --- | --- | --- | --- |\n");
  for (int n : {128, 256}) {
    Measure<float>(n, "float");
    Measure<double>(n, "double");
  }
  return 0;
}
