#include "retrieval/internal/band_basis.h"

#include <cmath>
#include <complex>

#include "core/error.h"

namespace nlcs::internal {

BandBasis::BandBasis(int ny, int nx, double band) : ny_(ny), nx_(nx) {
  if (ny < 1 || nx < 1 || !(band > 0.0)) {
    throw InvalidArgument(Concat("band basis ", ny, "x", nx, " band ", band, ": sides must be >= 1 and band > 0"));
  }
  for (int i = 0; i < ny; ++i) {
    for (int j = 0; j < nx; ++j) {
      const double fy = std::abs(FftFrequency(i, ny)) / (ny / 2.0);
      const double fx = std::abs(FftFrequency(j, nx)) / (nx / 2.0);
      if (std::hypot(fx, fy) > band) continue;
      const Eigen::Index k = Eigen::Index(i) * nx + j;
      const Eigen::Index conjugate = Eigen::Index((ny - i) % ny) * nx + (nx - j) % nx;
      if (conjugate < k) continue;  // the pair's first member stands for it
      index_.push_back(k);
      conjugate_.push_back(conjugate);
      size_ += conjugate == k ? 1 : 2;
    }
  }
}

void BandBasis::ToField(const double* x, const Fft2<double>& fft, ComplexArray<double>* work,
                        RealArray<double>* field) const {
  const double n = double(ny_) * nx_, self = std::sqrt(n), pair = std::sqrt(n / 2.0);
  work->setZero(ny_, nx_);
  std::complex<double>* c = work->data();
  for (size_t r = 0; r < index_.size(); ++r) {
    if (conjugate_[r] == index_[r]) {
      c[index_[r]] = self * *x++;
    } else {
      const std::complex<double> v = pair * std::complex<double>(x[0], -x[1]);
      x += 2;
      c[index_[r]] = v;
      c[conjugate_[r]] = std::conj(v);
    }
  }
  fft.Inverse(c);
  *field = work->real();
}

void BandBasis::Coordinates(const RealArray<double>& field, const Fft2<double>& fft,
                            ComplexArray<double>* work, double* x) const {
  const double n = double(ny_) * nx_, self = 1.0 / std::sqrt(n), pair = std::sqrt(2.0 / n);
  *work = field.cast<std::complex<double>>();
  std::complex<double>* c = work->data();
  fft.Forward(c);
  for (size_t r = 0; r < index_.size(); ++r) {
    const std::complex<double> v = c[index_[r]];
    if (conjugate_[r] == index_[r]) {
      *x++ = self * v.real();
    } else {
      *x++ = pair * v.real();
      *x++ = -pair * v.imag();
    }
  }
}

}  // namespace nlcs::internal
