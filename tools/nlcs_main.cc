// nlcs: command-line front end. Only main() catches errors: it prints one
// line ("nlcs <command>: error: ...") and exits 2 for a bad command line
// (UsageError, a Boost.Program_options error), 1 for anything else: bad
// input (InputError), a bug (InternalError), a machine out of memory.
#include <boost/program_options/errors.hpp>
#include <cstring>
#include <exception>
#include <new>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/resources.h"
#include "optics/fft.h"
#include "tools/command.h"
#include "tools/version.h"

namespace {

struct Subcommand {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>&);
};

constexpr Subcommand kSubcommands[] = {
    {"run", "simulate, retrieve and report in one go (the main job)", nlcs::cli::RunRun},
    {"channels", "ABCD analysis of lens + gap channels: z, A, B, C, D, z_eff, S, regime, N_F, "
                 "sampling limit",
     nlcs::cli::RunChannels},
    {"design", "a scene's channels, detector layout, footprint and warnings; --json, --svg, "
               "--optimize",
     nlcs::cli::RunDesign},
    {"simulate", "the full system (turbulence, DM, four channels, detector) into an HDF5 dataset",
     nlcs::cli::RunSimulate},
    {"info", "check an nlcs dataset against its schema and summarise it", nlcs::cli::RunInfo},
    {"retrieve", "pupil wavefront from a dataset: stretch by S, multi-plane retrieval, unwrap, "
                 "Zernike", nlcs::cli::RunRetrieve},
    {"bound", "the Cramer-Rao bound on the retrieved wavefront's Zernike modes at the scene's photon "
              "budget: per mode and the residual RMS, waves", nlcs::cli::RunBound},
    {"report", "one self-contained HTML page for a run folder or result file: scene, channels, "
               "pictures, Zernike chart, residual, solver summary, warnings, provenance",
     nlcs::cli::RunReport},
    {"acquire", "calibration pokes (flat, push-pull, Hadamard, Zernike) through the camera and "
                "DM into a crash-safe poke file; --resume, --replay", nlcs::cli::RunAcquire},
    {"imat", "interaction and control matrices (phase and intensity space, SVD, truncation or "
             "Tikhonov) from DM pokes", nlcs::cli::RunImat},
    {"calibrate", "fit plane distances, focal length, nuisances and DM registration to DM pokes; "
                  "write the calibrated scene", nlcs::cli::RunCalibrate},
    {"loop", "the closed AO loop (turbulence, DM, sensor, warm-started retrieval, integrator) "
             "with per-frame telemetry to HDF5", nlcs::cli::RunLoop},
    {"sweep", "a study over many points (axes over scene keys x seeds), resumable: in turn, --jobs N "
              "processes or mpirun ranks; summary table (HDF5 + CSV), --plot", nlcs::cli::RunSweep},
};

void PrintUsage(std::ostream& out) {
  out << "nlcs " << nlcs::kVersion << " - nonlinear curvature wavefront sensing in convergent "
         "beams\n\n"
         "usage: nlcs <command> [options]\n"
         "       nlcs <command> --help     options of one command\n"
         "       nlcs --version\n\n"
         "commands:\n";
  for (const Subcommand& s : kSubcommands) out << "  " << s.name << "  " << s.summary << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  namespace cli = nlcs::cli;
  if (argc < 2) {
    PrintUsage(std::cerr);
    return cli::kExitUsage;
  }
  const std::string command = argv[1];
  if (command == "--help" || command == "-h" || command == "help") {
    PrintUsage(std::cout);
    return cli::kExitOk;
  }
  if (command == "--version") {
    std::cout << "nlcs " << nlcs::kVersion << " (git " << nlcs::kGitCommit << ")\n";
    return cli::kExitOk;
  }
  nlcs::KeepLargeArraysOnHugePages();
  const std::vector<std::string> args(argv + 2, argv + argc);
  for (const Subcommand& s : kSubcommands) {
    if (command != s.name) continue;
    try {
      // Timed FFT plans come from the machine's wisdom store, so that every
      // command's numbers repeat from run to run (optics/fft.h).
      nlcs::SetFftWisdomStore(nlcs::DefaultFftWisdomStore());
      return s.run(args);
    } catch (const boost::program_options::error& e) {
      std::cerr << "nlcs " << command << ": error: " << nlcs::OneLine(e.what()) << " (see 'nlcs "
                << command << " --help')\n";
      return cli::kExitUsage;
    } catch (const nlcs::UsageError& e) {
      std::cerr << "nlcs " << command << ": error: " << nlcs::OneLine(e.what()) << " (see 'nlcs "
                << command << " --help')\n";
      return cli::kExitUsage;
    } catch (const nlcs::InternalError& e) {
      std::cerr << "nlcs " << command << ": " << nlcs::OneLine(e.what()) << "\n";
      return cli::kExitFailure;
    } catch (const nlcs::Error& e) {
      std::cerr << "nlcs " << command << ": error: " << nlcs::OneLine(e.what()) << "\n";
      return cli::kExitFailure;
    } catch (const std::bad_alloc&) {
      std::cerr << "nlcs " << command << ": error: out of memory; the request is too large for "
                   "this machine (a smaller grid, detector or frame count)\n";
      return cli::kExitFailure;
    } catch (const std::exception& e) {
      std::cerr << "nlcs " << command << ": unexpected error: " << nlcs::OneLine(e.what())
                << " (please report this as a bug)\n";
      return cli::kExitFailure;
    }
  }
  std::cerr << "nlcs: error: unknown command '" << command << "' (see 'nlcs --help')\n";
  return cli::kExitUsage;
}
