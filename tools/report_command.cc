// `nlcs report DIR|RESULT.h5 -o REPORT.html`: one self-contained HTML page per run.
#include <boost/program_options.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "core/files.h"
#include "pipeline/report.h"
#include "tools/arguments.h"
#include "tools/command.h"

namespace nlcs::cli {
namespace po = boost::program_options;

Provenance MakeProvenance(const std::string& command, const std::vector<std::string>& args);

int RunReport(const std::vector<std::string>& args) {
  std::string input, output_path, picture_dir;
  po::options_description options(
      "usage: nlcs report DIR -o REPORT.html [options]\n"
      "       nlcs report RESULT.h5 -o REPORT.html [--png DIR] [options]\n\n"
      "Writes one self-contained HTML page (pictures embedded, no network, no script)\n"
      "for a retrieval: the solver's summary, the residual against the truth, the\n"
      "warnings, the channel table (z, z_eff, S, regime, N_F, ROI), the pictures,\n"
      "the Zernike terms as a bar chart, the fully resolved scene and provenance.\n"
      "DIR is the output folder of `nlcs run` (its result.h5 and pictures); a\n"
      "result file's pictures are looked for beside it, or in --png DIR. `nlcs run`\n"
      "writes DIR/report.html itself unless given --no-report. An existing\n"
      "REPORT.html is replaced only with --force, never an input.\n\noptions");
  options.add_options()
      ("help,h", "show this help")
      ("output,o", po::value(&output_path), "the page to write (HTML, required)")
      ("png", po::value(&picture_dir), "the pictures' folder (default: the result's folder)")
      ("force", "replace an existing page");
  po::variables_map vm;
  if (!ParseArguments(args, options, "input", &input, &vm)) return kExitOk;
  if (input.empty()) throw po::error("missing the run folder or result file: nlcs report DIR -o REPORT.html");
  if (output_path.empty()) throw po::error("missing -o REPORT.html");
  const std::string result_path = ReportResultPath(input);
  const OutputTarget target{output_path, vm.count("force") > 0, {result_path}, "report"};
  CheckOutput(target);
  WriteRunReport(target, result_path, picture_dir, MakeProvenance("report", args));
  std::printf("wrote %s\n", output_path.c_str());
  return kExitOk;
}

}  // namespace nlcs::cli
