// The study's summary, one row per point, rebuilt from the points' markers:
// DIR/summary.h5 (NeXus: /entry NXentry -> /entry/summary NXdata, one
// dataset of length N per column, each with `units` where it has one; an
// axis's dataset carries `key`, the scene key) and DIR/summary.csv. Both are
// written atomically, so a reader never sees half a table.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sweep/study.h"

namespace nlcs {

// The CSV's columns, in order: point, seed, each axis (by its scene key),
// status, error, each metric of the command (sweep/point.h), time_s,
// warnings (their count; the lines are in the markers).
std::vector<std::string> SummaryColumns(const Study& study);

// `markers[i]` is point i's marker, or nullopt while it has none (status
// "pending" in the table).
void WriteSummary(const Study& study, const std::vector<std::optional<nlohmann::json>>& markers,
                  const std::string& out_dir);

}  // namespace nlcs
