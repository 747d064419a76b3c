// Atmospheric phase screens: von Karman / Kolmogorov statistics by the FFT
// method with low-frequency (subharmonic) compensation, and frozen flow.
//
// Statistics. The phase (rad) has the power spectral density
//   PSD(f) = 0.023 r0^(-5/3) (f^2 + 1/L0^2)^(-11/6)   rad^2 m^2,
// f in cycles/m, r0 the Fried parameter at the wavelength the phase is wanted
// in, L0 the outer scale (none = infinite = Kolmogorov, whose structure
// function is D(r) = 6.88 (r/r0)^(5/3)).
//
// Method. A screen of n x n samples at pitch dx is
//   phi(x) = Re sum_k c_k exp(2 pi i f_k . x) + g . x,
// with c_k independent complex Gaussians (real and imaginary parts of unit
// variance) times sqrt(w_k), w_k the PSD integrated over the frequency cell of
// f_k, so each cell adds w_k rad^2 of variance and the expected structure
// function is D(r) = 2 sum_k w_k (1 - cos 2 pi f_k . r).
//  * The FFT grid (McGlamery 1976) holds f_k = k / (n dx), df = 1 / (n dx).
//  * Subharmonics (Lane, Glindemann & Dainty 1992) refine the grid near the
//    origin, evaluated directly (not by FFT; separable, so cheap): level 1
//    replaces the 5 x 5 FFT cells around DC by 15 x 15 cells of side df / 3,
//    less its own central 5 x 5, which level 2 splits again, and so on for
//    `subharmonic_levels` levels. Lane's scheme splits only the DC cell into
//    3 x 3; splitting 5 x 5 also resolves the angles at the pupil scale of a
//    screen twice the pupil (f ~ 2 df), where the FFT grid alone makes the
//    two astigmatism variances differ by 25 % (0.5 % here).
//  * Weights. PSD ~ f^(-11/3) changes several-fold across a cell next to the
//    origin, so its centre value times the area under-weights those cells
//    (Lane's screens are 29 % short of 6.88 (r/r0)^(5/3) at n/4), the defect
//    Johansson & Gavel (1994) corrected by re-weighting the subharmonics.
//    Here each subharmonic cell carries
//      w = integral over the cell of PSD(f) |f|^2 / |f_centre|^2,
//    the cell's exact share of D(r) while 2 pi f r << 1, which holds where
//    the weighting matters. FFT cells use PSD(f_centre) times the cell area.
//  * The last level's central cell (side df / 3^levels) is not dropped: its
//    frequencies advance the phase by at most pi / 3^levels across the
//    screen, so their content is a tilt g (to (pi / 3^levels)^2 / 12 of their
//    share of D(r): 0.1 % at 3 levels), drawn with the variance integral of
//    PSD(f) (2 pi f_x)^2 over the cell (and likewise for y).
// For n = 128 and 3 levels the expected statistics (the sums above,
// evaluated exactly) are: Kolmogorov structure function within 1.6 % of
// 6.88 (r/r0)^(5/3) from 2 to 32 samples, the 1.6 % at 2 samples being the
// band limit (no power above the Nyquist frequency 1 / (2 dx)); over a
// 64-sample pupil, piston-removed variance within 1 % of theory for
// L0 = infinity, 10 D, 2 D, D/2, and Zernike variances Z4..Z10 within 1.5 %
// of Noll's. subharmonic_levels = 0 gives the textbook FFT screen (centre
// weights, nothing below df), 65 % short of 6.88 (r/r0)^(5/3) at n/4.
//
// Arrays follow grid.h: row-major, row i is y, column j is x. Screens are
// deterministic for a given generator state; the mean (piston) is whatever
// the draw gives.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <utility>
#include <vector>

#include "optics/grid.h"

namespace nlcs {

struct PhaseScreenOptions {
  int n = 256;                        // samples per side (8 .. 65536)
  double pitch = 0.0;                 // m per sample (> 0)
  double r0 = 0.0;                    // Fried parameter (m) at the wavelength of the phase (> 0)
  std::optional<double> outer_scale;  // m (> 0); none = Kolmogorov (infinite L0)
  // Lane et al. 1992 / Johansson & Gavel 1994 low-frequency correction, see
  // the header comment; 0 = plain FFT. 0 .. 16.
  int subharmonic_levels = 3;

  // Throws InvalidArgument "phase screen <field> = <value> <unit>: <rule>".
  void Validate() const;
};

namespace internal {
class ScreenSynthesizer;  // defined in turbulence.cc
// A screen's subharmonic coefficients (one matrix per level) and its tilt
// (rad/m), which ScreenSynthesizer evaluates at any sample.
struct LowOrder {
  std::vector<Eigen::MatrixXcd> coefficients;
  double gx = 0.0, gy = 0.0;
};
}  // namespace internal

// Makes many screens with the same options: the weights, subharmonic bases
// and FFT plan are prepared once in the constructor (which validates the
// options). Cheap to copy; the Make functions are const and may run on
// several threads at once, each thread with its own random engine.
class PhaseScreenGenerator {
 public:
  explicit PhaseScreenGenerator(const PhaseScreenOptions& options);

  // An n x n screen (rad). Consumes 2 n^2 + 450 subharmonic_levels + 2
  // normal deviates from `rng` (std::normal_distribution<double>).
  RealArray<double> Make(std::mt19937_64& rng) const;
  // Two independent screens for about the cost of one: the real and the
  // imaginary part of the same complex sum are uncorrelated (the weights are
  // even in f) and so, being Gaussian, independent. .first is exactly what
  // Make would return from the same rng state; 2 more deviates (the second
  // tilt) are consumed.
  std::pair<RealArray<double>, RealArray<double>> MakePair(std::mt19937_64& rng) const;
  // Make (second == nullptr) or MakePair (otherwise) into arrays the caller
  // keeps between calls: they are resized only if needed, which spares long
  // loops an allocation, and its page faults, per screen. Same draws, same
  // screens.
  void MakeInto(std::mt19937_64& rng, RealArray<double>& first,
                RealArray<double>* second = nullptr) const;

  const PhaseScreenOptions& options() const { return options_; }
  Grid grid() const { return Grid::Square(options_.n, options_.pitch); }

 private:
  PhaseScreenOptions options_;
  std::shared_ptr<const internal::ScreenSynthesizer> synth_;
};

// One n x n screen (rad); identical to PhaseScreenGenerator(options).Make(rng).
RealArray<double> MakePhaseScreen(const PhaseScreenOptions& options, std::mt19937_64& rng);

// r0 at `to_wavelength` given r0 at `from_wavelength` (all m): r0 scales as
// lambda^(6/5), since the phase variance goes as lambda^-2 and as r0^(-5/3).
// Throws InvalidArgument unless all three are finite and > 0.
double ScaleR0(double r0, double from_wavelength, double to_wavelength);

// Frozen flow (Taylor's hypothesis): one screen, made once from `seed`,
// translated by wind_speed / frame_rate (m) per frame along wind_direction
// (rad from +x towards +y), seen through an n x n window at the window's
// pitch:
//   Frame(k)(x) = screen(x - k v / frame_rate),
// so the pattern moves downwind and Frame(k + 1) is Frame(k) shifted by the
// wind displacement. The screen is the n x n window's statistics on a P x P
// grid, P = 2 n (rounded up to a fast FFT size; frame 0 is the top-left n x n
// of it): its FFT part is periodic and wraps around, and its subharmonics and
// tilt, which are not, are evaluated wherever the window is. So the screen,
// and every frame, depends only on the window, the wind and the seed, never
// on how many frames a run takes, and any k >= 0 has a frame; the small
// scales repeat after P samples of travel (the low orders do not). Samples
// off the grid are bilinearly interpolated; a position within 1e-9 samples
// of a grid point takes that sample exactly, so whole-sample displacements
// give exact shifts, across the wrap too.
class FrozenFlow {
 public:
  // window: statistics and sampling of the frames (window.n per side).
  // wind_speed (m/s, finite, >= 0), wind_direction (rad, finite), frame_rate
  // (Hz, > 0). Throws InvalidArgument naming the argument.
  FrozenFlow(const PhaseScreenOptions& window, double wind_speed, double wind_direction,
             double frame_rate, std::uint64_t seed);
  ~FrozenFlow();

  // The window at time k / frame_rate (rad), window.n x window.n. Throws
  // InvalidArgument if k < 0 or the wind has moved it more than 2^40 samples.
  RealArray<double> Frame(int k) const;

  const PhaseScreenOptions& window() const { return window_; }
  // Displacement of the pattern per frame, in window samples along x and y.
  double shift_x() const { return shift_x_; }
  double shift_y() const { return shift_y_; }
  // The screen's grid, P x P (its FFT part's period).
  Grid screen_grid() const;

 private:
  PhaseScreenOptions window_;
  double shift_x_ = 0.0;  // samples per frame
  double shift_y_ = 0.0;
  std::shared_ptr<const internal::ScreenSynthesizer> synth_;
  RealArray<double> periodic_;  // the FFT part, P x P
  internal::LowOrder low_;
};

}  // namespace nlcs
