#include "optics/unwrap.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string_view>
#include <utility>
#include <vector>

#include "core/error.h"
#include "optics/fft.h"

namespace nlcs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// v - 2 pi k in (-pi, pi].
double Wrap(double v) {
  double w = v - kTwoPi * std::ceil((v - kPi) / kTwoPi);
  // Round-off in the division can leave w a hair outside the interval.
  if (w <= -kPi) {
    w += kTwoPi;
  } else if (w > kPi) {
    w -= kTwoPi;
  }
  return w;
}

void RequireFiniteSamples(std::string_view function, const RealArray<double>& a,
                          std::string_view name) {
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      if (!std::isfinite(a(i, j))) {
        throw InvalidArgument(
            Concat(function, ": ", name, "(", i, ", ", j, ") = ", a(i, j), ": must be finite"));
      }
    }
  }
}

// Shared checks of both unwrappers; `second_name` is "mask" or "weights".
void ValidateInputs(std::string_view function, const RealArray<double>& wrapped,
                    const RealArray<double>& second, std::string_view second_name) {
  if (wrapped.rows() < 2 || wrapped.cols() < 2) {
    throw InvalidArgument(Concat(function, ": wrapped is ", wrapped.rows(), "x", wrapped.cols(),
                                 ": must be at least 2x2"));
  }
  if (second.rows() != wrapped.rows() || second.cols() != wrapped.cols()) {
    throw InvalidArgument(Concat(function, ": ", second_name, " is ", second.rows(), "x",
                                 second.cols(), " but wrapped is ", wrapped.rows(), "x",
                                 wrapped.cols(), ": shapes must match"));
  }
  RequireFiniteSamples(function, wrapped, "wrapped");
  for (Eigen::Index i = 0; i < second.rows(); ++i) {
    for (Eigen::Index j = 0; j < second.cols(); ++j) {
      const double v = second(i, j);
      if (!(v >= 0.0 && v <= 1.0)) {  // also rejects NaN
        throw InvalidArgument(Concat(function, ": ", second_name, "(", i, ", ", j, ") = ", v,
                                     ": must be finite and in [0, 1]"));
      }
    }
  }
}

// An edge between 4-neighbours a < b (flat row-major indices).
struct Edge {
  double reliability;
  int a;
  int b;
};

// Union-find over samples; offset_[k] is k's unwrapping offset from its
// parent in whole multiples of 2 pi (integers keep the offsets exact).
class OffsetUnionFind {
 public:
  explicit OffsetUnionFind(int n) : parent_(n), size_(n, 1), offset_(n, 0) {
    for (int k = 0; k < n; ++k) parent_[k] = k;
  }

  // Root of k's group and k's offset from the root. Compresses the path so
  // every sample on it points at the root directly.
  int Find(int k, std::int64_t* offset_from_root) {
    int root = k;
    std::int64_t total = 0;
    while (parent_[root] != root) {
      total += offset_[root];
      root = parent_[root];
    }
    *offset_from_root = total;
    for (int x = k; x != root;) {
      const int next = parent_[x];
      const std::int64_t own = offset_[x];
      parent_[x] = root;
      offset_[x] = total;
      total -= own;
      x = next;
    }
    return root;
  }

  // Joins the groups of a and b so that, with each sample's value taken as
  // psi + 2 pi offset, value(a) - value(b) = Wrap(psi[a] - psi[b]). No-op if
  // they already share a group. The smaller group moves (union by size).
  void Join(int a, int b, const double* psi) {
    std::int64_t oa = 0, ob = 0;
    const int ra = Find(a, &oa);
    const int rb = Find(b, &ob);
    if (ra == rb) return;
    // psi is wrapped, so the difference is in (-2 pi, 2 pi) and this is -1, 0 or 1.
    const std::int64_t jump = std::llround((psi[a] - psi[b]) / kTwoPi);
    const std::int64_t shift_b = oa - ob + jump;  // added to every offset in b's group
    if (size_[ra] >= size_[rb]) {
      parent_[rb] = ra;
      offset_[rb] = shift_b;
      size_[ra] += size_[rb];
    } else {
      parent_[ra] = rb;
      offset_[ra] = -shift_b;
      size_[rb] += size_[ra];
    }
  }

 private:
  std::vector<int> parent_;
  std::vector<int> size_;
  std::vector<std::int64_t> offset_;
};

// Solves the unweighted normal equations A0 x = r, where A0 = -L and L is the
// 5-point Laplacian with Neumann boundaries (each sample coupled to its
// in-image 4-neighbours with weight 1), by one DCT pair. A0 is singular on
// constants: the solution returned has zero mean (the [0][0] mode is dropped).
class UnweightedSolver {
 public:
  UnweightedSolver(int ny, int nx) : dct_(ny, nx), inverse_eigenvalue_(ny, nx) {
    for (int l = 0; l < ny; ++l) {
      for (int k = 0; k < nx; ++k) {
        const double eigenvalue_of_a0 =
            4.0 - 2.0 * std::cos(kPi * k / nx) - 2.0 * std::cos(kPi * l / ny);
        inverse_eigenvalue_(l, k) = (l == 0 && k == 0) ? 0.0 : 1.0 / eigenvalue_of_a0;
      }
    }
  }

  void SolveInPlace(RealArray<double>& data) const {
    dct_.Forward(data.data());
    data *= inverse_eigenvalue_;
    dct_.Inverse(data.data());
  }

 private:
  Dct2 dct_;
  RealArray<double> inverse_eigenvalue_;
};

// Edge weights of the least-squares problem: x_weight(i, j) couples (i, j)
// and (i, j + 1) (0 in the last column), y_weight(i, j) couples (i, j) and
// (i + 1, j) (0 in the last row).
struct EdgeWeights {
  RealArray<double> x_weight;
  RealArray<double> y_weight;
};

EdgeWeights MakeEdgeWeights(const RealArray<double>& w) {
  const Eigen::Index ny = w.rows(), nx = w.cols();
  EdgeWeights e{RealArray<double>::Zero(ny, nx), RealArray<double>::Zero(ny, nx)};
  for (Eigen::Index i = 0; i < ny; ++i) {
    for (Eigen::Index j = 0; j < nx; ++j) {
      const double here = w(i, j) * w(i, j);
      if (j + 1 < nx) e.x_weight(i, j) = std::min(here, w(i, j + 1) * w(i, j + 1));
      if (i + 1 < ny) e.y_weight(i, j) = std::min(here, w(i + 1, j) * w(i + 1, j));
    }
  }
  return e;
}

// out = A phi with A = G^T diag(edge weights) G, G the forward differences.
void ApplyNormalMatrix(const EdgeWeights& e, const RealArray<double>& phi, RealArray<double>& out) {
  const Eigen::Index ny = phi.rows(), nx = phi.cols();
  out.setZero(ny, nx);
  for (Eigen::Index i = 0; i < ny; ++i) {
    for (Eigen::Index j = 0; j < nx; ++j) {
      if (j + 1 < nx) {
        const double f = e.x_weight(i, j) * (phi(i, j) - phi(i, j + 1));
        out(i, j) += f;
        out(i, j + 1) -= f;
      }
      if (i + 1 < ny) {
        const double f = e.y_weight(i, j) * (phi(i, j) - phi(i + 1, j));
        out(i, j) += f;
        out(i + 1, j) -= f;
      }
    }
  }
}

// b = G^T diag(edge weights) d, d the wrapped forward differences of psi.
RealArray<double> NormalRightHandSide(const EdgeWeights& e, const RealArray<double>& psi) {
  const Eigen::Index ny = psi.rows(), nx = psi.cols();
  RealArray<double> b = RealArray<double>::Zero(ny, nx);
  for (Eigen::Index i = 0; i < ny; ++i) {
    for (Eigen::Index j = 0; j < nx; ++j) {
      if (j + 1 < nx) {
        const double f = e.x_weight(i, j) * Wrap(psi(i, j + 1) - psi(i, j));
        b(i, j) -= f;
        b(i, j + 1) += f;
      }
      if (i + 1 < ny) {
        const double f = e.y_weight(i, j) * Wrap(psi(i + 1, j) - psi(i, j));
        b(i, j) -= f;
        b(i + 1, j) += f;
      }
    }
  }
  return b;
}

double Norm(const RealArray<double>& a) { return a.matrix().norm(); }
double Dot(const RealArray<double>& a, const RealArray<double>& b) { return (a * b).sum(); }

}  // namespace

RealArray<double> WrapPhase(const RealArray<double>& phase) {
  if (phase.size() == 0) throw InvalidArgument("WrapPhase: phase is empty: must have samples");
  RequireFiniteSamples("WrapPhase", phase, "phase");
  return phase.unaryExpr([](double v) { return Wrap(v); });
}

RealArray<double> UnwrapReliability(const RealArray<double>& wrapped,
                                    const RealArray<double>& mask) {
  ValidateInputs("UnwrapReliability", wrapped, mask, "mask");
  if (wrapped.size() > std::numeric_limits<int>::max()) {
    throw InvalidArgument(Concat("UnwrapReliability: wrapped has ", wrapped.size(),
                                 " samples: at most ", std::numeric_limits<int>::max(),
                                 " are supported"));
  }
  const int ny = static_cast<int>(wrapped.rows());
  const int nx = static_cast<int>(wrapped.cols());
  const int n = ny * nx;
  // Wrapping first keeps every merge jump in {-1, 0, 1} whatever the input's range.
  const RealArray<double> psi_array = wrapped.unaryExpr([](double v) { return Wrap(v); });
  const double* psi = psi_array.data();
  std::vector<char> inside(n);
  for (int k = 0; k < n; ++k) inside[k] = mask.data()[k] > 0.5;

  // Pixel reliability 1 / D; 0 for samples without a full in-mask 3x3 neighbourhood.
  std::vector<double> reliability(n, 0.0);
  // A floor on D: an exactly linear phase gives D = 0 to round-off, and
  // finite reliabilities keep the edge sums ordered (any order is right there).
  constexpr double kMinSecondDifference = 1e-12;  // rad, far below any real curvature
  for (int i = 1; i + 1 < ny; ++i) {
    for (int j = 1; j + 1 < nx; ++j) {
      const int k = i * nx + j;
      bool full = true;
      for (int di = -1; di <= 1 && full; ++di) {
        for (int dj = -1; dj <= 1; ++dj) full = full && inside[k + di * nx + dj];
      }
      if (!full) continue;
      auto second = [&](int before, int after) {
        return Wrap(psi[before] - psi[k]) - Wrap(psi[k] - psi[after]);
      };
      const double h = second(k - 1, k + 1);
      const double v = second(k - nx, k + nx);
      const double d1 = second(k - nx - 1, k + nx + 1);
      const double d2 = second(k - nx + 1, k + nx - 1);
      const double d = std::sqrt(h * h + v * v + d1 * d1 + d2 * d2);
      reliability[k] = 1.0 / std::max(d, kMinSecondDifference);
    }
  }

  std::vector<Edge> edges;
  edges.reserve(2 * static_cast<size_t>(n));
  for (int i = 0; i < ny; ++i) {
    for (int j = 0; j < nx; ++j) {
      const int k = i * nx + j;
      if (!inside[k]) continue;
      if (j + 1 < nx && inside[k + 1]) {
        edges.push_back({reliability[k] + reliability[k + 1], k, k + 1});
      }
      if (i + 1 < ny && inside[k + nx]) {
        edges.push_back({reliability[k] + reliability[k + nx], k, k + nx});
      }
    }
  }
  // Most reliable first; ties broken by position so the order is reproducible.
  std::sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) {
    if (x.reliability != y.reliability) return x.reliability > y.reliability;
    if (x.a != y.a) return x.a < y.a;
    return x.b < y.b;
  });

  OffsetUnionFind groups(n);
  for (const Edge& e : edges) groups.Join(e.a, e.b, psi);

  RealArray<double> out = RealArray<double>::Zero(ny, nx);
  std::vector<int> root_of(n, -1);
  std::vector<double> region_sum(n, 0.0);
  std::vector<int> region_count(n, 0);
  for (int k = 0; k < n; ++k) {
    if (!inside[k]) continue;
    std::int64_t offset = 0;
    const int root = groups.Find(k, &offset);
    root_of[k] = root;
    out.data()[k] = psi[k] + kTwoPi * static_cast<double>(offset);
    region_sum[root] += out.data()[k];
    ++region_count[root];
  }
  for (int k = 0; k < n; ++k) {
    if (root_of[k] < 0) continue;
    const double mean = region_sum[root_of[k]] / region_count[root_of[k]];
    out.data()[k] -= kTwoPi * std::round(mean / kTwoPi);
  }
  return out;
}

void LeastSquaresUnwrapOptions::Validate() const {
  if (max_iterations < 1) {
    throw InvalidArgument(
        Concat("least-squares unwrap options.max_iterations = ", max_iterations, ": must be >= 1"));
  }
  if (!(tolerance > 0.0 && tolerance < 1.0)) {
    throw InvalidArgument(Concat("least-squares unwrap options.tolerance = ", tolerance,
                                 ": must be finite and in (0, 1)"));
  }
}

RealArray<double> UnwrapLeastSquares(const RealArray<double>& wrapped,
                                     const RealArray<double>& weights,
                                     const LeastSquaresUnwrapOptions& options,
                                     UnwrapSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  ValidateInputs("UnwrapLeastSquares", wrapped, weights, "weights");
  options.Validate();
  const int ny = static_cast<int>(wrapped.rows());
  const int nx = static_cast<int>(wrapped.cols());

  const double w0 = weights(0, 0);
  const bool uniform = w0 > 0.0 && (weights == w0).all();
  // Uniform weights scale A and b alike; unit weights give the same solution.
  const EdgeWeights edges =
      MakeEdgeWeights(uniform ? RealArray<double>::Ones(ny, nx).eval() : weights);
  const RealArray<double> b = NormalRightHandSide(edges, wrapped);
  const double b_norm = Norm(b);
  const UnweightedSolver preconditioner(ny, nx);

  UnwrapSummary s;
  RealArray<double> phi = RealArray<double>::Zero(ny, nx);
  RealArray<double> a_times(ny, nx);
  if (b_norm == 0.0) {
    s.converged = true;
    s.message = "right-hand side is zero (no weighted phase differences): the phase is constant";
  } else if (uniform) {
    phi = b;
    preconditioner.SolveInPlace(phi);
    s.message = "uniform weights: direct DCT solve of the Neumann Poisson equation";
  } else {
    // Preconditioned conjugate gradients from phi = 0. A is singular (constants
    // on each weighted region), but b lies in its range, so CG converges.
    RealArray<double> r = b;
    RealArray<double> z = r;
    preconditioner.SolveInPlace(z);
    RealArray<double> p = z;
    double rz = Dot(r, z);
    bool stopped = false;
    while (s.iterations < options.max_iterations && !stopped) {
      ++s.iterations;
      ApplyNormalMatrix(edges, p, a_times);
      const double p_a_p = Dot(p, a_times);
      if (!(p_a_p > 0.0) || !(rz > 0.0)) {
        s.message = Concat("CG breakdown at iteration ", s.iterations, " (p.Ap = ", p_a_p,
                           ", r.z = ", rz, "): stopped");
        break;
      }
      const double alpha = rz / p_a_p;
      phi += alpha * p;
      r -= alpha * a_times;
      if (Norm(r) <= options.tolerance * b_norm) {
        // The recurrence drifts from b - A phi; trust only the true residual.
        ApplyNormalMatrix(edges, phi, a_times);
        r = b - a_times;
        if (Norm(r) <= options.tolerance * b_norm) {
          s.converged = true;
          s.message = Concat("converged: relative residual <= tolerance ", options.tolerance,
                             " after ", s.iterations, " iterations");
          stopped = true;
          continue;
        }
        z = r;  // restart from the true residual
        preconditioner.SolveInPlace(z);
        p = z;
        rz = Dot(r, z);
        continue;
      }
      z = r;
      preconditioner.SolveInPlace(z);
      const double rz_next = Dot(r, z);
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
    if (!stopped && s.message.empty()) {
      s.message = Concat("not converged: reached max_iterations = ", options.max_iterations);
    }
  }

  // Zero-weight samples have no weighted edge, so they and the constant of
  // the rest are free: pin them to 0 and the weighted mean to 0.
  const double weight_sum = weights.sum();
  if (weight_sum > 0.0) phi -= (phi * weights).sum() / weight_sum;
  phi = (weights > 0.0).select(phi, 0.0);

  ApplyNormalMatrix(edges, phi, a_times);
  s.relative_residual = b_norm > 0.0 ? Norm(b - a_times) / b_norm : 0.0;
  if (uniform) s.converged = s.relative_residual <= options.tolerance;
  s.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary != nullptr) *summary = std::move(s);
  return phi;
}

RealArray<double> UnwrapLeastSquares(const RealArray<double>& wrapped,
                                     const RealArray<double>& weights,
                                     const LeastSquaresUnwrapOptions& options) {
  return UnwrapLeastSquares(wrapped, weights, options, nullptr);
}

}  // namespace nlcs
