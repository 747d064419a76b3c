// The run report (`nlcs report`, written by `nlcs run`): one self-contained
// HTML page per retrieval. Pictures are embedded as data: URIs and the
// Zernike chart is inline SVG, so the page needs no network, no script and
// no other file. Every text that comes from a scene, a file or a warning is
// HTML-escaped (EscapeHtml).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "io/dataset.h"
#include "io/result.h"
#include "scene/layout.h"

namespace nlcs {

// One PNG shown on the page.
struct HtmlPicture {
  std::string name;     // file name, shown as the caption ("retrieved.png")
  std::string caption;  // what it shows
  std::string png;      // the file's bytes
};

// What the page shows: the retrieval (its scene as stored, solver summary,
// Zernike terms, residual, warnings, provenance), the channel table of the
// scene's layout, the pictures (a picture named "residual.png" goes to the
// residual section, the others to the pictures section), and how the page
// itself was made (`report`: nlcs version, command line, time).
struct RunReport {
  ResultRecord result;
  SensorLayout layout;
  std::vector<HtmlPicture> pictures;
  std::string result_path;  // the result file the page was made from
  Provenance report;
};

// The page as UTF-8 text. Non-finite numbers print as "n/a"; a Zernike term
// that is not finite gets no bar.
std::string RunReportHtml(const RunReport& report);

// `text` with & < > " ' replaced by entities, and control characters other
// than tab and newline (not allowed in HTML text) by U+FFFD.
std::string EscapeHtml(std::string_view text);

// RFC 4648 base64 of `bytes` (for data: URIs).
std::string Base64(std::string_view bytes);

}  // namespace nlcs
