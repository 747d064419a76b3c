// Element-wise kernels of the multi-plane GS loop and the L-BFGS cost and
// gradient (retrieval/solver.cc), on
// interleaved complex samples in row-major arrays, and the GS sweep built on
// them that the retrieval and the real-time path (retrieval/realtime.cc) share. Internal: bench/gs_bench.cc
// times them on their own, so that its breakdown measures the solver's code.
#pragma once

#include <complex>
#include <cstddef>
#include <optional>
#include <vector>

#include "optics/fft.h"
#include "optics/grid.h"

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

// The L-BFGS misfit and its gradient field: returns sum w (|v| - a)^2 over
// the samples and sets v <- w (|v| - a) v/|v| (dL/dv* up to the factor 2 the
// caller applies), 0 where v = 0 (dark, as above).
template <typename T>
double MisfitGradient(std::complex<T>* v, const T* a, const T* w, std::ptrdiff_t count);

// The likelihood misfit and its gradient field (retrieval/solver.h says
// which model): with mu = c |v|^2 + s (expected counts plus the cell's
// non-signal variance s > 0) and ns > 0 the shifted measured counts,
// returns sum w [mu - ns - ns log(mu / ns)] (the deviance / 2, 0 at mu = ns)
// and sets v <- w c (1 - ns / mu) v = dL/dv*. Branch-free (a logarithm of
// its own, gs_kernels.cc) so that it vectorises; near mu = ns the term
// comes from its series, which keeps its digits.
template <typename T>
double LikelihoodGradient(std::complex<T>* v, const T* ns, const T* w, T c, T s, std::ptrdiff_t count);

// v[i][j] <- v[i][j] hy[i] hx[j] on ny rows of nx samples: a transfer
// function that factors into y and x parts, as a Fresnel transfer function
// exp(-i pi lambda z (fx^2 + fy^2)) does, costs 2 x nx + ny values in memory
// instead of nx ny.
template <typename T>
void MultiplySeparable(std::complex<T>* v, const std::complex<T>* hy, const std::complex<T>* hx,
                       int ny, int nx);

// sum[i][j] <- sum[i][j] + v[i][j] hy[i] hx[j] (the L-BFGS adjoint's sum over planes).
template <typename T>
void AddSeparableProduct(std::complex<T>* sum, const std::complex<T>* v, const std::complex<T>* hy,
                         const std::complex<T>* hx, int ny, int nx);

// The factors of the Fresnel transfer function over dz on an ny x nx FFT
// grid of pitch dy, dx (FFT order), as MultiplySeparable applies them:
// exp(-i pi lambda dz (fx^2 + fy^2)) / (nx ny) = hy[i] hx[j], hy carrying the 1/(nx ny).
template <typename T>
void SeparableFresnelHop(int ny, int nx, double dy, double dx, double wavelength, double dz,
                         std::vector<std::complex<T>>* hy, std::vector<std::complex<T>>* hx);

// The pupil-plane transforms of a GS loop with a known pupil: an Fft2Band
// over the rows that hold the pupil's non-zero samples (the field entering
// and leaving the pupil plane vanishes on the others); none when every row
// holds some (a band would save nothing) or none does.
template <typename T>
std::optional<Fft2Band<T>> PupilRowBand(const RealArray<double>& pupil, FftRigor rigor);

// One multi-plane GS sweep, in place on the pupil-plane field v (ny x nx):
// hop s < planes carries v on to free-space plane s, where ReplaceAmplitude
// puts in amplitude(s) with weight(s) (a const T*, nullptr for weight 1); hop
// `planes` carries it back to the pupil plane. Hop s multiplies the spectrum
// by hop_y[s] hop_x[s] (SeparableFresnelHop). band_in, if set, makes the first
// forward transform (v must vanish outside its rows), band_out the last
// inverse (rows outside it come out zero). Returns the replacements' misfit.
template <typename T, typename AmplitudeOf, typename WeightOf>
double FresnelSweep(std::complex<T>* v, int ny, int nx, int planes, const Fft2<T>& fft,
                    const Fft2Band<T>* band_in, const Fft2Band<T>* band_out,
                    const std::vector<std::vector<std::complex<T>>>& hop_y,
                    const std::vector<std::vector<std::complex<T>>>& hop_x, AmplitudeOf amplitude,
                    WeightOf weight) {
  const std::ptrdiff_t count = std::ptrdiff_t(ny) * nx;
  double misfit = 0.0;
  for (int s = 0; s <= planes; ++s) {
    if (s == 0 && band_in != nullptr) band_in->Forward(v);
    else fft.Forward(v);
    MultiplySeparable(v, hop_y[s].data(), hop_x[s].data(), ny, nx);
    if (s < planes) {
      fft.InverseUnscaled(v);
      misfit += ReplaceAmplitude(v, amplitude(s), weight(s), count);
    } else if (band_out != nullptr) {
      band_out->InverseUnscaled(v);
    } else {
      fft.InverseUnscaled(v);
    }
  }
  return misfit;
}

}  // namespace nlcs::internal
