#include <cmath>
#include <numbers>
#include <type_traits>

#include "core/error.h"
#include "optics/collins_kernel.h"
#include "optics/fft.h"
#include "optics/propagator.h"

namespace nlcs {
namespace {

constexpr double kPi = std::numbers::pi;

// Spatial frequency (1/m) of element k of an n-point FFT at pitch d.
double Frequency(int k, int n, double d) { return FftFrequency(k, n) / (n * d); }

void RequireNonZeroDistance(double z, const char* what) {
  RequireFinite(z, Concat(what, ": distance z (m)"));
  if (z == 0.0) {
    throw InvalidArgument(Concat(what,
                                 ": distance z = 0 m: nothing to propagate (use the field "
                                 "as it is)"));
  }
}

}  // namespace

// ---------------------------------------------------------------- Propagator

template <typename T>
Propagator<T>::Propagator(const Grid& input_grid, const Grid& output_grid, double wavelength,
                          double distance)
    : input_grid_(input_grid),
      output_grid_(output_grid),
      wavelength_(wavelength),
      distance_(distance) {
  input_grid_.Validate("propagator input grid");
  output_grid_.Validate("propagator output grid");
  RequirePositive(wavelength, "wavelength (m)");
}

template <typename T>
void Propagator<T>::CheckField(const BasicField<T>& field, const Grid& expected,
                               const char* direction) const {
  RequireSameGrid(field.grid, expected, Concat(Name(), " ", direction, ": field grid"));
  if (std::abs(field.wavelength - wavelength_) > 1e-12 * wavelength_) {
    throw InvalidArgument(Concat(Name(), " ", direction, ": field wavelength ", field.wavelength,
                                 " m differs from the propagator's ", wavelength_, " m"));
  }
  NLCS_CHECK(field.data.rows() == field.grid.ny && field.data.cols() == field.grid.nx,
             "field array ", field.data.rows(), "x", field.data.cols(), " vs grid ",
             field.grid.Describe());
}

template <typename T>
BasicField<T> Propagator<T>::Forward(const BasicField<T>& in) const {
  CheckField(in, input_grid_, "forward");
  if (!in.AllFinite()) {
    throw InvalidArgument(Concat(Name(), " forward: input field has non-finite samples"));
  }
  BasicField<T> out = in;
  ForwardInPlace(out);
  return out;
}

template <typename T>
BasicField<T> Propagator<T>::Backward(const BasicField<T>& out) const {
  CheckField(out, output_grid_, "backward");
  if (!out.AllFinite()) {
    throw InvalidArgument(Concat(Name(), " backward: input field has non-finite samples"));
  }
  BasicField<T> in = out;
  BackwardInPlace(in);
  return in;
}

// --------------------------------------------------- Fresnel transfer function

std::vector<std::complex<double>> FresnelTransferAxis(int n, double pitch, double wavelength,
                                                      double z, double scale) {
  if (n < 1)
    throw InvalidArgument(Concat("Fresnel transfer function: ", n, " samples: must be >= 1"));
  RequirePositive(pitch, "Fresnel transfer function: pitch (m)");
  RequirePositive(wavelength, "Fresnel transfer function: wavelength (m)");
  RequireFinite(z, "Fresnel transfer function: distance z (m)");
  const double phase = -kPi * wavelength * z;
  std::vector<std::complex<double>> h(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double f = Frequency(k, n, pitch);
    h[static_cast<size_t>(k)] = std::polar(scale, phase * f * f);
  }
  return h;
}

template <typename T>
FresnelTransferFunction<T>::FresnelTransferFunction(const Grid& grid, double wavelength, double z)
    : Propagator<T>(grid, grid, wavelength, z) {
  RequireNonZeroDistance(z, "Fresnel transfer function");
  auto h = std::make_shared<ComplexArray<T>>(grid.ny, grid.nx);
  // H / N, the inverse FFT's normalisation carried by the y factor.
  const std::vector<std::complex<double>> hy = FresnelTransferAxis(
      grid.ny, grid.dy, wavelength, z, 1.0 / static_cast<double>(grid.NumSamples()));
  const std::vector<std::complex<double>> hx = FresnelTransferAxis(grid.nx, grid.dx, wavelength, z);
  for (int i = 0; i < grid.ny; ++i) {
    for (int j = 0; j < grid.nx; ++j) (*h)(i, j) = std::complex<T>(hy[i] * hx[j]);
  }
  transfer_ = std::move(h);
}

template <typename T>
void FresnelTransferFunction<T>::ForwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->input_grid(), "forward");
  Fft2<T> fft(field.grid.ny, field.grid.nx, this->fft_rigor());
  fft.Forward(field.data.data());
  field.data *= *transfer_;
  fft.InverseUnscaled(field.data.data());
  field.z += this->distance();
}

template <typename T>
void FresnelTransferFunction<T>::BackwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->output_grid(), "backward");
  Fft2<T> fft(field.grid.ny, field.grid.nx, this->fft_rigor());
  fft.Forward(field.data.data());
  field.data *= transfer_->conjugate();
  fft.InverseUnscaled(field.data.data());
  field.z -= this->distance();
}

// ------------------------------------------------------------ angular spectrum

template <typename T>
AngularSpectrum<T>::AngularSpectrum(const Grid& grid, double wavelength, double z,
                                    AngularSpectrumOptions options)
    : Propagator<T>(grid, grid, wavelength, z), options_(options) {
  RequireNonZeroDistance(z, "angular spectrum");
  if (options.pad_factor != 1 && options.pad_factor != 2) {
    throw InvalidArgument(
        Concat("angular spectrum: pad_factor = ", options.pad_factor, ": must be 1 or 2"));
  }
  const int nx = grid.nx * options.pad_factor;
  const int ny = grid.ny * options.pad_factor;
  // Matsushima & Shimobaba 2009, Eq. (13), with the padded window's frequency step.
  auto limit = [&](double extent) {
    const double du = 1.0 / extent;
    return 1.0 / (wavelength * std::sqrt(std::pow(2.0 * du * z, 2) + 1.0));
  };
  const double limit_x = options.band_limit ? limit(nx * grid.dx) : INFINITY;
  const double limit_y = options.band_limit ? limit(ny * grid.dy) : INFINITY;
  band_limit_x_ = limit_x;
  const double inv_l2 = 1.0 / (wavelength * wavelength);
  const double scale = 1.0 / (static_cast<double>(nx) * ny);
  auto h = std::make_shared<ComplexArray<T>>(ny, nx);
  for (int i = 0; i < ny; ++i) {
    const double fy = Frequency(i, ny, grid.dy);
    for (int j = 0; j < nx; ++j) {
      const double fx = Frequency(j, nx, grid.dx);
      const double kz2 = inv_l2 - fx * fx - fy * fy;
      if (kz2 <= 0.0 || std::abs(fx) > limit_x || std::abs(fy) > limit_y) {
        (*h)(i, j) = 0;
        continue;
      }
      // sqrt(1/l^2 - f^2) - 1/l written to avoid cancellation at small f.
      const double f2 = fx * fx + fy * fy;
      const double dk = -f2 / (std::sqrt(kz2) + 1.0 / wavelength);
      (*h)(i, j) = std::complex<T>(std::polar(scale, 2.0 * kPi * z * dk));
    }
  }
  transfer_ = std::move(h);
}

template <typename T>
std::string AngularSpectrum<T>::Name() const {
  std::string name = options_.band_limit ? "band-limited-angular-spectrum" : "angular-spectrum";
  if (options_.pad_factor == 2) name += "(2x padded)";
  return name;
}

template <typename T>
void AngularSpectrum<T>::Apply(BasicField<T>& field, bool conjugate) const {
  const int pad = options_.pad_factor;
  const Grid grid = field.grid;
  BasicField<T> work = pad == 1 ? std::move(field) : Resize(field, grid.nx * pad, grid.ny * pad);
  Fft2<T> fft(work.grid.ny, work.grid.nx, this->fft_rigor());
  fft.Forward(work.data.data());
  if (conjugate) {
    work.data *= transfer_->conjugate();
  } else {
    work.data *= *transfer_;
  }
  fft.InverseUnscaled(work.data.data());
  field = pad == 1 ? std::move(work) : Resize(work, grid.nx, grid.ny);
}

template <typename T>
void AngularSpectrum<T>::ForwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->input_grid(), "forward");
  Apply(field, false);
  field.z += this->distance();
}

template <typename T>
void AngularSpectrum<T>::BackwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->output_grid(), "backward");
  Apply(field, true);
  field.z -= this->distance();
}

// ------------------------------------------------------------- FFT Collins

namespace {

Grid FftCollinsOutputGrid(const Grid& in, double wavelength, const Abcd& m, const char* what) {
  in.Validate(Concat(what, ": input grid"));
  RequirePositive(wavelength, "wavelength (m)");
  if (!m.AllFinite()) throw InvalidArgument(Concat(what, ": system matrix has a non-finite entry"));
  if (m.b == 0.0) {
    throw InvalidArgument(Concat(what, ": B = 0 (an imaging relation): no Fourier kernel exists"));
  }
  const double lb = wavelength * std::abs(m.b);
  return Grid::Make(in.nx, in.ny, lb / (in.nx * in.dx), lb / (in.ny * in.dy),
                    Concat(what, ": output grid"));
}

// exp(i pi curvature (x^2 + y^2)) * prefactor on `grid`.
template <typename T>
std::shared_ptr<const ComplexArray<T>> Chirp(const Grid& grid, double curvature,
                                             std::complex<double> prefactor) {
  auto chirp = std::make_shared<ComplexArray<T>>(grid.ny, grid.nx);
  for (int i = 0; i < grid.ny; ++i) {
    const double y = grid.Y(i);
    for (int j = 0; j < grid.nx; ++j) {
      const double x = grid.X(j);
      (*chirp)(i, j) =
          std::complex<T>(prefactor * std::polar(1.0, kPi * curvature * (x * x + y * y)));
    }
  }
  return chirp;
}

}  // namespace

template <typename T>
FftCollins<T>::FftCollins(const Grid& grid, double wavelength, const Abcd& system,
                          double physical_length, std::string name)
    : Propagator<T>(grid, FftCollinsOutputGrid(grid, wavelength, system, name.c_str()), wavelength,
                    physical_length),
      name_(std::move(name)),
      system_(system) {
  const double lb = wavelength * system.b;
  input_chirp_ = Chirp<T>(grid, system.a / lb, 1.0);
  const std::complex<double> prefactor = grid.CellArea() / (std::complex<double>(0.0, 1.0) * lb);
  output_chirp_ = Chirp<T>(this->output_grid(), system.d / lb, prefactor);
}

template <typename T>
void FftCollins<T>::ForwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->input_grid(), "forward");
  field.data *= *input_chirp_;
  Fft2<T> fft(field.grid.ny, field.grid.nx, this->fft_rigor());
  // exp(-i 2 pi x1 x2 / (lambda B)): a forward DFT for B > 0, an inverse one for B < 0.
  if (system_.b > 0) {
    fft.CentredForward(field.data.data());
  } else {
    fft.CentredInverseUnscaled(field.data.data());
  }
  field.data *= *output_chirp_;
  field.grid = this->output_grid();
  field.z += this->distance();
}

template <typename T>
void FftCollins<T>::BackwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->output_grid(), "backward");
  field.data /= *output_chirp_;
  Fft2<T> fft(field.grid.ny, field.grid.nx, this->fft_rigor());
  if (system_.b > 0) {
    fft.CentredInverse(field.data.data());
  } else {
    fft.CentredForward(field.data.data());
    field.data /= static_cast<T>(field.grid.NumSamples());
  }
  field.data *= input_chirp_->conjugate();
  field.grid = this->input_grid();
  field.z -= this->distance();
}

template <typename T>
FresnelSingleFft<T>::FresnelSingleFft(const Grid& grid, double wavelength, double z)
    : FftCollins<T>(grid, wavelength,
                    (RequireNonZeroDistance(z, "Fresnel single FFT"), FreeSpace(z)), z,
                    "fresnel-single-fft") {}

template <typename T>
Fraunhofer<T>::Fraunhofer(const Grid& grid, double wavelength, double focal_length)
    : FftCollins<T>(grid, wavelength,
                    (RequirePositive(focal_length, "Fraunhofer focal length (m)"),
                     FreeSpace(focal_length) * ThinLens(focal_length)),
                    focal_length, "fraunhofer") {}

// ------------------------------------------------------------- matrix Collins

template <typename T>
typename MatrixCollins<T>::Matrix MatrixCollins<T>::Kernel(int n_out, double pitch_out,
                                                           double offset_out, int n_in,
                                                           double pitch_in, double offset_in,
                                                           double wavelength, const Abcd& m) {
  const double lb = wavelength * m.b;
  const std::complex<double> c = pitch_in / std::sqrt(std::complex<double>(0.0, lb));
  Matrix kernel(n_out, n_in);
  for (int k = 0; k < n_out; ++k) {
    const double x2 = (k - n_out / 2) * pitch_out + offset_out;
    for (int n = 0; n < n_in; ++n) {
      const double x1 = (n - n_in / 2) * pitch_in + offset_in;
      const double phase = kPi * (m.a * x1 * x1 - 2.0 * x1 * x2 + m.d * x2 * x2) / lb;
      kernel(k, n) = std::complex<T>(c * std::polar(1.0, phase));
    }
  }
  return kernel;
}

template <typename T>
MatrixCollins<T>::MatrixCollins(const Grid& input_grid, const Grid& output_grid, double wavelength,
                                const Abcd& system, double physical_length, SampleOffset offset)
    : Propagator<T>(input_grid, output_grid, wavelength, physical_length), system_(system) {
  RequireFinite(offset.x, "matrix Collins output offset x (m)");
  RequireFinite(offset.y, "matrix Collins output offset y (m)");
  if (!system.AllFinite()) throw InvalidArgument("matrix Collins: system has a non-finite entry");
  if (system.b == 0.0) {
    throw InvalidArgument("matrix Collins: B = 0 (an imaging relation): no Collins kernel exists");
  }
  if (std::abs(system.Determinant() - 1.0) > 1e-9) {
    throw InvalidArgument(Concat("matrix Collins: det = ", system.Determinant(),
                                 ": must be 1 (input and output in the same medium)"));
  }
  const Abcd inv = system.Inverse();
  ex_ = Kernel(output_grid.nx, output_grid.dx, offset.x, input_grid.nx, input_grid.dx, 0.0,
               wavelength, system);
  ey_ = Kernel(output_grid.ny, output_grid.dy, offset.y, input_grid.ny, input_grid.dy, 0.0,
               wavelength, system);
  ex_inv_ = Kernel(input_grid.nx, input_grid.dx, 0.0, output_grid.nx, output_grid.dx, offset.x,
                   wavelength, inv);
  ey_inv_ = Kernel(input_grid.ny, input_grid.dy, 0.0, output_grid.ny, output_grid.dy, offset.y,
                   wavelength, inv);
}

template <typename T>
void MatrixCollins<T>::ForwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->input_grid(), "forward");
  Matrix out(ey_.rows(), ex_.rows());
  if constexpr (std::is_same_v<T, float>) {
    // The simulator's cost: on the machine's widest SIMD (optics/collins_kernel.h).
    collins_kernel::Product(ey_.data(), static_cast<int>(ey_.rows()), static_cast<int>(ey_.cols()),
                            field.data.data(), static_cast<int>(field.data.cols()), ex_.data(),
                            static_cast<int>(ex_.rows()), out.data());
  } else {
    out = ey_ * field.data.matrix() * ex_.transpose();
  }
  field.data = out.array();
  field.grid = this->output_grid();
  field.z += this->distance();
}

template <typename T>
void MatrixCollins<T>::BackwardInPlace(BasicField<T>& field) const {
  this->CheckField(field, this->output_grid(), "backward");
  Matrix in = ey_inv_ * field.data.matrix() * ex_inv_.transpose();
  field.data = in.array();
  field.grid = this->input_grid();
  field.z -= this->distance();
}

template <typename T>
BasicField<T> MatrixCollins<T>::Adjoint(const BasicField<T>& out) const {
  this->CheckField(out, this->output_grid(), "adjoint");
  BasicField<T> in(this->input_grid(), out.wavelength, out.z - this->distance());
  in.data = (ey_.adjoint() * out.data.matrix() * ex_.conjugate()).array();
  return in;
}

template class Propagator<float>;
template class Propagator<double>;
template class FresnelTransferFunction<float>;
template class FresnelTransferFunction<double>;
template class AngularSpectrum<float>;
template class AngularSpectrum<double>;
template class FftCollins<float>;
template class FftCollins<double>;
template class FresnelSingleFft<float>;
template class FresnelSingleFft<double>;
template class Fraunhofer<float>;
template class Fraunhofer<double>;
template class MatrixCollins<float>;
template class MatrixCollins<double>;

}  // namespace nlcs
