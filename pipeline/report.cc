// The run report (pipeline/report.h).
#include "pipeline/report.h"

#include <filesystem>
#include <system_error>
#include <utility>

#include "core/error.h"
#include "io/html.h"
#include "io/result.h"
#include "pipeline/retrieve.h"
#include "scene/layout.h"
#include "scene/parse.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;

// A PNG nlcs wrote is a few MiB at most; this cap only stops a huge file
// swapped in under a picture's name from filling the page.
constexpr std::uintmax_t kMaxPictureBytes = 256u << 20;

const char* Caption(std::string_view name) {
  if (name == "measured.png") return "Measured planes, each on its own range (electrons)";
  if (name == "stretched.png") return "Planes stretched by S onto the common grid";
  if (name == "retrieved-wrapped.png") return "Retrieved pupil phase, wrapped (rad)";
  if (name == "retrieved.png") return "Retrieved pupil phase, unwrapped (rad)";
  if (name == "truth.png") return "True pupil phase, on the retrieved phase's range (rad)";
  if (name == "residual.png") return "Residual: retrieved minus truth, piston removed (rad)";
  return "Picture";
}

}  // namespace

std::string ReportResultPath(const std::string& input) {
  std::error_code ec;
  const fs::file_status status = fs::status(input, ec);
  if (!fs::exists(status)) {
    throw IoError(input + ": no such file or folder; give the output folder of `nlcs run` or a "
                          "result file");
  }
  if (fs::is_directory(status)) {
    const std::string path = (fs::path(input) / "result.h5").string();
    if (!fs::exists(path, ec)) {
      throw IoError(input + ": folder holds no result.h5; give the output folder of `nlcs run` "
                            "or a result file");
    }
    return path;
  }
  return input;
}

std::string MakeRunReport(const std::string& result_path, const std::string& picture_dir,
                          const Provenance& provenance) {
  RunReport report;
  report.result = ReadResult(result_path);
  report.result_path = result_path;
  report.report = provenance;
  // The stored scene is self-contained (no includes); its ROIs passed when it
  // ran, so they are only reported here, never a reason to refuse the page.
  const Scene scene = ParseSceneText(report.result.scene_toml, result_path + ": entry/scene", {},
                                     std::nullopt, RoiRule::kReport);
  report.layout = DeriveLayout(scene);
  const fs::path dir = picture_dir.empty() ? fs::path(result_path).parent_path() : fs::path(picture_dir);
  for (const char* name : kRetrievePictures) {
    const fs::path path = dir / name;
    std::error_code ec;
    if (!fs::exists(path, ec)) continue;
    report.pictures.push_back(
        {name, Caption(name), ReadRegularFile(path.string(), "picture", kMaxPictureBytes)});
  }
  return RunReportHtml(report);
}

void WriteRunReport(const OutputTarget& target, const std::string& result_path,
                    const std::string& picture_dir, const Provenance& provenance) {
  WriteFileAtomically(target, MakeRunReport(result_path, picture_dir, provenance));
}

}  // namespace nlcs
