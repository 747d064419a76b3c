// Built with -mavx512f -mavx512dq -mfma (optics/CMakeLists.txt) and called only where the
// CPU has them (collins_kernel.cc). Eigen lives in a namespace of its own in
// this file, so none of its template instantiations (built for AVX-512) can
// stand in for the baseline build's elsewhere in the program.
#define Eigen NlcsEigenAvx512
#include <complex>

#include "optics/internal/collins_product.h"

namespace nlcs::collins_kernel {

void ProductAvx512(const std::complex<float>* ey, int n_out_y, int n_in_y,
                   const std::complex<float>* in, int n_in_x, const std::complex<float>* ex,
                   int n_out_x, std::complex<float>* out) {
  ProductBody(ey, n_out_y, n_in_y, in, n_in_x, ex, n_out_x, out);
}

}  // namespace nlcs::collins_kernel
