// `nlcs info FILE.h5 [--json]`: checks an nlcs file, its schema and every number in
// it, and summarises it.
#include <boost/program_options.hpp>
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <iostream>

#include "control/telemetry.h"
#include "core/error.h"
#include "io/dataset.h"
#include "io/h5.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "io/json.h"
#include "io/result.h"
#include "io/verify.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

namespace {

using Json = nlohmann::json;

// The summary of one file: the human lines and the same as one JSON object.
struct Summary {
  std::string text;
  Json json = Json::object();
};

// printf into the summary's text.
__attribute__((format(printf, 2, 3))) void Line(Summary* s, const char* format, ...) {
  std::va_list args, again;
  va_start(args, format);
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, format, args);
  va_end(args);
  std::string out(static_cast<size_t>(std::max(0, n)) + 1, '\0');
  std::vsnprintf(out.data(), out.size(), format, again);
  va_end(again);
  out.resize(static_cast<size_t>(std::max(0, n)));
  s->text += out;
}

Json ProvenanceJson(const Provenance& p) {
  Json seeds = Json::object();
  for (const auto& [name, seed] : p.seeds) seeds[name] = seed;
  return {{"utc_time", p.utc_time}, {"nlcs_version", p.nlcs_version}, {"git_commit", p.git_commit},
          {"command_line", p.command_line}, {"seeds", seeds}};
}

void AddProvenance(Summary* s, const Provenance& p) {
  Line(s, "written %s by nlcs %s (git %s): %s\n", p.utc_time.c_str(), p.nlcs_version.c_str(),
       p.git_commit.c_str(), p.command_line.c_str());
  s->json["provenance"] = ProvenanceJson(p);
}

void AddChannels(Summary* s, const std::vector<ChannelRecord>& channels) {
  Json list = Json::array();
  for (const ChannelRecord& c : channels) {
    Line(s, "  %-8s z %8.3f mm  %-13s", c.name.c_str(), c.z * 1e3, c.regime.c_str());
    if (c.z_eff) Line(s, " z_eff %9.3f mm  S %7.4f", *c.z_eff * 1e3, *c.scale);
    Line(s, "  ROI %d,%d size %d  flux %.3f\n", c.roi.x, c.roi.y, c.roi.size, c.flux_fraction);
    Json j = {{"name", c.name}, {"z_m", c.z}, {"regime", c.regime},
              {"roi", {{"x", c.roi.x}, {"y", c.roi.y}, {"size", c.roi.size}}},
              {"flux_fraction", c.flux_fraction}};
    j["z_eff_m"] = c.z_eff ? Json(*c.z_eff) : Json(nullptr);
    j["scale"] = c.scale ? Json(*c.scale) : Json(nullptr);
    list.push_back(j);
  }
  s->json["channels"] = list;
}

Json DetectorJson(int nx, int ny, double pitch, double max_adu) {
  return {{"nx", nx}, {"ny", ny}, {"pixel_pitch_m", pitch}, {"max_adu", max_adu}};
}

void SummariseRun(const std::string& path, Summary* s) {
  const RunReader run(path);
  const RunHeader& h = run.header();
  Line(s, "%s: nlcs run dataset, scene %s, %d frame(s)%s\n", path.c_str(), h.scene_name.c_str(),
       run.num_frames(), h.noiseless ? " (noiseless)" : "");
  Line(s, "detector %dx%d at %.3g um, ADU 0..%.0f; pupil grid %s; truth %s\n", h.detector_nx,
       h.detector_ny, h.pixel_pitch * 1e6, h.max_adu, h.pupil_grid.Describe().c_str(),
       run.has_truth() ? "present" : "absent");
  s->json.update({{"kind", "run dataset"}, {"scene", h.scene_name}, {"frames", run.num_frames()},
                  {"noiseless", h.noiseless}, {"truth", run.has_truth()},
                  {"detector", DetectorJson(h.detector_nx, h.detector_ny, h.pixel_pitch, h.max_adu)},
                  {"pupil_grid", {{"nx", h.pupil_grid.nx}, {"ny", h.pupil_grid.ny},
                                  {"pitch_m", h.pupil_grid.dx}}}});
  AddChannels(s, h.channels);
  AddProvenance(s, h.provenance);
}

void SummarisePokes(const std::string& path, Summary* s) {
  const PokeReader reader(path);
  const PokeHeader& h = reader.header();
  Line(s,
       "%s: nlcs poke file, scene %s, %d of %d poke(s)%s, %s, %.4g nm, %d actuator(s), %d "
       "frame(s) each\n",
       path.c_str(), h.scene_name.c_str(), reader.num_completed(), reader.num_planned(),
       reader.complete() ? "" : " (unfinished: nlcs acquire --resume)", h.pattern.c_str(),
       h.amplitude * 1e9, h.num_actuators, h.frames_per_poke);
  const char* layout = h.full_frames ? "whole frames and channel ROIs" : "channel ROIs only";
  const char* counts = h.integer_counts ? "integer ADU sums" : "float ADU means";
  Line(s, "detector %dx%d at %.3g um, ADU 0..%.0f; source %s; schema version %d: %s, %s\n",
       h.detector_nx, h.detector_ny, h.pixel_pitch * 1e6, h.max_adu, h.source.c_str(),
       h.schema_version, layout, counts);
  const std::vector<PokeFault> faults = reader.Faults();
  int recovered = 0;
  for (const PokeFault& f : faults) recovered += f.recovered ? 1 : 0;
  if (!faults.empty()) Line(s, "faults: %zu, %d recovered\n", faults.size(), recovered);
  s->json.update({{"kind", "poke file"}, {"scene", h.scene_name},
                  {"pokes_completed", reader.num_completed()}, {"pokes_planned", reader.num_planned()},
                  {"complete", reader.complete()}, {"pattern", h.pattern}, {"amplitude_m", h.amplitude},
                  {"actuators", h.num_actuators}, {"frames_per_poke", h.frames_per_poke},
                  {"source", h.source}, {"full_frames", h.full_frames},
                  {"integer_counts", h.integer_counts},
                  {"faults", faults.size()}, {"faults_recovered", recovered},
                  {"detector", DetectorJson(h.detector_nx, h.detector_ny, h.pixel_pitch, h.max_adu)}});
  AddChannels(s, h.channels);
  AddProvenance(s, h.provenance);
}

void SummariseImat(const std::string& path, Summary* s) {
  const ImatRecord r = ReadImat(path);
  Line(s, "%s: nlcs interaction-matrix file, scene %s, %d actuator(s), %d poke(s) (%s) from %s\n",
       path.c_str(), r.scene_name.c_str(), r.num_actuators, r.num_pokes, r.pattern.c_str(),
       r.input_path.c_str());
  s->json.update({{"kind", "interaction-matrix file"}, {"scene", r.scene_name},
                  {"actuators", r.num_actuators}, {"pokes", r.num_pokes}, {"pattern", r.pattern},
                  {"amplitude_m", r.amplitude}, {"input", r.input_path}, {"seconds", r.seconds}});
  Json spaces = Json::object();
  for (const auto* m : {&r.phase, &r.intensity}) {
    if (!*m) continue;
    const InteractionMatrix& x = **m;
    Line(s, "  %-9s %ld x %ld (measurements x actuators), condition number %.4g, %s %.4g, %d of %ld mode(s) kept\n",
         x.space.c_str(), static_cast<long>(x.matrix.rows()), static_cast<long>(x.matrix.cols()),
         x.condition_number, x.regularization.c_str(), x.regularization_value, x.modes_kept,
         static_cast<long>(x.singular_values.size()));
    spaces[x.space] = {{"measurements", x.matrix.rows()}, {"actuators", x.matrix.cols()},
                       {"measurement_units", x.measurement_units},
                       {"condition_number", x.condition_number},
                       {"regularization", x.regularization},
                       {"regularization_value", x.regularization_value}, {"modes_kept", x.modes_kept},
                       {"modes", x.singular_values.size()}, {"fit_residual_rms", x.fit_residual_rms}};
  }
  s->json["spaces"] = spaces;
  AddProvenance(s, r.provenance);
}

void SummariseResult(const std::string& path, Summary* s) {
  const ResultRecord r = ReadResult(path, false);
  Line(s, "%s: nlcs retrieval result, scene %s, frame %d of %s\n", path.c_str(), r.scene_name.c_str(),
       r.frame, r.input_path.c_str());
  Line(s, "solver %s (%s): %d iteration(s), %.3g s, cost %.4g -> %.4g (%s); unwrapped by %s\n",
       r.algorithm.c_str(), r.precision.c_str(), r.iterations, r.seconds, r.initial_cost,
       r.final_cost, r.termination.c_str(), r.unwrapper.c_str());
  if (r.residual) {
    Line(s, "residual against truth: %.4f waves RMS (%.4f without tip/tilt)\n", r.residual_rms_waves,
         r.residual_rms_waves_no_tilt);
  } else {
    Line(s, "residual against truth: none (the input held no truth)\n");
  }
  Line(s, "Zernike: %zu term(s) (Noll, waves RMS)", r.zernike_waves.size());
  for (size_t j = 1; j < std::min<size_t>(r.zernike_waves.size(), 11); ++j) {
    Line(s, " Z%zu %.4f", j + 1, r.zernike_waves[j]);
  }
  Line(s, "\n");
  Json planes = Json::array();
  for (size_t c = 0; c < r.plane_names.size(); ++c) {
    Line(s, "  %-8s unusable pixels %lld, ROI-border light %.3g\n", r.plane_names[c].c_str(),
         static_cast<long long>(r.unusable_pixels[c]), r.edge_light[c]);
    planes.push_back({{"name", r.plane_names[c]}, {"unusable_pixels", r.unusable_pixels[c]},
                      {"edge_light", r.edge_light[c]}});
  }
  for (const std::string& w : r.warnings) Line(s, "recorded warning: %s\n", w.c_str());
  s->json.update({{"kind", "retrieval result"}, {"scene", r.scene_name}, {"frame", r.frame},
                  {"input", r.input_path}, {"wavelength_m", r.wavelength},
                  {"solver", {{"algorithm", r.algorithm}, {"precision", r.precision},
                              {"termination", r.termination}, {"iterations", r.iterations},
                              {"initial_cost", r.initial_cost}, {"final_cost", r.final_cost},
                              {"seconds", r.seconds}}},
                  {"unwrap", r.unwrap}, {"unwrapper", r.unwrapper},
                  {"zernike_waves", r.zernike_waves}, {"planes", planes},
                  {"recorded_warnings", r.warnings}});
  s->json["residual_rms_waves"] = r.residual ? Json(r.residual_rms_waves) : Json(nullptr);
  s->json["residual_rms_waves_no_tilt"] = r.residual ? Json(r.residual_rms_waves_no_tilt) : Json(nullptr);
  AddProvenance(s, r.provenance);
}

double Last(const std::vector<double>& v) { return v.empty() ? 0.0 : v.back(); }
// The mean of the second half of `v` (the settled loop).
double SettledMean(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  double sum = 0.0;
  const size_t from = v.size() / 2;
  for (size_t k = from; k < v.size(); ++k) sum += v[k];
  return sum / static_cast<double>(v.size() - from);
}

void SummariseLoop(const std::string& path, Summary* s) {
  const LoopSummary l = ReadLoopSummary(path);
  Line(s, "%s: nlcs loop telemetry, scene %s, %d of %d frame(s) at %.4g Hz, %s loop, sensor %s\n",
       path.c_str(), l.scene_name.c_str(), l.frames_run, l.frames_requested, l.frame_rate,
       l.open_loop ? "open" : "closed", l.sensor.c_str());
  Line(s, "gain %.3g, leak %.3g, delay %d frame(s), %d actuator(s); %s\n", l.gain, l.leak,
       l.delay_frames, l.num_actuators,
       l.diverged ? Concat("diverged at frame ", l.diverged_at, ": ", l.divergence_reason).c_str()
                  : "did not diverge");
  const double residual = SettledMean(l.residual_rms_nm), open = SettledMean(l.open_loop_rms_nm),
               strehl = SettledMean(l.strehl);
  Line(s, "second half: residual %.4g nm RMS (open loop %.4g nm), Strehl %.3g; last frame %.4g nm\n",
       residual, open, strehl, Last(l.residual_rms_nm));
  s->json.update({{"kind", "loop telemetry"}, {"scene", l.scene_name}, {"frames_run", l.frames_run},
                  {"frames_requested", l.frames_requested}, {"frame_rate_hz", l.frame_rate},
                  {"open_loop", l.open_loop}, {"sensor", l.sensor}, {"gain", l.gain}, {"leak", l.leak},
                  {"delay_frames", l.delay_frames}, {"actuators", l.num_actuators},
                  {"diverged", l.diverged}, {"seconds", l.seconds},
                  {"residual_rms_nm_second_half", residual},
                  {"open_loop_rms_nm_second_half", open}, {"strehl_second_half", strehl},
                  {"residual_rms_nm_last", Last(l.residual_rms_nm)}});
  s->json["diverged_at"] = l.diverged ? Json(l.diverged_at) : Json(nullptr);
  s->json["divergence_reason"] = l.divergence_reason;
  AddProvenance(s, l.provenance);
}

}  // namespace

int RunInfo(const std::vector<std::string>& args) {
  std::string path;
  po::options_description options(
      "usage: nlcs info FILE.h5 [--json]\n\n"
      "Checks an nlcs file (a run dataset, poke file, interaction matrices, retrieval\n"
      "result or loop telemetry): its schema name and version, every required dataset\n"
      "and attribute, and then every number: each dataset is read (HDF5 verifies its\n"
      "checksums), values must be finite and ADU within the detector's range. Prints a\n"
      "summary and the problems found, each with its HDF5 path; exits 1 if there are any.\n"
      "A missing file, a file that is not HDF5, another program's HDF5 file (no\n"
      "nlcs_schema attribute) and an nlcs schema or version this nlcs does not read are\n"
      "each refused in one line (exit 1).\n\n"
      "options");
  options.add_options()("help,h", "show this help")(
      "json", "print the summary as one JSON object on stdout (problems included)");
  po::variables_map vm;
  if (!ParseArguments(args, options, "file", &path, &vm)) return kExitOk;
  if (path.empty()) throw po::error("missing the file: nlcs info FILE.h5");
  const bool json = vm.count("json") > 0;
  const DataCheck check = CheckFileData(path);
  Summary s;
  if (check.problems.empty()) {
    if (check.schema == kRunSchema) {
      SummariseRun(path, &s);
    } else if (check.schema == kPokeSchema) {
      SummarisePokes(path, &s);
    } else if (check.schema == kImatSchema) {
      SummariseImat(path, &s);
    } else if (check.schema == kResultSchema) {
      SummariseResult(path, &s);
    } else {
      NLCS_CHECK(check.schema == kLoopSchema, "CheckFileData passed schema ", check.schema);
      SummariseLoop(path, &s);
    }
  } else {
    Line(&s, "%s: %s file\n", path.c_str(), check.schema.c_str());
  }
  Line(&s, "data: %d dataset(s), %d with checksums, %llu value(s) read", check.datasets,
       check.checksummed, static_cast<unsigned long long>(check.values));
  if (check.problems.empty()) {
    Line(&s, ": all finite%s\n",
         check.max_adu > 0 ? Concat(", ADU within [0, ", check.max_adu, "]").c_str() : "");
  } else {
    Line(&s, "\n");
    for (const std::string& problem : check.problems) Line(&s, "problem: %s\n", problem.c_str());
  }
  s.json.update({{"file", path}, {"schema", check.schema}, {"schema_version", check.schema_version},
                 {"data", {{"datasets", check.datasets}, {"checksummed", check.checksummed},
                           {"values", check.values}, {"max_adu", check.max_adu}}},
                 {"problems", check.problems}, {"damaged", !check.problems.empty()}});
  if (json) {
    std::fputs(DumpJson(s.json).c_str(), stdout);
  } else {
    std::fputs(s.text.c_str(), stdout);
  }
  if (check.problems.empty()) return kExitOk;
  std::fflush(stdout);
  throw IoError(Concat(path, ": damaged: ",
                       check.problems.size() < DataCheck::kMaxProblems
                           ? Concat(check.problems.size(), " problem(s)")
                           : std::string("many problems"),
                       " (listed above), the first: ", check.problems.front()));
}

}  // namespace nlcs::cli
