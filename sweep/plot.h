// A finished (or partly finished) study's metric against one axis, with
// error bars over its seeds and one line per value of a second axis, as an
// SVG drawing: read from DIR/summary.csv and DIR/study.json, so it works on
// any sweep folder.
#pragma once

#include <string>

namespace nlcs {

struct PlotRequest {
  std::string out_dir;
  std::string metric;    // a metric column; empty: the command's first (run: residual_rms_waves)
  std::string x_key;     // an axis key; empty: the first axis
  std::string line_key;  // an axis key; empty: the second axis, if any
  bool force = true;     // replace an earlier plot of the same name
};

// Writes DIR/<metric>-vs-<x>.svg and returns its path. Each marker is the
// mean over the seeds of the points with status ok at that (x, line) value;
// its bar spans one sample standard deviation either side (none for one
// seed). The x axis is logarithmic when the study's axis is a log range.
// Axes other than x and the line axis must hold one value. Throws
// InvalidArgument for an unknown metric or axis, IoError for a folder that
// is not a sweep's.
std::string PlotSweep(const PlotRequest& request);

}  // namespace nlcs
