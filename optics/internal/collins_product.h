// The body of the matrix Collins product, out = ey * in * ex^T (see
// optics/collins_kernel.h for the shapes), written once for the three
// builds of it: collins_kernel.cc (baseline), collins_kernel_avx2.cc and
// collins_kernel_avx512.cc, each compiled with its own -m flags
// (optics/CMakeLists.txt). Internal: include it only from those files, and
// in the SIMD ones after their `#define Eigen ...`, so that the Eigen code it
// instantiates lives in that file's own namespace.
//
// ProductBody has internal linkage (an unnamed namespace): with external
// linkage the three builds of one inline function would be merged by the
// linker, and one instruction set's copy could run on a CPU without it.
#pragma once

#include <Eigen/Core>
#include <complex>

namespace nlcs::collins_kernel {
namespace {  // NOLINT(build/namespaces): one copy per translation unit, see above

inline void ProductBody(const std::complex<float>* ey, int n_out_y, int n_in_y,
                        const std::complex<float>* in, int n_in_x, const std::complex<float>* ex,
                        int n_out_x, std::complex<float>* out) {
  using Matrix =
      Eigen::Matrix<std::complex<float>, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const Matrix> a(ey, n_out_y, n_in_y), f(in, n_in_y, n_in_x),
      b(ex, n_out_x, n_in_x);
  Eigen::Map<Matrix>(out, n_out_y, n_out_x).noalias() = a * f * b.transpose();
}

}  // namespace
}  // namespace nlcs::collins_kernel
