// The one FFT layer of nlcs; fft.cc is the only file that includes <fftw3.h>.
//
// Convention (pinned by tests/unit/fft_test.cc):
//  * Forward:  X[k] = sum_n x[n] exp(-2 pi i n k / N), unnormalised.
//  * Inverse:  x[n] = (1/N) sum_k X[k] exp(+2 pi i n k / N), so
//    Inverse(Forward(x)) == x. InverseUnscaled omits the 1/N for hot loops
//    that fold it into a transfer function.
//  * 2-D transforms act on row-major arrays (row = y, column = x); N = nx ny.
//  * Raw transforms use FFT order: frequency index 0 at element 0, index k
//    means k for k < N - N/2 and k - N for the rest (FftFrequency).
//  * Centred transforms treat element N/2 (integer division) as the origin of
//    both the input and the output, matching Grid: CentredForward computes
//    X[k] = sum_n x[n] exp(-2 pi i (n - N/2)(k - N/2) / N).
//
// Plans are made once per (shape, precision, direction, threads, rigour) and
// cached for the life of the process (plan once, execute many). The planning
// rigour belongs to whoever asks for a plan (FftRigor, default kEstimate);
// there is no process-wide rigour. Timed plans repeat from run to run through
// a wisdom store that the program's main() opens (SetFftWisdomStore).
#pragma once

#include <complex>
#include <memory>
#include <string>
#include <vector>

namespace nlcs {

namespace internal {
template <typename T>
struct FftPlan;  // an FFTW plan; defined in fft.cc
}  // namespace internal

// How FFTW picks the algorithm of a plan. The algorithms differ in their
// round-off (a few ulp per transform), so the choice decides the last bits
// of every result.
//  * kEstimate: FFTW's cost model, nothing timed and no wisdom used: the same
//    algorithm, and so the same bits, on every run of one build on one
//    machine, whatever else the process planned. The default. Slow at some
//    shapes (a 256^2 float transform ~12x a timed plan's: power-of-two
//    strides), so hot loops use timed plans.
//  * kMeasure, kPatient: the fastest of the candidates FFTW times (PATIENT
//    tries more). Timing noise may pick another algorithm in another process,
//    so they repeat from run to run only through a wisdom store (below).
enum class FftRigor { kEstimate, kMeasure, kPatient };
const char* FftRigorName(FftRigor rigor);  // "estimate", "measure", "patient"

// Threads used by plans made after this call (>= 1).
void SetFftThreads(int num_threads);
int GetFftThreads();

// Timed plans that repeat: a folder of FFTW wisdom shared by every process
// that opens it. While a store is open, a kMeasure or kPatient plan is
// rebuilt from the store's wisdom for that rigour when the store knows the
// shape (nothing timed), and otherwise timed once and added, under a lock so
// that processes planning a new shape at the same time agree on one plan. A
// shape's plan, and the last bits of everything computed with it, then stay
// the same from run to run for as long as the store is kept; a deleted store
// is timed afresh (the first run after that sets the new bits). Without a
// store, timed plans are timed in each process. For main() (nlcs opens
// DefaultFftWisdomStore()) and tests, before the first timed plan; library
// code never calls it. "" closes the store. The folder is made when the first
// timed plan needs it; that plan throws IoError if it cannot be.
void SetFftWisdomStore(const std::string& folder);
std::string GetFftWisdomStore();
// $NLCS_FFTW_WISDOM when set (set to nothing: no store); else
// fftw-wisdom-HOST (wisdom describes one machine's CPU) in $XDG_CACHE_HOME/nlcs
// or ~/.cache/nlcs; "" without a home.
std::string DefaultFftWisdomStore();

// Signed frequency index of element k of an n-point FFT (FFT order).
inline int FftFrequency(int k, int n) { return k < n - n / 2 ? k : k - n; }

// An in-place 2-D complex FFT of fixed shape ny x nx. Cheap to copy.
template <typename T>
class Fft2 {
 public:
  // Fetches (or makes) cached plans for this shape, planned with `rigor`.
  // Throws InvalidArgument unless both sides are >= 1.
  Fft2(int ny, int nx, FftRigor rigor = FftRigor::kEstimate);

  int nx() const { return nx_; }
  int ny() const { return ny_; }

  // In place on ny*nx contiguous row-major samples. Any alignment works;
  // 64-byte aligned data (Eigen's with NLCS alignment) avoids a copy.
  void Forward(std::complex<T>* data) const;
  void Inverse(std::complex<T>* data) const;
  void InverseUnscaled(std::complex<T>* data) const;
  // Centred variants (origin at index N/2 in and out), see the header comment.
  void CentredForward(std::complex<T>* data) const;
  void CentredInverse(std::complex<T>* data) const;           // normalised
  void CentredInverseUnscaled(std::complex<T>* data) const;  // without 1/N

 private:
  void Shift(std::complex<T>* data, bool to_fft_order) const;
  int nx_;
  int ny_;
  std::shared_ptr<const internal::FftPlan<T>> forward_;
  std::shared_ptr<const internal::FftPlan<T>> backward_;
};

extern template class Fft2<float>;
extern template class Fft2<double>;

// Fft2's Forward and InverseUnscaled for fields that vanish outside a band of
// rows [row_begin, row_end): the transforms along x run on the band's rows
// only, those along y on every column. Forward's input must be zero outside
// the band (those rows are not read); InverseUnscaled's output is exact inside
// the band and set to zero outside it. A pupil-plane field in a retrieval grid
// padded for the far planes is such a field: with the band half the rows, a
// forward and inverse pair costs about 0.8 of Fft2's (docs/performance.md).
template <typename T>
class Fft2Band {
 public:
  // Throws InvalidArgument unless 0 <= row_begin < row_end <= ny.
  Fft2Band(int ny, int nx, int row_begin, int row_end, FftRigor rigor = FftRigor::kEstimate);

  void Forward(std::complex<T>* data) const;
  void InverseUnscaled(std::complex<T>* data) const;

  int row_begin() const { return row_begin_; }
  int row_end() const { return row_end_; }

 private:
  int nx_, ny_, row_begin_, row_end_;
  std::shared_ptr<const internal::FftPlan<T>> rows_forward_, rows_backward_;
  std::shared_ptr<const internal::FftPlan<T>> columns_forward_, columns_backward_;
};

extern template class Fft2Band<float>;
extern template class Fft2Band<double>;

// A 2-D real-to-real discrete cosine transform of fixed shape ny x nx, double
// precision, on row-major samples (row = y). Cheap to copy; plans are cached
// like Fft2's.
//
// Convention (pinned by tests/unit/unwrap_test.cc): the orthonormal DCT-II,
// separable along both axes. Along an axis of N samples
//   Forward (DCT-II):  X[k] = s(k) sum_n x[n] cos(pi k (n + 1/2) / N),
//   Inverse (DCT-III): x[n] = sum_k s(k) X[k] cos(pi k (n + 1/2) / N),
// with s(0) = sqrt(1/N) and s(k) = sqrt(2/N) for k >= 1; in 2-D X[l][k]
// applies this along y (index l) and along x (index k). The transform matrix is
// orthogonal, so Inverse is the transpose of Forward, Inverse(Forward(x)) == x
// and sum X^2 == sum x^2 (Parseval). Element [0][0] is the mean times
// sqrt(nx ny). The basis is even about n = -1/2 and n = N - 1/2 (mirror
// boundaries), so it diagonalises the 3-point Laplacian with Neumann
// boundaries: x[n-1] - 2 x[n] + x[n+1] (x[-1] = x[0], x[N] = x[N-1]) has
// eigenvalue 2 cos(pi k / N) - 2 on mode k.
class Dct2 {
 public:
  // Fetches (or makes) cached FFTW REDFT10/REDFT01 plans for this shape,
  // planned with `rigor`. Throws InvalidArgument unless both sides are >= 1.
  Dct2(int ny, int nx, FftRigor rigor = FftRigor::kEstimate);

  int nx() const { return nx_; }
  int ny() const { return ny_; }

  // In place on ny*nx contiguous row-major doubles; any alignment works.
  void Forward(double* data) const;
  void Inverse(double* data) const;

 private:
  int nx_;
  int ny_;
  // Per-axis factors that turn FFTW's unnormalised REDFT10 (output) and
  // REDFT01 (input) into the orthonormal pair.
  std::vector<double> forward_scale_x_, forward_scale_y_;
  std::vector<double> inverse_scale_x_, inverse_scale_y_;
  std::shared_ptr<const internal::FftPlan<double>> forward_;
  std::shared_ptr<const internal::FftPlan<double>> backward_;
};

}  // namespace nlcs
