// The run report: a result file and the pictures beside it -> one
// self-contained HTML page (io/html.h). Used by `nlcs report` and `nlcs run`.
#pragma once

#include <string>

#include "core/files.h"
#include "io/dataset.h"

namespace nlcs {

// The result file that `input` names: `input` itself when it is a file, or
// DIR/result.h5 when it is a folder (what `nlcs run -o DIR` writes). Throws
// IoError naming the path for a missing input, or a folder without result.h5.
std::string ReportResultPath(const std::string& input);

// The page for the result file `result_path`: its scene (the stored, fully
// resolved TOML) and the channel table derived from it, its solver summary,
// Zernike terms, residual, warnings and provenance, and every retrieval
// picture (pipeline/retrieve.h, kRetrievePictures) found in `picture_dir`
// (empty: the result's folder). Throws IoError / SceneError for a result that
// does not read back or a picture that is not a regular file.
std::string MakeRunReport(const std::string& result_path, const std::string& picture_dir,
                          const Provenance& provenance);

// MakeRunReport written to `target` through an AtomicFile (complete or not at all).
void WriteRunReport(const OutputTarget& target, const std::string& result_path,
                    const std::string& picture_dir, const Provenance& provenance);

}  // namespace nlcs
