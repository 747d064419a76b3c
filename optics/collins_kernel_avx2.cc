// Built with -mavx2 -mfma (optics/CMakeLists.txt) and called only where the
// CPU has both (collins_kernel.cc). Eigen lives in a namespace of its own in
// this file, so none of its template instantiations (built for AVX2) can
// stand in for the baseline build's elsewhere in the program.
#define Eigen NlcsEigenAvx2
#include <Eigen/Core>
#include <complex>

namespace nlcs::collins_kernel {

void ProductAvx2(const std::complex<float>* ey, int n_out_y, int n_in_y,
                 const std::complex<float>* in, int n_in_x, const std::complex<float>* ex,
                 int n_out_x, std::complex<float>* out) {
  using Matrix =
      Eigen::Matrix<std::complex<float>, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const Matrix> a(ey, n_out_y, n_in_y), f(in, n_in_y, n_in_x),
      b(ex, n_out_x, n_in_x);
  Eigen::Map<Matrix>(out, n_out_y, n_out_x).noalias() = a * f * b.transpose();
}

}  // namespace nlcs::collins_kernel
