// `nlcs info FILE.h5`: checks an nlcs file, its schema and every number in
// it, and summarises it.
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "core/error.h"
#include "io/dataset.h"
#include "io/h5.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "io/verify.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

namespace {

void PrintProvenance(const Provenance& p) {
  std::printf("written %s by nlcs %s (git %s): %s\n", p.utc_time.c_str(), p.nlcs_version.c_str(),
              p.git_commit.c_str(), p.command_line.c_str());
}

void PrintChannels(const std::vector<ChannelRecord>& channels) {
  for (const ChannelRecord& c : channels) {
    std::printf("  %-8s z %8.3f mm  %-13s", c.name.c_str(), c.z * 1e3, c.regime.c_str());
    if (c.z_eff) std::printf(" z_eff %9.3f mm  S %7.4f", *c.z_eff * 1e3, *c.scale);
    std::printf("  ROI %d,%d size %d  flux %.3f\n", c.roi.x, c.roi.y, c.roi.size, c.flux_fraction);
  }
}

void SummariseRun(const std::string& path) {
  const RunReader run(path);
  const RunHeader& h = run.header();
  std::printf("%s: nlcs run dataset, scene %s, %d frame(s)%s\n", path.c_str(), h.scene_name.c_str(),
              run.num_frames(), h.noiseless ? " (noiseless)" : "");
  std::printf("detector %dx%d at %.3g um, ADU 0..%.0f; pupil grid %s; truth %s\n", h.detector_nx,
              h.detector_ny, h.pixel_pitch * 1e6, h.max_adu, h.pupil_grid.Describe().c_str(),
              run.has_truth() ? "present" : "absent");
  PrintChannels(h.channels);
  PrintProvenance(h.provenance);
}

void SummarisePokes(const std::string& path) {
  const PokeReader reader(path);
  const PokeHeader& h = reader.header();
  std::printf(
      "%s: nlcs poke file, scene %s, %d of %d poke(s)%s, %s, %.4g nm, %d actuator(s), %d "
      "frame(s) each\n",
      path.c_str(), h.scene_name.c_str(), reader.num_completed(), reader.num_planned(),
      reader.complete() ? "" : " (unfinished: nlcs acquire --resume)", h.pattern.c_str(),
      h.amplitude * 1e9, h.num_actuators, h.frames_per_poke);
  std::printf("detector %dx%d at %.3g um, ADU 0..%.0f; source %s\n", h.detector_nx, h.detector_ny,
              h.pixel_pitch * 1e6, h.max_adu, h.source.c_str());
  PrintChannels(h.channels);
  PrintProvenance(h.provenance);
}

void SummariseImat(const std::string& path) {
  const ImatRecord r = ReadImat(path);
  std::printf(
      "%s: nlcs interaction-matrix file, scene %s, %d actuator(s), %d poke(s) (%s) from %s\n",
      path.c_str(), r.scene_name.c_str(), r.num_actuators, r.num_pokes, r.pattern.c_str(),
      r.input_path.c_str());
  for (const auto* m : {&r.phase, &r.intensity}) {
    if (!*m) continue;
    std::printf("  %-9s %ld measurements, condition number %.4g, %s %.4g, %d mode(s) kept\n",
                (*m)->space.c_str(), static_cast<long>((*m)->matrix.rows()), (*m)->condition_number,
                (*m)->regularization.c_str(), (*m)->regularization_value, (*m)->modes_kept);
  }
  PrintProvenance(r.provenance);
}

// Result and telemetry files have no C++ reader: the root and the provenance.
void SummariseOther(const std::string& path, const std::string& schema) {
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group entry = f.OpenGroup("entry");
  std::printf("%s: nlcs %s file", path.c_str(),
              schema == "nlcs.result" ? "retrieval result" : "loop telemetry");
  if (entry.HasAttribute("title"))
    std::printf(", scene %s", entry.StringAttribute("title").c_str());
  if (entry.HasAttribute("frames_run")) {
    std::printf(", %lld frame(s)", static_cast<long long>(entry.IntAttribute("frames_run")));
  }
  std::printf("\n");
  PrintProvenance(ReadProvenance(entry));
}

}  // namespace

int RunInfo(const std::vector<std::string>& args) {
  std::string path;
  po::options_description options(
      "usage: nlcs info FILE.h5\n\n"
      "Checks an nlcs file (a run dataset, poke file, interaction matrices, retrieval\n"
      "result or loop telemetry): its schema name and version, every required dataset\n"
      "and attribute, and then every number: each dataset is read (HDF5 verifies its\n"
      "checksums), values must be finite and ADU within the detector's range. Prints a\n"
      "summary and the problems found, each with its HDF5 path; exits 1 if there are any.\n\n"
      "options");
  options.add_options()("help,h", "show this help");
  po::variables_map vm;
  if (!ParseArguments(args, options, "file", &path, &vm)) return kExitOk;
  if (path.empty()) throw po::error("missing the file: nlcs info FILE.h5");
  const DataCheck check = CheckFileData(path);
  if (check.problems.empty()) {
    if (check.schema == kRunSchema) {
      SummariseRun(path);
    } else if (check.schema == kPokeSchema) {
      SummarisePokes(path);
    } else if (check.schema == kImatSchema) {
      SummariseImat(path);
    } else {
      SummariseOther(path, check.schema);
    }
  } else {
    std::printf("%s: %s file\n", path.c_str(), check.schema.c_str());
  }
  std::printf("data: %d dataset(s), %d with checksums, %llu value(s) read", check.datasets,
              check.checksummed, static_cast<unsigned long long>(check.values));
  if (check.problems.empty()) {
    std::printf(": all finite%s\n",
                check.max_adu > 0 ? Concat(", ADU within [0, ", check.max_adu, "]").c_str() : "");
    return kExitOk;
  }
  std::printf("\n");
  for (const std::string& problem : check.problems) std::printf("problem: %s\n", problem.c_str());
  std::fflush(stdout);
  throw IoError(Concat(path, ": damaged: ",
                       check.problems.size() < DataCheck::kMaxProblems
                           ? Concat(check.problems.size(), " problem(s)")
                           : std::string("many problems"),
                       " (listed above), the first: ", check.problems.front()));
}

}  // namespace nlcs::cli
