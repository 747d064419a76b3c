// The matrix Collins operator's products, out = ey * in * ex^T for row-major
// single-precision complex matrices (ey: n_out_y x n_in_y, in: n_in_y x
// n_in_x, ex: n_out_x x n_in_x), on the widest SIMD the machine has:
// AVX-512 (F, DQ) + FMA, or AVX2 + FMA, where the CPU reports them
// (collins_kernel_avx512.cc, collins_kernel_avx2.cc, each built for its set
// alone), else the baseline build. One thread; the same numbers on every run
// of one machine (a machine with another instruction set rounds differently,
// as FFTW's own SIMD choice does).
#pragma once

#include <complex>

namespace nlcs::collins_kernel {

void Product(const std::complex<float>* ey, int n_out_y, int n_in_y, const std::complex<float>* in,
             int n_in_x, const std::complex<float>* ex, int n_out_x, std::complex<float>* out);
// Where Product runs the AVX-512 or the AVX2 + FMA build.
bool UsesAvx512();
bool UsesAvx2();
// "AVX-512", "AVX2+FMA" or "baseline x86-64": the build Product runs.
const char* InstructionSet();

}  // namespace nlcs::collins_kernel
