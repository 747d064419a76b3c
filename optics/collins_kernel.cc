#include "optics/collins_kernel.h"

#include "optics/internal/collins_product.h"

namespace nlcs::collins_kernel {

void ProductAvx2(const std::complex<float>* ey, int n_out_y, int n_in_y,
                 const std::complex<float>* in, int n_in_x, const std::complex<float>* ex,
                 int n_out_x, std::complex<float>* out);

void ProductAvx512(const std::complex<float>* ey, int n_out_y, int n_in_y,
                   const std::complex<float>* in, int n_in_x, const std::complex<float>* ex,
                   int n_out_x, std::complex<float>* out);

bool UsesAvx512() {
  static const bool avx512 = __builtin_cpu_supports("avx512f") &&
                             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("fma");
  return avx512;
}

const char* InstructionSet() {
  return UsesAvx512() ? "AVX-512" : UsesAvx2() ? "AVX2+FMA" : "baseline x86-64";
}

bool UsesAvx2() {
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return avx2;
}

void Product(const std::complex<float>* ey, int n_out_y, int n_in_y, const std::complex<float>* in,
             int n_in_x, const std::complex<float>* ex, int n_out_x, std::complex<float>* out) {
  if (UsesAvx512()) return ProductAvx512(ey, n_out_y, n_in_y, in, n_in_x, ex, n_out_x, out);
  if (UsesAvx2()) return ProductAvx2(ey, n_out_y, n_in_y, in, n_in_x, ex, n_out_x, out);
  ProductBody(ey, n_out_y, n_in_y, in, n_in_x, ex, n_out_x, out);
}

}  // namespace nlcs::collins_kernel
