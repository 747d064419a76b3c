// Scalar diffraction propagators behind one interface.
//
// Every propagator is made for one input grid, wavelength and system and
// prepares its transfer functions or matrices in the constructor, so Forward
// and Backward only execute (plan once, execute many).
//
// Phase convention: all propagators drop the carrier exp(i k L) of the
// optical path, keeping the Collins prefactor 1/(i lambda B) and the
// quadratic phases. Sign: a field exp(+i 2 pi x sin(theta) / lambda)
// travels towards +x. Fields are scalar, paraxial unless stated.
//
// Forward maps a field on input_grid() to one on output_grid(); Backward is
// the inverse map (output plane back to the input plane), exact where the
// docs of the class say so. Adjoint (where offered) is the conjugate
// transpose of the discrete operator, a different thing from Backward.
#pragma once

#include <complex>
#include <memory>
#include <string>
#include <vector>

#include "optics/abcd.h"
#include "optics/fft.h"
#include "optics/field.h"

namespace nlcs {

template <typename T>
class Propagator {
 public:
  virtual ~Propagator() = default;
  virtual std::string Name() const = 0;
  const Grid& input_grid() const { return input_grid_; }
  const Grid& output_grid() const { return output_grid_; }
  double wavelength() const { return wavelength_; }
  // Axial path length added to field.z by Forward (m).
  double distance() const { return distance_; }
  // How this propagator's FFT plans are chosen (optics/fft.h); kEstimate
  // unless its owner asks for timed ones.
  FftRigor fft_rigor() const { return fft_rigor_; }
  void set_fft_rigor(FftRigor rigor) { fft_rigor_ = rigor; }

  // Throws InvalidArgument if in's grid or wavelength differ from the
  // propagator's, or if in holds a non-finite sample.
  BasicField<T> Forward(const BasicField<T>& in) const;
  BasicField<T> Backward(const BasicField<T>& out) const;
  // In-place variants for hot loops; the field's grid must match and, where
  // input and output grids differ, the field's grid is replaced.
  virtual void ForwardInPlace(BasicField<T>& field) const = 0;
  virtual void BackwardInPlace(BasicField<T>& field) const = 0;

 protected:
  Propagator(const Grid& input_grid, const Grid& output_grid, double wavelength, double distance);
  void CheckField(const BasicField<T>& field, const Grid& expected, const char* direction) const;

 private:
  Grid input_grid_;
  Grid output_grid_;
  double wavelength_;
  double distance_;
  FftRigor fft_rigor_ = FftRigor::kEstimate;
};

// The Fresnel transfer function over z (m) at `wavelength` (m),
//   H(fx, fy) = exp(-i pi lambda z (fx^2 + fy^2)),
// separates: H(fx_j, fy_i) = h_y[i] h_x[j]. This is one axis' factor on an
// n-point FFT grid of pitch `pitch` (m), in FFT order (element k at the
// frequency FftFrequency(k, n) / (n pitch)), each times `scale`:
//   h[k] = scale exp(-i pi lambda z f_k^2).
// The one place the transfer function is written: FresnelTransferFunction
// below and the retrieval's free-space hops (retrieval/) are built from it.
std::vector<std::complex<double>> FresnelTransferAxis(int n, double pitch, double wavelength, double z,
                                                      double scale = 1.0);

// Fresnel transfer function (paraxial), same grid in and out:
//   H(fx, fy) = exp(-i pi lambda z (fx^2 + fy^2)) (FresnelTransferAxis).
// Periodic on the grid; unitary (Backward is exact and equals the adjoint).
// Valid when z <= N dx^2 / lambda (Voelz & Roggemann 2009): otherwise the
// transfer function's chirp is undersampled and the result aliases.
template <typename T>
class FresnelTransferFunction final : public Propagator<T> {
 public:
  FresnelTransferFunction(const Grid& grid, double wavelength, double z);
  std::string Name() const override { return "fresnel-tf"; }
  void ForwardInPlace(BasicField<T>& field) const override;
  void BackwardInPlace(BasicField<T>& field) const override;

 private:
  std::shared_ptr<const ComplexArray<T>> transfer_;  // H / N in FFT order
};

struct AngularSpectrumOptions {
  // Zero the spatial frequencies whose transfer-function chirp is
  // undersampled (Matsushima & Shimobaba 2009, Eq. 13, with the padded grid).
  bool band_limit = true;
  // 1: compute on the grid (periodic). 2: zero-pad to twice each side so the
  // linear (not circular) convolution is obtained, then crop.
  int pad_factor = 2;
};

// Angular spectrum of plane waves (exact scalar solution of Helmholtz):
//   H = exp(i 2 pi z (sqrt(1/lambda^2 - fx^2 - fy^2) - 1/lambda)), evanescent
// components set to zero. Same grid in and out. With band_limit = false and
// pad_factor = 1 and no evanescent frequencies (dx > lambda/2) it is unitary
// and Backward is exact; otherwise Backward inverts it on the passband.
template <typename T>
class AngularSpectrum final : public Propagator<T> {
 public:
  AngularSpectrum(const Grid& grid, double wavelength, double z,
                  AngularSpectrumOptions options = {});
  std::string Name() const override;
  void ForwardInPlace(BasicField<T>& field) const override;
  void BackwardInPlace(BasicField<T>& field) const override;
  // Largest |fx| kept by the band limit (1/m).
  double BandLimitX() const { return band_limit_x_; }

 private:
  void Apply(BasicField<T>& field, bool conjugate) const;
  AngularSpectrumOptions options_;
  double band_limit_x_ = 0.0;
  std::shared_ptr<const ComplexArray<T>> transfer_;  // on the padded grid, FFT order, / N
};

// Collins integral of a paraxial system with B != 0 evaluated by one FFT
// (Fresnel impulse-response "single FFT" when A = D = 1, B = z):
//   U2(x2) = 1/(i lambda B) exp(i pi D x2^2/(lambda B))
//            sum_x1 exp(i pi A x1^2/(lambda B)) exp(-i 2 pi x1 x2/(lambda B)) U1(x1) dx1 dy1.
// The output pitch is fixed by the DFT: dx2 = lambda |B| / (nx dx1). Backward
// is the exact inverse of the discrete map. Energy (sum |u|^2 dx dy) is conserved.
// Valid when the input chirp exp(i pi A x1^2/(lambda B)) is sampled, i.e.
// dx1 <= lambda |B| / (|A| L) for grid extent L; for free space this is
// z >= N dx^2 / lambda, the complement of the transfer-function regime.
template <typename T>
class FftCollins : public Propagator<T> {
 public:
  FftCollins(const Grid& grid, double wavelength, const Abcd& system, double physical_length,
             std::string name = "fft-collins");
  std::string Name() const override { return name_; }
  const Abcd& system() const { return system_; }
  void ForwardInPlace(BasicField<T>& field) const override;
  void BackwardInPlace(BasicField<T>& field) const override;

 private:
  std::string name_;
  Abcd system_;
  std::shared_ptr<const ComplexArray<T>> input_chirp_;   // exp(i pi A x1^2 / (lambda B))
  std::shared_ptr<const ComplexArray<T>> output_chirp_;  // prefactor * exp(i pi D x2^2/(lambda B))
};

// Fresnel single-FFT propagation over z (impulse response; output pitch lambda z / (N dx)).
template <typename T>
class FresnelSingleFft final : public FftCollins<T> {
 public:
  FresnelSingleFft(const Grid& grid, double wavelength, double z);
};

// Fraunhofer: a thin lens of focal length f at the input plane, detector at
// its back focal plane (system [0 f; -1/f 1]); output pitch lambda f / (N dx).
// Includes the output phase exp(i pi x2^2 / (lambda f)) the Collins integral
// gives for this layout. Zero-pad the input (Resize) for finer focal sampling.
template <typename T>
class Fraunhofer final : public FftCollins<T> {
 public:
  Fraunhofer(const Grid& grid, double wavelength, double focal_length);
};

// Collins integral of any paraxial system with B != 0 as two matrix products
// (matrix Fourier transform, Soummer et al. 2007; linear canonical transform,
// Shakir et al. 2015), with free input and output sampling:
//   U2 = Ey' U1 Ex'^T,  Ex'[k, n] = c exp(i pi (A x1n^2 - 2 x1n x2k + D x2k^2)/(lambda B)) dx1,
// with c = 1/sqrt(i lambda B) per axis. No periodic wrap-around. Backward is
// the Collins operator of the inverse system from output back to input grid:
// exact in the continuum, and in the discrete case when both grids are
// critically sampled (dx1 dx2 = lambda |B| / N); Adjoint is the exact
// conjugate transpose.
// Output samples may sit off the grid's lattice by a constant offset (m):
// x2 = (k - n/2) dx2 + offset, e.g. sub-pixel centres for pixel integration.
struct SampleOffset {
  double x = 0.0;
  double y = 0.0;
};

template <typename T>
class MatrixCollins final : public Propagator<T> {
 public:
  MatrixCollins(const Grid& input_grid, const Grid& output_grid, double wavelength,
                const Abcd& system, double physical_length = 0.0, SampleOffset offset = {});
  std::string Name() const override { return "matrix-collins"; }
  const Abcd& system() const { return system_; }
  void ForwardInPlace(BasicField<T>& field) const override;
  void BackwardInPlace(BasicField<T>& field) const override;
  // Conjugate transpose of Forward: a field on output_grid() to input_grid().
  BasicField<T> Adjoint(const BasicField<T>& out) const;

  using Matrix = Eigen::Matrix<std::complex<T>, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

 private:
  static Matrix Kernel(int n_out, double pitch_out, double offset_out, int n_in, double pitch_in,
                       double offset_in, double wavelength, const Abcd& m);
  Abcd system_;
  Matrix ex_, ey_;          // forward kernels
  Matrix ex_inv_, ey_inv_;  // kernels of the inverse system (output -> input)
};

extern template class Propagator<float>;
extern template class Propagator<double>;
extern template class FresnelTransferFunction<float>;
extern template class FresnelTransferFunction<double>;
extern template class AngularSpectrum<float>;
extern template class AngularSpectrum<double>;
extern template class FftCollins<float>;
extern template class FftCollins<double>;
extern template class FresnelSingleFft<float>;
extern template class FresnelSingleFft<double>;
extern template class Fraunhofer<float>;
extern template class Fraunhofer<double>;
extern template class MatrixCollins<float>;
extern template class MatrixCollins<double>;

}  // namespace nlcs
