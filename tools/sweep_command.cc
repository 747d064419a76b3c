// `nlcs sweep STUDY.toml -o DIR`: many points of one scene (sweep/), in this
// process, in worker processes (--jobs N) or over MPI ranks (mpirun).
#include <boost/program_options.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "sweep/execute.h"
#include "sweep/plot.h"
#include "sweep/study.h"
#include "tools/arguments.h"
#include "tools/command.h"
#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

int RunSweep(const std::vector<std::string>& args) {
  std::string study_path, out_dir;
  std::vector<std::string> overrides;
  PlotRequest plot;
  SweepOptions sweep;
  po::options_description options(
      "usage: nlcs sweep STUDY.toml -o DIR [options]\n"
      "       mpirun -np N nlcs sweep STUDY.toml -o DIR [options]\n"
      "       nlcs sweep --plot -o DIR [--metric M] [--x KEY] [--lines KEY]\n\n"
      "Runs every point of a study (docs/sweep.md: a base scene, axes over scene keys,\n"
      "seeds) into DIR/points/NNNN/ and keeps the table DIR/summary.h5 and\n"
      "DIR/summary.csv up to date as points finish. Rerunning the same command\n"
      "resumes: finished points are kept, interrupted ones are redone; a changed\n"
      "study is refused unless --force (which starts over). A point that fails\n"
      "records its error and the sweep goes on. Under mpirun, rank 0 hands out the\n"
      "points and writes the summary; DIR must be on a file system every rank sees.\n"
      "--plot draws a metric against an axis (mean and standard deviation over\n"
      "the seeds) into DIR/<metric>-vs-<axis>.svg; without a study, of a finished\n"
      "folder.\n\noptions");
  options.add_options()("help,h", "show this help")("output,o", po::value(&out_dir),
                                                    "the sweep folder (required)")(
      "jobs,j", po::value(&sweep.jobs)->default_value(1),
      "points at a time on this machine, each in a worker process (1: in this process)")(
      "threads-per-point", po::value(&sweep.threads_per_point)->default_value(0),
      "OpenMP threads of each point (0: the cores shared among the points running at once)")(
      "set", po::value(&overrides)->composing(),
      "override a scene key for every point (repeatable)")(
      "force", "start over in a folder that holds another study's points (they are removed)")(
      "plot", "draw the plot after the run (or, without a study, of DIR)")(
      "metric", po::value(&plot.metric),
      "--plot: the metric (default: the command's first, "
      "run: residual_rms_waves)")("x", po::value(&plot.x_key),
                                  "--plot: the axis along x (default: the first)")(
      "lines", po::value(&plot.line_key),
      "--plot: one line per value of this axis (default: the "
      "second, if any)");
  po::variables_map vm;
  if (!ParseArguments(args, options, "study", &study_path, &vm)) return kExitOk;
  if (out_dir.empty()) throw po::error("missing -o DIR, the sweep folder");
  const bool want_plot = vm.count("plot") > 0;
  if (study_path.empty() && !want_plot) {
    throw po::error("missing the study file: nlcs sweep STUDY.toml -o DIR");
  }
  if (sweep.jobs < 1) throw po::error("--jobs must be >= 1");
  if (sweep.threads_per_point < 0) throw po::error("--threads-per-point must be >= 0");
  if (!want_plot && (vm.count("metric") || vm.count("x") || vm.count("lines"))) {
    throw po::error("--metric, --x and --lines go with --plot");
  }
  plot.out_dir = out_dir;
  bool coordinator = true;
  if (!study_path.empty()) {
    const Study study = LoadStudy(study_path, overrides);
    sweep.out_dir = out_dir;
    sweep.force = vm.count("force") > 0;
    sweep.provenance = MakeProvenance("sweep", args);
    ProgressDisplay progress;
    sweep.progress = progress.Sink();
    const SweepOutcome o = nlcs::RunSweep(study, sweep);
    progress.Finish();
    coordinator = o.coordinator;
    if (coordinator) {
      std::printf("%d points (%d kept from an earlier run, %d run now%s): %d ok, %d failed\n",
                  o.points, o.kept, o.ran,
                  o.ranks > 1 ? (", over " + std::to_string(o.ranks) + " MPI ranks").c_str() : "",
                  o.ok, o.failed);
      std::printf("summary in %s/summary.h5 and %s/summary.csv\n", out_dir.c_str(),
                  out_dir.c_str());
      if (o.failed > 0) {
        std::fprintf(
            stderr, "warning: %d point(s) failed; their errors are in the summary's error column\n",
            o.failed);
      }
    }
  }
  if (want_plot && coordinator) std::printf("wrote %s\n", PlotSweep(plot).c_str());
  return kExitOk;
}

}  // namespace nlcs::cli
