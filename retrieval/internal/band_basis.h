// Coordinates for the coarse stages of the L-BFGS retrieval (retrieval/solver.cc):
// an orthonormal basis of the real fields whose spectrum lies in a low-pass band.
// Internal; tests/unit/band_basis_test.cc pins it.
#pragma once

#include <cstddef>
#include <vector>

#include "optics/fft.h"
#include "optics/grid.h"

namespace nlcs::internal {

// The real ny x nx fields whose DFT is zero outside |f| <= band f_Nyquist
// (a disc, |f| / f_Nyquist = hypot(|kx| / (nx/2), |ky| / (ny/2)) in FFT
// order), with the basis: for each pair of frequencies k, -k the fields
// sqrt(2/N) cos(2 pi k.n/N) and sqrt(2/N) sin(2 pi k.n/N); for a frequency
// that is its own conjugate (k = 0) the field 1/sqrt(N). Orthonormal under
// sum_n f[n] g[n], so L-BFGS on the coordinates takes the same steps as on
// samples projected onto the band (the change of variables is orthonormal on
// the projection's range). In DFT terms (X = Forward(x)) the coordinates
// (a, b) of a pair are sqrt(2/N) (Re X_k, -Im X_k).
class BandBasis {
 public:
  // Throws InvalidArgument unless ny, nx >= 1 and band > 0.
  BandBasis(int ny, int nx, double band);

  size_t size() const { return size_; }  // real coordinates

  // field = sum of x[v] times basis field v. work: ny x nx scratch.
  void ToField(const double* x, const Fft2<double>& fft, ComplexArray<double>* work,
               RealArray<double>* field) const;
  // x[v] = sum_n field[n] times basis field v: the coordinates of the field's
  // projection onto the band, and a gradient's coordinates.
  void Coordinates(const RealArray<double>& field, const Fft2<double>& fft,
                   ComplexArray<double>* work, double* x) const;

 private:
  int ny_, nx_;
  // Per pair (or self-conjugate frequency): its first member's flat index in
  // FFT order, and its conjugate's (the same index when self-conjugate).
  std::vector<Eigen::Index> index_, conjugate_;
  size_t size_ = 0;
};

}  // namespace nlcs::internal
