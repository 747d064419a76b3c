// Pins the FFT convention stated in optics/fft.h.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <random>
#include <string>

#include "core/error.h"
#include "core/log.h"
#include "optics/fft.h"
#include "optics/grid.h"

using namespace nlcs;
using cd = std::complex<double>;

namespace {
ComplexArray<double> RandomArray(int ny, int nx, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  ComplexArray<double> a(ny, nx);
  for (int i = 0; i < a.size(); ++i) a.data()[i] = cd(g(rng), g(rng));
  return a;
}
}  // namespace

TEST_CASE("forward transform has sign -1 and no normalisation") {
  const int ny = 4, nx = 6;
  ComplexArray<double> a = ComplexArray<double>::Zero(ny, nx);
  a(0, 1) = 1.0;  // delta at x index 1
  Fft2<double>(ny, nx).Forward(a.data());
  for (int i = 0; i < ny; ++i) {
    for (int k = 0; k < nx; ++k) {
      const cd expected = std::polar(1.0, -2.0 * std::numbers::pi * k / nx);
      CHECK(std::abs(a(i, k) - expected) < 1e-14);
    }
  }
}

TEST_CASE("inverse undoes forward and Parseval holds (double and float)") {
  for (auto [ny, nx] : {std::pair{8, 8}, {6, 10}, {9, 7}}) {
    const ComplexArray<double> a0 = RandomArray(ny, nx, 42);
    ComplexArray<double> a = a0;
    Fft2<double> fft(ny, nx);
    fft.Forward(a.data());
    // Parseval for the unnormalised DFT: sum |X|^2 = N sum |x|^2.
    CHECK(a.abs2().sum() == doctest::Approx(double(nx) * ny * a0.abs2().sum()).epsilon(1e-12));
    fft.Inverse(a.data());
    CHECK((a - a0).abs().maxCoeff() < 1e-12);

    ComplexArray<float> f0 = a0.cast<std::complex<float>>();
    ComplexArray<float> f = f0;
    Fft2<float> ffft(ny, nx);
    ffft.Forward(f.data());
    ffft.Inverse(f.data());
    CHECK((f - f0).abs().maxCoeff() < 1e-5f);  // float epsilon times log N
  }
}

TEST_CASE("centred transform: origin at index N/2 in and out, even and odd N") {
  for (int n : {8, 9}) {
    ComplexArray<double> a = ComplexArray<double>::Zero(n, n);
    a(n / 2, n / 2 + 1) = 1.0;  // delta at x = +1 sample
    Fft2<double>(n, n).CentredForward(a.data());
    for (int k = 0; k < n; ++k) {
      const cd expected = std::polar(1.0, -2.0 * std::numbers::pi * (k - n / 2) / n);
      CHECK(std::abs(a(0, k) - expected) < 1e-13);
    }
    ComplexArray<double> b = RandomArray(n, n, 7), b0 = b;
    Fft2<double> fft(n, n);
    fft.CentredForward(b.data());
    fft.CentredInverse(b.data());
    CHECK((b - b0).abs().maxCoeff() < 1e-12);
  }
}

TEST_CASE("frequency index of FFT order") {
  CHECK(FftFrequency(0, 8) == 0);
  CHECK(FftFrequency(3, 8) == 3);
  CHECK(FftFrequency(4, 8) == -4);
  CHECK(FftFrequency(7, 8) == -1);
  CHECK(FftFrequency(4, 9) == 4);
  CHECK(FftFrequency(5, 9) == -4);
}

TEST_CASE("misaligned data gives the same result as aligned data") {
  const int n = 16;
  const ComplexArray<double> a0 = RandomArray(n, n, 3);
  ComplexArray<double> aligned = a0;
  Fft2<double> fft(n, n);
  fft.Forward(aligned.data());
  std::vector<cd> storage(n * n + 1);
  cd* shifted = storage.data() + 1;  // 16-byte offset from the vector's start
  std::copy(a0.data(), a0.data() + n * n, shifted);
  fft.Forward(shifted);
  double max_diff = 0;
  for (int i = 0; i < n * n; ++i) max_diff = std::max(max_diff, std::abs(shifted[i] - aligned.data()[i]));
  CHECK(max_diff < 1e-12);
}

TEST_CASE("two-thread plans agree with one-thread plans") {
  const int n = 64;
  const ComplexArray<double> a0 = RandomArray(n, n, 11);
  ComplexArray<double> one = a0, two = a0;
  Fft2<double>(n, n).Forward(one.data());
  SetFftThreads(2);
  Fft2<double>(n, n).Forward(two.data());
  SetFftThreads(1);
  CHECK((one - two).abs().maxCoeff() < 1e-10);
}

TEST_CASE("row-band transforms match Fft2 on fields that vanish outside the band (double and float)") {
  // Bands: inside, touching either edge, one row, every row; odd and even shapes,
  // and a band start whose offset breaks the planning alignment (odd nx).
  struct Case {
    int ny, nx, begin, end;
  };
  for (const Case c : {Case{16, 16, 4, 12}, Case{12, 10, 0, 5}, Case{9, 7, 3, 9}, Case{8, 6, 5, 6},
                       Case{6, 10, 0, 6}, Case{11, 13, 1, 10}}) {
    CAPTURE(c.ny);
    CAPTURE(c.nx);
    CAPTURE(c.begin);
    CAPTURE(c.end);
    ComplexArray<double> a0 = RandomArray(c.ny, c.nx, 19);
    for (int i = 0; i < c.ny; ++i) {
      if (i < c.begin || i >= c.end) a0.row(i).setZero();
    }
    const Fft2<double> full(c.ny, c.nx, FftRigor::kEstimate);
    const Fft2Band<double> band(c.ny, c.nx, c.begin, c.end, FftRigor::kEstimate);
    ComplexArray<double> expected = a0, got = a0;
    full.Forward(expected.data());
    band.Forward(got.data());
    // Both are sums of ny nx terms of unit size: round-off ~1e-15 x sqrt(N).
    CHECK((got - expected).abs().maxCoeff() < 1e-12);

    // Inverse of a spectrum that fills every row: exact in the band, zero outside.
    const ComplexArray<double> s0 = RandomArray(c.ny, c.nx, 23);
    expected = s0;
    got = s0;
    full.InverseUnscaled(expected.data());
    band.InverseUnscaled(got.data());
    for (int i = 0; i < c.ny; ++i) {
      const bool in = i >= c.begin && i < c.end;
      const double diff = in ? (got.row(i) - expected.row(i)).abs().maxCoeff() : got.row(i).abs().maxCoeff();
      CHECK(diff < 1e-12);
    }

    ComplexArray<float> f = a0.cast<std::complex<float>>();
    Fft2Band<float>(c.ny, c.nx, c.begin, c.end, FftRigor::kEstimate).Forward(f.data());
    ComplexArray<double> de = a0;
    full.Forward(de.data());
    // float epsilon x sqrt(N) x the field's size (~sqrt(N)).
    CHECK((f.cast<cd>() - de).abs().maxCoeff() < 1e-4);
  }
}

TEST_CASE("row-band transforms refuse an empty or out-of-range band") {
  CHECK_THROWS_AS(Fft2Band<double>(8, 8, 4, 4, FftRigor::kEstimate), InvalidArgument);
  CHECK_THROWS_AS(Fft2Band<double>(8, 8, -1, 4, FftRigor::kEstimate), InvalidArgument);
  CHECK_THROWS_AS(Fft2Band<double>(8, 8, 2, 9, FftRigor::kEstimate), InvalidArgument);
  CHECK_THROWS_AS(Fft2Band<float>(0, 8, 0, 1, FftRigor::kEstimate), InvalidArgument);
}

TEST_CASE("a wisdom store keeps each timed plan once, and one it cannot use costs a warning, not the plan") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("nlcs-fft-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  struct Closed {
    fs::path dir;
    ~Closed() {  // pass or fail: no store left open, nothing left behind
      SetFftWisdomStore("");
      fs::remove_all(dir);
    }
  } closed{dir};
  const fs::path store = dir / "store";
  const auto read = [](const fs::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  SetFftWisdomStore(store.string());
  CHECK(GetFftWisdomStore() == store.string());
  const fs::path floats = store / "measure.fftwf";
  CHECK_FALSE(fs::exists(floats));

  // Shapes no other test plans, so the process's plan cache has none of them.
  Fft2<float>(18, 30, FftRigor::kMeasure);
  REQUIRE(fs::exists(floats));
  const std::string first = read(floats);
  CHECK(first.find("fftwf_wisdom") != std::string::npos);
  Fft2<float>(30, 18, FftRigor::kMeasure);  // a new shape is added
  const std::string second = read(floats);
  CHECK(second.size() > first.size());
  CHECK_FALSE(fs::exists(store / "measure.fftw"));  // each precision and rigour has its file
  Fft2<float>(14, 22);  // estimated plans neither use nor change the store
  CHECK(read(floats) == second);

  std::vector<std::string> warnings;
  const WarningHandler previous =
      SetWarningHandler([&](const std::string& m) { warnings.push_back(m); });
  std::ofstream(store / "patient.fftwf") << "not wisdom";
  CHECK_NOTHROW(Fft2<float>(18, 30, FftRigor::kPatient));
  REQUIRE(warnings.size() == 1);
  CHECK(warnings[0].find("patient.fftwf: not FFTW wisdom this FFTW reads; delete it") != std::string::npos);
  CHECK(warnings[0].find("planning without the store") != std::string::npos);
  CHECK(GetFftWisdomStore().empty());  // given up for the rest of the process
  std::ofstream(dir / "file") << "a file, not a folder";
  SetFftWisdomStore((dir / "file").string());
  CHECK_NOTHROW(Fft2<float>(22, 14, FftRigor::kMeasure));
  REQUIRE(warnings.size() == 2);
  CHECK(warnings[1].find("cannot make the FFT wisdom store") != std::string::npos);
  SetWarningHandler(previous);
}
