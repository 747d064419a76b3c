// `nlcs channels`: the ABCD engine's view of thin lens + gap channels.
#include <boost/program_options.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "optics/abcd.h"
#include "core/error.h"
#include "optics/grid.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

int RunChannels(const std::vector<std::string>& args) {
  double focal_length_mm = 300.0;
  std::vector<double> z_mm;
  double wavelength_nm = 633.0;
  double beam_diameter_mm = 2.0;

  po::options_description options(
      "usage: nlcs channels [options]\n\n"
      "Prints, for a thin lens at the pupil followed by air gaps z, each channel's ray\n"
      "matrix [A B; C D], z_eff = B/A, S = 1/A, regime, effective Fresnel number\n"
      "N_F = a^2/(lambda |z_eff|) and the pupil sampling limit lambda |z_eff| / (2a).\n"
      "Defaults are the paper's simulation (Crepp et al.).\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("quiet,q", "show no progress (this command has none; accepted like every command's)")
      ("focal-length-mm", po::value(&focal_length_mm)->default_value(300.0),
       "lens focal length f (mm); negative for a diverging lens")
      ("z-mm", po::value(&z_mm)->multitoken(),
       "lens-to-detector distances z (mm), e.g. --z-mm 100 140 180 220 (the default)")
      ("wavelength-nm", po::value(&wavelength_nm)->default_value(633.0), "wavelength (nm)")
      ("beam-diameter-mm", po::value(&beam_diameter_mm)->default_value(2.0),
       "collimated beam (pupil) diameter d = 2a (mm)");
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(options).run(), vm);
  if (vm.count("help")) {
    std::cout << options << "\n";
    return kExitOk;
  }
  po::notify(vm);
  if (z_mm.empty()) z_mm = {100.0, 140.0, 180.0, 220.0};

  const double f = focal_length_mm * 1e-3;
  const double wavelength = wavelength_nm * 1e-9;
  const double radius = 0.5 * beam_diameter_mm * 1e-3;
  CheckFlags([&] {
    RequirePositive(wavelength, "--wavelength-nm (as m)");
    RequirePositive(radius, "--beam-diameter-mm / 2 (as m)");
  });

  std::printf("thin lens f = %.6g mm, lambda = %.6g nm, beam d = %.6g mm\n", focal_length_mm,
              wavelength_nm, beam_diameter_mm);
  std::printf("%-4s %9s %9s %9s %10s %6s %11s %9s %-13s %9s %10s %9s\n", "ch", "z[mm]", "A",
              "B[mm]", "C[1/m]", "D", "z_eff[mm]", "S", "regime", "N_F", "dx_max[um]",
              "beam[mm]");
  for (size_t i = 0; i < z_mm.size(); ++i) {
    const double z = z_mm[i] * 1e-3;
    if (!(z > 0.0)) {
      throw UsageError(Concat("--z-mm value ", z_mm[i], ": must be > 0"));
    }
    ChannelOptics ch;
    CheckFlags([&] {
      OpticalSystem system;
      system.ThenThinLens(f).ThenFreeSpace(z);
      ch = AnalyseChannel(system.Matrix(), system.PhysicalLength(), wavelength, radius);
    });
    const Abcd& m = ch.matrix;
    char z_eff[32] = "-", scale[32] = "-", limit[32] = "-";
    if (ch.z_eff) std::snprintf(z_eff, sizeof z_eff, "%.6g", *ch.z_eff * 1e3);
    if (ch.scale) std::snprintf(scale, sizeof scale, "%.6g", *ch.scale);
    if (ch.sampling_limit) std::snprintf(limit, sizeof limit, "%.4g", *ch.sampling_limit * 1e6);
    std::printf("%-4zu %9.6g %9.6g %9.6g %10.6g %6.4g %11s %9s %-13s %9.4g %10s %9.4g\n", i + 1,
                z_mm[i], m.a, m.b * 1e3, m.c, m.d, z_eff, scale, RegimeName(ch.regime),
                ch.fresnel_number, limit, ch.beam_diameter * 1e3);
    if (ch.regime == Regime::kAtFocus) {
      std::printf("     at focus: Fraunhofer relation with effective distance B = %.6g mm\n",
                  ch.fraunhofer_distance * 1e3);
    }
  }
  return kExitOk;
}

}  // namespace nlcs::cli
