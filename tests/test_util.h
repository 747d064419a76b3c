// Helpers shared by the test suites.
#pragma once

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "io/pokes.h"
#include "optics/aperture.h"
#include "optics/field.h"

namespace nlcs::test {

// A fresh folder of the test's own under the system's temporary folder
// ("nlcs-<name>-<pid>"), removed when it goes out of scope, pass or fail.
struct ScratchFolder {
  std::filesystem::path path;
  explicit ScratchFolder(const std::string& name)
      : path(std::filesystem::temp_directory_path() / ("nlcs-" + name + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchFolder() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  // The path of `name` inside the folder.
  std::string operator/(const std::string& name) const { return (path / name).string(); }
  // Writes `text` (bytes as given) to `name` inside the folder, making its folders; returns its path.
  std::string Write(const std::string& name, const std::string& text) const {
    const std::filesystem::path p = path / name;
    std::filesystem::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }
};

// The whole of a file, as bytes ("" if it cannot be read).
inline std::string ReadText(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The message of the `E` that `call` throws, or "(no error)".
template <typename E, typename Call>
std::string MessageOf(Call&& call) {
  try {
    call();
  } catch (const E& e) {
    return e.what();
  }
  return "(no error)";
}

// The one channel of the tiny poke and run files the io and hw tests write:
// "c1", Fresnel, ABCD [1 0.1; 0 1], the 8-pixel ROI at (4, 4), 10 um pixels.
inline ChannelRecord TinyChannel() {
  ChannelRecord c;
  c.name = "c1";
  c.regime = "fresnel";
  c.abcd = {1, 0.1, 0, 1};
  c.roi = {4, 4, 8};
  c.pitch = 1e-5;
  return c;
}

// A poke journal small enough to append hundreds of pokes a second: scene
// "tiny", TinyChannel() on a 16 x 16 detector of 10 um pixels, a push-pull
// plan of `num_pokes` zero commands (and patterns) of 2 actuators, 10 nm of
// surface per unit pattern. Tests set what they exercise on top.
inline PokeHeader TinyPokeHeader(int num_pokes) {
  PokeHeader h;
  h.scene_name = "tiny";
  h.channels = {TinyChannel()};
  h.detector_nx = h.detector_ny = 16;
  h.pixel_pitch = 1e-5;
  h.pattern = "pushpull";
  h.amplitude = 1e-8;
  h.num_actuators = 2;
  h.commands = Eigen::MatrixXd::Zero(num_pokes, 2);
  h.patterns = Eigen::MatrixXd::Zero(num_pokes, 2);
  return h;
}

// A smooth-edged random field (seeded): complex Gaussian noise inside a
// disk of `radius_fraction` of the half-extent, zero outside.
inline Field RandomDiskField(const Grid& grid, double wavelength, unsigned seed,
                             double radius_fraction = 0.5) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Field f(grid, wavelength);
  const RealArray<double> mask =
      CircularAperture(grid, radius_fraction * 0.5 * std::min(grid.ExtentX(), grid.ExtentY()));
  for (int i = 0; i < grid.ny; ++i)
    for (int j = 0; j < grid.nx; ++j) f.data(i, j) = mask(i, j) * std::complex<double>(g(rng), g(rng));
  return f;
}

// Seeded standard Gaussian noise, ny x nx.
inline RealArray<double> RandomReal(int ny, int nx, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  RealArray<double> a(ny, nx);
  for (Eigen::Index k = 0; k < a.size(); ++k) a.data()[k] = g(rng);
  return a;
}

// Uniformly lit disk of radius a (anti-aliased edge), amplitude 1.
inline Field UniformDisk(const Grid& grid, double wavelength, double radius) {
  Field f(grid, wavelength);
  f.data = CircularAperture(grid, radius).cast<std::complex<double>>();
  return f;
}

// max |a - b| / max |a|
template <typename T>
double RelativeMaxError(const ComplexArray<T>& a, const ComplexArray<T>& b) {
  return static_cast<double>((a - b).abs().maxCoeff() / a.abs().maxCoeff());
}

// Intensity-weighted centroid (m) along x and y.
inline std::pair<double, double> Centroid(const Field& f) {
  const RealArray<double> intensity = f.data.abs2();
  double sx = 0, sy = 0;
  for (int i = 0; i < f.grid.ny; ++i)
    for (int j = 0; j < f.grid.nx; ++j) {
      sx += intensity(i, j) * f.grid.X(j);
      sy += intensity(i, j) * f.grid.Y(i);
    }
  return {sx / intensity.sum(), sy / intensity.sum()};
}

}  // namespace nlcs::test
