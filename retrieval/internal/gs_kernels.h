// Element-wise kernels of the multi-plane GS loop (retrieval/solver.cc), on
// interleaved complex samples in row-major arrays. Internal: bench/gs_bench.cc
// times them on their own, so that its breakdown measures the solver's code.
#pragma once

#include <complex>
#include <cstddef>
#include <vector>

namespace nlcs::internal {

// v <- w a v/|v| + (1 - w) v for the `count` samples, with v/|v| = 1 where
// v = 0 (a weighted blend of the measured amplitude a and the field); w ==
// nullptr means w = 1 everywhere. Returns sum w (|v| - a)^2 over the samples,
// the misfit before the replacement.
template <typename T>
double ReplaceAmplitude(std::complex<T>* v, const T* a, const T* w, std::ptrdiff_t count);

// v <- p v/|v|, and p where v = 0 (the known pupil amplitude p). "v = 0" here and above
// includes |v|^2 at or below the smallest normal number (a dark sample).
template <typename T>
void ReplacePupilAmplitude(std::complex<T>* v, const T* p, std::ptrdiff_t count);

// v[i][j] <- v[i][j] hy[i] hx[j] on ny rows of nx samples: a transfer
// function that factors into y and x parts, as a Fresnel transfer function
// exp(-i pi lambda z (fx^2 + fy^2)) does, costs 2 x nx + ny values in memory
// instead of nx ny.
template <typename T>
void MultiplySeparable(std::complex<T>* v, const std::complex<T>* hy, const std::complex<T>* hx,
                       int ny, int nx);

// The factors of the Fresnel transfer function over dz on an ny x nx FFT
// grid of pitch dy, dx (FFT order), as MultiplySeparable applies them:
// exp(-i pi lambda dz (fx^2 + fy^2)) / (nx ny) = hy[i] hx[j], hy carrying the 1/(nx ny).
template <typename T>
void SeparableFresnelHop(int ny, int nx, double dy, double dx, double wavelength, double dz,
                         std::vector<std::complex<T>>* hy, std::vector<std::complex<T>>* hx);

}  // namespace nlcs::internal
