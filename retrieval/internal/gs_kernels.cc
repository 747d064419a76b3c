#include "retrieval/internal/gs_kernels.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <numbers>

#include "optics/fft.h"
#include "optics/propagator.h"

// The loops are branch-free (selects, an inverse square root by Newton steps)
// so that GCC vectorises them (`omp simd`; retrieval/CMakeLists.txt gives the
// flags that allow it). nlcs is built without -march, so each kernel is also
// compiled for AVX2+FMA (x86-64-v3) and AVX-512 (x86-64-v4) and the loader
// picks the best the CPU has (GCC function multi-versioning). On AVX-512 CPUs
// the two replacements run hand-vectorised loops instead (below), which use
// the hardware 1/sqrt estimate that no portable expression compiles to.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define NLCS_SIMD_CLONES \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#define NLCS_AVX512_KERNELS 1
#include <immintrin.h>
#else
#define NLCS_SIMD_CLONES
#define NLCS_AVX512_KERNELS 0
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

#if NLCS_AVX512_KERNELS
// The same two kernels written for AVX-512, where the hardware's 14-bit
// 1/sqrt estimate (vrsqrt14) replaces the exponent-halving guess: one Newton
// step then reaches float round-off (relative error 1.5 e^2 = 5.6e-9) and two
// reach double's (4.7e-17), against 3 and 4 steps from the guess. On an
// AVX-512 Xeon this makes the replacement 15-40 % cheaper per sample
// (docs/performance.md). The arithmetic is the portable loop's, lane by lane.
#define NLCS_AVX512 __attribute__((target("avx512f,avx512dq")))

// 16 floats or 8 doubles per register, and the lane permutations that split
// two registers of interleaved (re, im) pairs into re and im and back.
template <typename T>
struct Avx512;

template <>
struct Avx512<float> {
  using V = __m512;
  static constexpr int kLanes = 16;
  static constexpr int kSteps = 1;
  NLCS_AVX512 static V Load(const float* p) { return _mm512_loadu_ps(p); }
  NLCS_AVX512 static void Store(float* p, V v) { _mm512_storeu_ps(p, v); }
  NLCS_AVX512 static V Set(float x) { return _mm512_set1_ps(x); }
  NLCS_AVX512 static V Zero() { return _mm512_setzero_ps(); }
  NLCS_AVX512 static V Add(V a, V b) { return _mm512_add_ps(a, b); }
  NLCS_AVX512 static V Sub(V a, V b) { return _mm512_sub_ps(a, b); }
  NLCS_AVX512 static V Mul(V a, V b) { return _mm512_mul_ps(a, b); }
  NLCS_AVX512 static V Fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
  NLCS_AVX512 static V Fms(V a, V b, V c) { return _mm512_fmsub_ps(a, b, c); }
  NLCS_AVX512 static V Fnma(V a, V b, V c) { return _mm512_fnmadd_ps(a, b, c); }
  NLCS_AVX512 static __mmask16 Greater(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ); }
  NLCS_AVX512 static V RsqrtEstimate(__mmask16 m, V x) { return _mm512_maskz_rsqrt14_ps(m, x); }
  // a b in the lanes of m, `otherwise` in the others (one masked multiply, not a multiply and a blend).
  NLCS_AVX512 static V MulWhere(__mmask16 m, V a, V b, V otherwise) { return _mm512_mask_mul_ps(otherwise, m, a, b); }
  // On interleaved (re, im) pairs: (im, re) (a two-source shuffle: GCC 12's
  // one-source permute intrinsics warn of an uninitialised variable in its
  // header), and a b - c in the re lanes and a b + c in the im ones.
  NLCS_AVX512 static V Swap(V v) { return _mm512_shuffle_ps(v, v, 0xB1); }
  NLCS_AVX512 static V FmaSubAdd(V a, V b, V c) { return _mm512_fmaddsub_ps(a, b, c); }

  NLCS_AVX512 static void Split(const float* x, V* re, V* im) {
    const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
    const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    const V p = Load(x), q = Load(x + kLanes);
    *re = _mm512_permutex2var_ps(p, even, q);
    *im = _mm512_permutex2var_ps(p, odd, q);
  }
  NLCS_AVX512 static void Join(float* x, V re, V im) {
    const __m512i lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
    const __m512i hi = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
    Store(x, _mm512_permutex2var_ps(re, lo, im));
    Store(x + kLanes, _mm512_permutex2var_ps(re, hi, im));
  }
};

template <>
struct Avx512<double> {
  using V = __m512d;
  static constexpr int kLanes = 8;
  static constexpr int kSteps = 2;
  NLCS_AVX512 static V Load(const double* p) { return _mm512_loadu_pd(p); }
  NLCS_AVX512 static void Store(double* p, V v) { _mm512_storeu_pd(p, v); }
  NLCS_AVX512 static V Set(double x) { return _mm512_set1_pd(x); }
  NLCS_AVX512 static V Zero() { return _mm512_setzero_pd(); }
  NLCS_AVX512 static V Add(V a, V b) { return _mm512_add_pd(a, b); }
  NLCS_AVX512 static V Sub(V a, V b) { return _mm512_sub_pd(a, b); }
  NLCS_AVX512 static V Mul(V a, V b) { return _mm512_mul_pd(a, b); }
  NLCS_AVX512 static V Fma(V a, V b, V c) { return _mm512_fmadd_pd(a, b, c); }
  NLCS_AVX512 static V Fms(V a, V b, V c) { return _mm512_fmsub_pd(a, b, c); }
  NLCS_AVX512 static V Fnma(V a, V b, V c) { return _mm512_fnmadd_pd(a, b, c); }
  NLCS_AVX512 static __mmask8 Greater(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
  NLCS_AVX512 static V RsqrtEstimate(__mmask8 m, V x) { return _mm512_maskz_rsqrt14_pd(m, x); }
  NLCS_AVX512 static V MulWhere(__mmask8 m, V a, V b, V otherwise) { return _mm512_mask_mul_pd(otherwise, m, a, b); }
  NLCS_AVX512 static V Swap(V v) { return _mm512_shuffle_pd(v, v, 0x55); }
  NLCS_AVX512 static V FmaSubAdd(V a, V b, V c) { return _mm512_fmaddsub_pd(a, b, c); }

  NLCS_AVX512 static void Split(const double* x, V* re, V* im) {
    const __m512i even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);
    const __m512i odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
    const V p = Load(x), q = Load(x + kLanes);
    *re = _mm512_permutex2var_pd(p, even, q);
    *im = _mm512_permutex2var_pd(p, odd, q);
  }
  NLCS_AVX512 static void Join(double* x, V re, V im) {
    const __m512i lo = _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11);
    const __m512i hi = _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15);
    Store(x, _mm512_permutex2var_pd(re, lo, im));
    Store(x + kLanes, _mm512_permutex2var_pd(re, hi, im));
  }
};

// The sum of the lanes (stored and added: GCC 12's _mm512_reduce_add
// intrinsics warn of an uninitialised variable inside its own header).
template <typename T>
NLCS_AVX512 inline double LaneSum(typename Avx512<T>::V v) {
  alignas(64) T lanes[Avx512<T>::kLanes];
  Avx512<T>::Store(lanes, v);
  T sum = 0;
  for (T x : lanes) sum += x;
  return sum;
}

// 1/|v| from |v|^2 = m2 in the lit lanes, 0 in the dark ones.
template <typename T>
NLCS_AVX512 inline typename Avx512<T>::V InverseAbs(auto lit, typename Avx512<T>::V m2) {
  using A = Avx512<T>;
  typename A::V y = A::RsqrtEstimate(lit, m2);
  const typename A::V half = A::Mul(A::Set(T(0.5)), m2);
  for (int s = 0; s < A::kSteps; ++s) y = A::Mul(y, A::Fnma(A::Mul(half, y), y, A::Set(T(1.5))));
  return y;
}

// Replace<T, kUnitWeight> on the first count - count % kLanes samples; returns
// how many it did and adds their misfit to *misfit.
template <typename T, bool kUnitWeight>
NLCS_AVX512 std::ptrdiff_t ReplaceAvx512(std::complex<T>* v, const T* a, const T* w,
                                         std::ptrdiff_t count, double* misfit) {
  using A = Avx512<T>;
  T* x = reinterpret_cast<T*>(v);
  const std::ptrdiff_t done = count - count % A::kLanes;
  const typename A::V dark = A::Set(kDark<T>), one = A::Set(T(1));
  for (std::ptrdiff_t begin = 0; begin < done; begin += kChunk) {
    const std::ptrdiff_t end = std::min(done, begin + kChunk);
    typename A::V part = A::Zero();
    for (std::ptrdiff_t k = begin; k < end; k += A::kLanes) {
      typename A::V re, im;
      A::Split(x + 2 * k, &re, &im);
      const typename A::V ak = A::Load(a + k);
      const typename A::V m2 = A::Fma(re, re, A::Mul(im, im));
      const auto lit = A::Greater(m2, dark);
      const typename A::V inv = InverseAbs<T>(lit, m2);
      const typename A::V d = A::Fms(m2, inv, ak);  // |v| - a
      if constexpr (kUnitWeight) {
        part = A::Fma(d, d, part);
        const typename A::V f = A::Mul(ak, inv);
        A::Join(x + 2 * k, A::MulWhere(lit, re, f, ak), A::Mul(im, f));
      } else {
        const typename A::V wk = A::Load(w + k);
        part = A::Fma(A::Mul(wk, d), d, part);
        const typename A::V wa = A::Mul(wk, ak);
        const typename A::V f = A::Add(A::Mul(wa, inv), A::Sub(one, wk));
        A::Join(x + 2 * k, A::MulWhere(lit, re, f, wa), A::Mul(im, f));
      }
    }
    *misfit += LaneSum<T>(part);
  }
  return done;
}

// ReplacePupilAmplitude on the first count - count % kLanes samples; returns how many.
template <typename T>
NLCS_AVX512 std::ptrdiff_t PupilAvx512(std::complex<T>* v, const T* p, std::ptrdiff_t count) {
  using A = Avx512<T>;
  T* x = reinterpret_cast<T*>(v);
  const std::ptrdiff_t done = count - count % A::kLanes;
  const typename A::V dark = A::Set(kDark<T>);
  for (std::ptrdiff_t k = 0; k < done; k += A::kLanes) {
    typename A::V re, im;
    A::Split(x + 2 * k, &re, &im);
    const typename A::V pk = A::Load(p + k);
    const typename A::V m2 = A::Fma(re, re, A::Mul(im, im));
    const auto lit = A::Greater(m2, dark);
    const typename A::V f = A::Mul(pk, InverseAbs<T>(lit, m2));  // 0 in dark lanes
    A::Join(x + 2 * k, A::MulWhere(lit, re, f, pk), A::Mul(im, f));
  }
  return done;
}

// SeparableProduct<T, kAdd> below on interleaved (re, im) pairs, without the
// portable loop's splitting of re and im into separate registers and joining
// them back (lane permutations, which this Xeon runs on one port): first
// v hx = v (hx_re, hx_re) + (v_im, v_re) (-hx_im, hx_im), from two copies of
// hx laid out so, then times the row's c = hy[i]: p c = c_re p -+ c_im (p_im, p_re).
// 2 permutations and 4 multiplies or FMAs per register; 20-32 % cheaper than
// the portable loop on an AVX-512 Xeon (docs/performance.md).
// Does the first nx - nx % (kLanes / 2) samples of every row; returns that count.
template <typename T, bool kAdd>
NLCS_AVX512 int SeparableAvx512(std::complex<T>* out, const std::complex<T>* v, const std::complex<T>* hy,
                                const std::complex<T>* hx, int ny, int nx) {
  using A = Avx512<T>;
  using V = typename A::V;
  const int done = nx - nx % (A::kLanes / 2);
  // hx laid out as (re, re) and (-im, im), a strip of columns at a time on the
  // stack (no allocation: the real-time path calls this every frame).
  constexpr int kStrip = 2048;  // samples: whole rows up to 2048 (64 KB of stack in double)
  alignas(64) T re_re[2 * kStrip], minus_im_im[2 * kStrip];
  for (int j0 = 0; j0 < done; j0 += kStrip) {
    const int width = std::min(kStrip, done - j0);  // a multiple of kLanes / 2
    for (int j = 0; j < width; ++j) {
      re_re[2 * j] = re_re[2 * j + 1] = hx[j0 + j].real();
      minus_im_im[2 * j] = -hx[j0 + j].imag();
      minus_im_im[2 * j + 1] = hx[j0 + j].imag();
    }
    for (int i = 0; i < ny; ++i) {
      T* o = reinterpret_cast<T*>(out + std::ptrdiff_t(i) * nx + j0);
      const T* x = reinterpret_cast<const T*>(v + std::ptrdiff_t(i) * nx + j0);
      const V cr = A::Set(hy[i].real()), ci = A::Set(hy[i].imag());
      for (int j = 0; j < 2 * width; j += A::kLanes) {
        const V vv = A::Load(x + j);
        const V p = A::Fma(A::Swap(vv), A::Load(minus_im_im + j), A::Mul(vv, A::Load(re_re + j)));
        V product = A::FmaSubAdd(cr, p, A::Mul(ci, A::Swap(p)));
        if constexpr (kAdd) product = A::Add(A::Load(o + j), product);
        A::Store(o + j, product);
      }
    }
  }
  return done;
}

bool CpuHasAvx512() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
  return has;
}
#endif  // NLCS_AVX512_KERNELS

// The portable loops; ReplaceAmplitude and ReplacePupilAmplitude run them on
// what the AVX-512 ones leave (all of it on other CPUs).
template <typename T>
NLCS_SIMD_CLONES double ReplacePortable(std::complex<T>* v, const T* a, const T* w,
                                        std::ptrdiff_t count) {
  return w == nullptr ? Replace<T, true>(v, a, w, count) : Replace<T, false>(v, a, w, count);
}

template <typename T>
NLCS_SIMD_CLONES void PupilPortable(std::complex<T>* v, const T* p, std::ptrdiff_t count) {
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

}  // namespace

template <typename T>
NLCS_SIMD_CLONES double MisfitGradient(std::complex<T>* v, const T* a, const T* w,
                                       std::ptrdiff_t count) {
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
      part += w[k] * d * d;
      const T f = w[k] * d * inv;
      x[2 * k] = re * f;
      x[2 * k + 1] = im * f;
    }
    misfit += static_cast<double>(part);
  }
  return misfit;
}

namespace {

// log(y) for normal y > 0, branch-free so that the likelihood's loop
// vectorises (std::log does not, without -ffast-math): y = 2^e m with m in
// [sqrt(1/2), sqrt(2)), log m = 2 atanh(t) = 2 t (1 + t^2/3 + t^4/5 + ...),
// t = (m - 1) / (m + 1), |t| <= 0.172, so t^2 <= 0.0295 and the series'
// first omitted term is below 3e-17 of the sum (double, 11 terms) or 4e-9
// (float, 6). The exponent comes out of the bits by the 2^52 (2^23) trick,
// which needs no integer-to-float conversion.
template <typename T>
[[gnu::always_inline]] inline T Log(T y) {
  using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
  constexpr int kMantissaBits = sizeof(T) == 4 ? 23 : 52;
  constexpr Bits kMantissa = (Bits(1) << kMantissaBits) - 1;
  constexpr Bits kOne = std::bit_cast<Bits>(T(1));
  constexpr Bits kShifter = std::bit_cast<Bits>(T(Bits(1) << kMantissaBits));  // 2^52 (2^23)
  constexpr T kBias = T(sizeof(T) == 4 ? 127 : 1023);
  const Bits b = std::bit_cast<Bits>(y);
  T e = std::bit_cast<T>(Bits((b >> kMantissaBits) | kShifter)) - T(Bits(1) << kMantissaBits) - kBias;
  T m = std::bit_cast<T>(Bits((b & kMantissa) | kOne));
  const bool high = m > T(1.4142135623730951);
  m = high ? T(0.5) * m : m;
  e = high ? e + T(1) : e;
  const T t = (m - T(1)) / (m + T(1)), t2 = t * t;
  T series;
  if constexpr (sizeof(T) == 4) {
    series = T(1) + t2 * (T(1) / 3 + t2 * (T(1) / 5 + t2 * (T(1) / 7 + t2 * (T(1) / 9 + t2 * (T(1) / 11)))));
  } else {
    series = 1 / 21.0;
    for (int k = 9; k >= 0; --k) series = 1.0 / (2 * k + 1) + t2 * series;
  }
  return e * T(0.6931471805599453) + T(2) * t * series;
}

// Inlined into each clone of LikelihoodGradient.
template <typename T>
[[gnu::always_inline]] inline double LikelihoodLoop(std::complex<T>* v, const T* ns, const T* w, T c, T s,
                                                    std::ptrdiff_t count) {
  T* x = reinterpret_cast<T*>(v);
  double misfit = 0.0;
  for (std::ptrdiff_t begin = 0; begin < count; begin += kChunk) {
    const std::ptrdiff_t end = std::min(count, begin + kChunk);
    T part = 0;
#pragma omp simd reduction(+ : part)
    for (std::ptrdiff_t k = begin; k < end; ++k) {
      const T re = x[2 * k], im = x[2 * k + 1];
      const T mu = c * (re * re + im * im) + s;
      const T inv = T(1) / ns[k];
      // mu - ns - ns log(mu / ns) = ns (d - log(1 + d)), d = mu / ns - 1:
      // below |d| = 0.01 the two terms cancel to ~d^2/2 and their difference
      // would keep only ~2 eps / |d| of its digits, so it comes from the
      // series there (first omitted term d^8/8: < 3e-13 of the sum).
      const T d = (mu - ns[k]) * inv;
      const T series =
          d * d * (T(1) / 2 - d * (T(1) / 3 - d * (T(1) / 4 - d * (T(1) / 5 - d * (T(1) / 6 - d / 7)))));
      const T direct = d - Log(mu * inv);
      part += w[k] * ns[k] * (std::abs(d) < T(0.01) ? series : direct);
      const T f = w[k] * c * ((mu - ns[k]) / mu);
      x[2 * k] = re * f;
      x[2 * k + 1] = im * f;
    }
    misfit += static_cast<double>(part);
  }
  return misfit;
}

}  // namespace

template <typename T>
NLCS_SIMD_CLONES double LikelihoodGradient(std::complex<T>* v, const T* ns, const T* w, T c, T s,
                                           std::ptrdiff_t count) {
  return LikelihoodLoop(v, ns, w, c, s, count);
}

template <typename T>
double ReplaceAmplitude(std::complex<T>* v, const T* a, const T* w, std::ptrdiff_t count) {
  double misfit = 0.0;
  std::ptrdiff_t done = 0;
#if NLCS_AVX512_KERNELS
  if (CpuHasAvx512()) {
    done = w == nullptr ? ReplaceAvx512<T, true>(v, a, w, count, &misfit)
                        : ReplaceAvx512<T, false>(v, a, w, count, &misfit);
  }
#endif
  if (done == count) return misfit;
  return misfit + ReplacePortable(v + done, a + done, w == nullptr ? w : w + done, count - done);
}

template <typename T>
void ReplacePupilAmplitude(std::complex<T>* v, const T* p, std::ptrdiff_t count) {
  std::ptrdiff_t done = 0;
#if NLCS_AVX512_KERNELS
  if (CpuHasAvx512()) done = PupilAvx512(v, p, count);
#endif
  if (done < count) PupilPortable(v + done, p + done, count - done);
}

namespace {

// out[i][j] <- v[i][j] hy[i] hx[j], or out[i][j] + that (kAdd), for columns
// j >= first (what the AVX-512 loop left); out may be v.
template <typename T, bool kAdd>
NLCS_SIMD_CLONES void SeparablePortable(std::complex<T>* out, const std::complex<T>* v, const std::complex<T>* hy,
                                        const std::complex<T>* hx, int ny, int nx, int first) {
  const T* y = reinterpret_cast<const T*>(hx);
  for (int i = 0; i < ny; ++i) {
    T* o = reinterpret_cast<T*>(out + std::ptrdiff_t(i) * nx);
    const T* x = reinterpret_cast<const T*>(v + std::ptrdiff_t(i) * nx);
    const T cr = hy[i].real(), ci = hy[i].imag();
#pragma omp simd
    for (int j = first; j < nx; ++j) {
      const T hr = cr * y[2 * j] - ci * y[2 * j + 1];
      const T hi = cr * y[2 * j + 1] + ci * y[2 * j];
      const T a = x[2 * j], b = x[2 * j + 1];
      const T re = a * hr - b * hi, im = a * hi + b * hr;
      o[2 * j] = kAdd ? o[2 * j] + re : re;
      o[2 * j + 1] = kAdd ? o[2 * j + 1] + im : im;
    }
  }
}

template <typename T, bool kAdd>
void SeparableProduct(std::complex<T>* out, const std::complex<T>* v, const std::complex<T>* hy,
                      const std::complex<T>* hx, int ny, int nx) {
  int done = 0;
#if NLCS_AVX512_KERNELS
  if (CpuHasAvx512()) done = SeparableAvx512<T, kAdd>(out, v, hy, hx, ny, nx);
#endif
  if (done < nx) SeparablePortable<T, kAdd>(out, v, hy, hx, ny, nx, done);
}

}  // namespace

template <typename T>
void MultiplySeparable(std::complex<T>* v, const std::complex<T>* hy, const std::complex<T>* hx, int ny, int nx) {
  SeparableProduct<T, false>(v, v, hy, hx, ny, nx);
}

template <typename T>
void AddSeparableProduct(std::complex<T>* sum, const std::complex<T>* v, const std::complex<T>* hy,
                         const std::complex<T>* hx, int ny, int nx) {
  SeparableProduct<T, true>(sum, v, hy, hx, ny, nx);
}

template <typename T>
void SeparableFresnelHop(int ny, int nx, double dy, double dx, double wavelength, double dz,
                         std::vector<std::complex<T>>* hy, std::vector<std::complex<T>>* hx) {
  // The transfer function's own factors (optics/propagator.h), the 1/(nx ny)
  // of the unscaled inverse FFT carried by hy.
  const std::vector<std::complex<double>> y = FresnelTransferAxis(ny, dy, wavelength, dz, 1.0 / (double(nx) * ny));
  const std::vector<std::complex<double>> x = FresnelTransferAxis(nx, dx, wavelength, dz);
  hy->assign(y.begin(), y.end());
  hx->assign(x.begin(), x.end());
}

template <typename T>
std::optional<Fft2Band<T>> PupilRowBand(const RealArray<double>& pupil, FftRigor rigor) {
  const int ny = static_cast<int>(pupil.rows());
  int first = ny, last = -1;  // rows holding light
  for (int i = 0; i < ny; ++i) {
    if ((pupil.row(i) != 0.0).any()) {
      first = std::min(first, i);
      last = i;
    }
  }
  if (last < 0 || last - first + 1 == ny) return std::nullopt;
  return Fft2Band<T>(ny, static_cast<int>(pupil.cols()), first, last + 1, rigor);
}

template std::optional<Fft2Band<float>> PupilRowBand<float>(const RealArray<double>&, FftRigor);
template std::optional<Fft2Band<double>> PupilRowBand<double>(const RealArray<double>&, FftRigor);
template void SeparableFresnelHop<float>(int, int, double, double, double, double,
                                         std::vector<std::complex<float>>*, std::vector<std::complex<float>>*);
template void SeparableFresnelHop<double>(int, int, double, double, double, double,
                                          std::vector<std::complex<double>>*, std::vector<std::complex<double>>*);
template double ReplaceAmplitude<float>(std::complex<float>*, const float*, const float*,
                                        std::ptrdiff_t);
template double ReplaceAmplitude<double>(std::complex<double>*, const double*, const double*,
                                         std::ptrdiff_t);
template double LikelihoodGradient<float>(std::complex<float>*, const float*, const float*, float, float,
                                         std::ptrdiff_t);
template double LikelihoodGradient<double>(std::complex<double>*, const double*, const double*, double, double,
                                          std::ptrdiff_t);
template double MisfitGradient<float>(std::complex<float>*, const float*, const float*, std::ptrdiff_t);
template double MisfitGradient<double>(std::complex<double>*, const double*, const double*, std::ptrdiff_t);
template void ReplacePupilAmplitude<float>(std::complex<float>*, const float*, std::ptrdiff_t);
template void ReplacePupilAmplitude<double>(std::complex<double>*, const double*, std::ptrdiff_t);
template void AddSeparableProduct<float>(std::complex<float>*, const std::complex<float>*,
                                         const std::complex<float>*, const std::complex<float>*, int, int);
template void AddSeparableProduct<double>(std::complex<double>*, const std::complex<double>*,
                                          const std::complex<double>*, const std::complex<double>*, int, int);
template void MultiplySeparable<float>(std::complex<float>*, const std::complex<float>*,
                                       const std::complex<float>*, int, int);
template void MultiplySeparable<double>(std::complex<double>*, const std::complex<double>*,
                                        const std::complex<double>*, int, int);

}  // namespace nlcs::internal
