// The coarse-stage coordinates of the L-BFGS retrieval (retrieval/internal/band_basis.h):
// an orthonormal basis of the band-limited real fields, so that optimising the
// coordinates is optimising the low-pass projected samples.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/error.h"
#include "optics/fft.h"
#include "optics/grid.h"
#include "retrieval/internal/band_basis.h"
#include "test_util.h"

using namespace nlcs;

namespace {

// The low-pass projection by the FFT mask, as the retrieval used to apply it.
RealArray<double> Project(const RealArray<double>& f, double band) {
  const int ny = static_cast<int>(f.rows()), nx = static_cast<int>(f.cols());
  ComplexArray<double> c = f.cast<std::complex<double>>();
  const Fft2<double> fft(ny, nx);
  fft.Forward(c.data());
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) {
      const double fy = std::abs(FftFrequency(i, ny)) / (ny / 2.0);
      const double fx = std::abs(FftFrequency(j, nx)) / (nx / 2.0);
      if (std::hypot(fx, fy) > band) c(i, j) = 0.0;
    }
  fft.Inverse(c.data());
  return c.real();
}

}  // namespace

TEST_CASE("band basis: orthonormal coordinates of the low-pass projection, even and odd grids") {
  struct Case {
    int ny, nx;
    double band;
  };
  for (const Case c : {Case{32, 32, 0.25}, Case{24, 18, 0.5}, Case{17, 21, 0.3}, Case{16, 16, 0.0625}}) {
    CAPTURE(c.ny);
    CAPTURE(c.nx);
    CAPTURE(c.band);
    const internal::BandBasis basis(c.ny, c.nx, c.band);
    const Fft2<double> fft(c.ny, c.nx);
    ComplexArray<double> work;
    // Dimension: one coordinate per frequency in the band (pairs give two, k = 0 one).
    int in_band = 0;
    for (int i = 0; i < c.ny; ++i)
      for (int j = 0; j < c.nx; ++j) {
        const double fy = std::abs(FftFrequency(i, c.ny)) / (c.ny / 2.0);
        const double fx = std::abs(FftFrequency(j, c.nx)) / (c.nx / 2.0);
        in_band += std::hypot(fx, fy) <= c.band ? 1 : 0;
      }
    CHECK(basis.size() == static_cast<size_t>(in_band));

    // Coordinates then field gives the projection (round-off of two transforms: 1e-13).
    const RealArray<double> f = test::RandomReal(c.ny, c.nx, 5);
    std::vector<double> x(basis.size());
    basis.Coordinates(f, fft, &work, x.data());
    RealArray<double> back;
    basis.ToField(x.data(), fft, &work, &back);
    CHECK((back - Project(f, c.band)).abs().maxCoeff() < 1e-12);

    // Field then coordinates gives the coordinates back: the basis is orthonormal.
    std::mt19937 rng(9);
    std::normal_distribution<double> g;
    std::vector<double> y(basis.size()), y_back(basis.size());
    for (double& v : y) v = g(rng);
    RealArray<double> field;
    basis.ToField(y.data(), fft, &work, &field);
    basis.Coordinates(field, fft, &work, y_back.data());
    double worst = 0.0;
    for (size_t v = 0; v < y.size(); ++v) worst = std::max(worst, std::abs(y[v] - y_back[v]));
    CHECK(worst < 1e-12);
    // Parseval: sum of squares of a band field equals that of its coordinates.
    double coords = 0.0;
    for (double v : y) coords += v * v;
    CHECK(field.square().sum() == doctest::Approx(coords).epsilon(1e-12));
  }
}

TEST_CASE("band basis refuses an empty band or grid") {
  CHECK_THROWS_AS(internal::BandBasis(8, 8, 0.0), InvalidArgument);
  CHECK_THROWS_AS(internal::BandBasis(0, 8, 0.5), InvalidArgument);
}
