#include "retrieval/internal/gs_kernels.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <numbers>

#include "optics/fft.h"

// The loops are branch-free (selects, an inverse square root by Newton steps)
// so that GCC vectorises them (`omp simd`; retrieval/CMakeLists.txt gives the
// flags that allow it). nlcs is built without -march, so each kernel is also
// compiled for AVX2+FMA (x86-64-v3) and AVX-512 (x86-64-v4) and the loader
// picks the best the CPU has (GCC function multi-versioning).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define NLCS_SIMD_CLONES \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define NLCS_SIMD_CLONES
#endif

namespace nlcs::internal {
namespace {

// Partial sums run in T over chunks of this many samples and add up in double.
constexpr std::ptrdiff_t kChunk = 1024;

// 1/sqrt(x) for normal x > 0 without the square-root and division units,
// whose throughput bounds these loops on some CPUs (an AVX-512 Xeon: ~20
// cycles per 16 floats): the exponent-halving guess (relative error < 3.5e-2)
// and Newton steps y <- y (3/2 - x y^2 / 2), each squaring the error (times
// 3/2): 1.8e-3, 4.6e-6, 3.2e-11, 1.5e-21. 3 steps reach float round-off, 4
// double's.
template <typename T>
[[gnu::always_inline]] inline T InverseSqrt(T x) {
  using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
  constexpr Bits kMagic = sizeof(T) == 4 ? Bits(0x5f375a86u) : Bits(0x5fe6eb50c7b537a9ull);
  T y = std::bit_cast<T>(Bits(kMagic - (std::bit_cast<Bits>(x) >> 1)));
  const T half = T(0.5) * x;
  constexpr int kSteps = sizeof(T) == 4 ? 3 : 4;
  for (int s = 0; s < kSteps; ++s) y = y * (T(1.5) - half * y * y);
  return y;
}

// Samples at or below the smallest normal number count as dark (v = 0): the
// guess above needs a normal x, and such a sample's phase is noise anyway.
template <typename T>
constexpr T kDark = std::numeric_limits<T>::min();

// Inlined into each clone of ReplaceAmplitude, so it is compiled for each ISA.
template <typename T, bool kUnitWeight>
[[gnu::always_inline]] inline double Replace(std::complex<T>* v, const T* a, const T* w, std::ptrdiff_t count) {
  T* x = reinterpret_cast<T*>(v);
  double misfit = 0.0;
  for (std::ptrdiff_t begin = 0; begin < count; begin += kChunk) {
    const std::ptrdiff_t end = std::min(count, begin + kChunk);
    T part = 0;
#pragma omp simd reduction(+ : part)
    for (std::ptrdiff_t k = begin; k < end; ++k) {
      const T re = x[2 * k], im = x[2 * k + 1];
      const T m2 = re * re + im * im;
      const bool lit = m2 > kDark<T>;
      const T r = InverseSqrt(lit ? m2 : T(1));
      const T inv = lit ? r : T(0);  // 1/|v|, 0 where v = 0
      const T d = m2 * inv - a[k];   // |v| - a
      if constexpr (kUnitWeight) {
        part += d * d;
        const T f = a[k] * inv;
        x[2 * k] = re * f + (lit ? T(0) : a[k]);
        x[2 * k + 1] = im * f;
      } else {
        part += w[k] * d * d;
        const T wa = w[k] * a[k];
        const T f = wa * inv + (T(1) - w[k]);
        x[2 * k] = re * f + (lit ? T(0) : wa);
        x[2 * k + 1] = im * f;
      }
    }
    misfit += static_cast<double>(part);
  }
  return misfit;
}

}  // namespace

template <typename T>
NLCS_SIMD_CLONES double ReplaceAmplitude(std::complex<T>* v, const T* a, const T* w,
                                         std::ptrdiff_t count) {
  return w == nullptr ? Replace<T, true>(v, a, w, count) : Replace<T, false>(v, a, w, count);
}

template <typename T>
NLCS_SIMD_CLONES void ReplacePupilAmplitude(std::complex<T>* v, const T* p, std::ptrdiff_t count) {
  T* x = reinterpret_cast<T*>(v);
#pragma omp simd
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    const T re = x[2 * k], im = x[2 * k + 1];
    const T m2 = re * re + im * im;
    const bool lit = m2 > kDark<T>;
    const T r = InverseSqrt(lit ? m2 : T(1));
    const T f = lit ? p[k] * r : T(0);
    x[2 * k] = lit ? re * f : p[k];
    x[2 * k + 1] = im * f;
  }
}

template <typename T>
NLCS_SIMD_CLONES void MultiplySeparable(std::complex<T>* v, const std::complex<T>* hy,
                                        const std::complex<T>* hx, int ny, int nx) {
  const T* y = reinterpret_cast<const T*>(hx);
  for (int i = 0; i < ny; ++i) {
    T* x = reinterpret_cast<T*>(v + std::ptrdiff_t(i) * nx);
    const T cr = hy[i].real(), ci = hy[i].imag();
#pragma omp simd
    for (int j = 0; j < nx; ++j) {
      const T hr = cr * y[2 * j] - ci * y[2 * j + 1];
      const T hi = cr * y[2 * j + 1] + ci * y[2 * j];
      const T a = x[2 * j], b = x[2 * j + 1];
      x[2 * j] = a * hr - b * hi;
      x[2 * j + 1] = a * hi + b * hr;
    }
  }
}

template <typename T>
void SeparableFresnelHop(int ny, int nx, double dy, double dx, double wavelength, double dz,
                         std::vector<std::complex<T>>* hy, std::vector<std::complex<T>>* hx) {
  const double phase = -std::numbers::pi * wavelength * dz;
  hy->resize(static_cast<size_t>(ny));
  hx->resize(static_cast<size_t>(nx));
  for (int i = 0; i < ny; ++i) {
    const double f = FftFrequency(i, ny) / (ny * dy);
    (*hy)[i] = std::complex<T>(std::polar(1.0 / (double(nx) * ny), phase * f * f));
  }
  for (int j = 0; j < nx; ++j) {
    const double f = FftFrequency(j, nx) / (nx * dx);
    (*hx)[j] = std::complex<T>(std::polar(1.0, phase * f * f));
  }
}

template void SeparableFresnelHop<float>(int, int, double, double, double, double,
                                         std::vector<std::complex<float>>*, std::vector<std::complex<float>>*);
template void SeparableFresnelHop<double>(int, int, double, double, double, double,
                                          std::vector<std::complex<double>>*, std::vector<std::complex<double>>*);
template double ReplaceAmplitude<float>(std::complex<float>*, const float*, const float*,
                                        std::ptrdiff_t);
template double ReplaceAmplitude<double>(std::complex<double>*, const double*, const double*,
                                         std::ptrdiff_t);
template void ReplacePupilAmplitude<float>(std::complex<float>*, const float*, std::ptrdiff_t);
template void ReplacePupilAmplitude<double>(std::complex<double>*, const double*, std::ptrdiff_t);
template void MultiplySeparable<float>(std::complex<float>*, const std::complex<float>*,
                                       const std::complex<float>*, int, int);
template void MultiplySeparable<double>(std::complex<double>*, const std::complex<double>*,
                                        const std::complex<double>*, int, int);

}  // namespace nlcs::internal
