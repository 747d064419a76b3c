// Progress of a long job as the library reports it. Library code only
// reports; the CLI draws it (tools/progress.h: a live bar on a terminal, a
// plain line every few seconds elsewhere, nothing with --quiet) and the
// Python module hands it to a callback.
#pragma once

#include <cstdio>
#include <functional>
#include <string>

namespace nlcs {

struct Progress {
  // What is being counted, short: "pokes", "frames", "calibrate: planes".
  std::string stage;
  long done = 0;   // units of the stage finished
  long total = 0;  // units in the stage; 0 = not known in advance
  // One short phrase the display shows after the count ("best chi2/dof 1.04").
  std::string detail;
};

// Called from the thread doing the work, at least once per unit of a slow
// loop; a fast one (the retrieval's evaluations, ~1 ms each) may call it per
// unit too, as the display throttles what it draws (tools/progress.h). It
// throws only to stop the work (the Python module's sink, on Ctrl-C or the
// callback's own exception): library code lets that propagate, and code
// reporting from inside a C library's callback catches it, stops the C
// library and rethrows it once out (calib/fit.cc: nlopt_force_stop).
using ProgressSink = std::function<void(const Progress&)>;

// A number for Progress::detail, to 3 significant digits ("0.0123", "8.59e+06").
inline std::string ProgressNumber(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", value);
  return text;
}

}  // namespace nlcs
