// One point of a study: its folder DIR/points/NNNN/, what it runs, and the
// marker point.json that says it finished (ok or failed).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "io/dataset.h"
#include "sweep/study.h"

namespace nlcs {

// A metric column of the summary: name, units ("waves", "" for a count).
struct MetricColumn {
  std::string name;
  std::string units;
  std::string meaning;
};

// The metrics a point of `command` reports, in column order. run: the
// residual against truth (waves RMS, with and without tip/tilt), Zernike
// terms Z2..Z11 of the retrieved wavefront (Noll, waves RMS), the solver's
// iterations, final cost and time; design: feasibility, warnings, the
// smallest sampling margin over the channels (detector sampling limit /
// pixel pitch; below 1 is undersampled) and the sensor's length; loop: the
// closed-loop residual and its open loop (second half of the frames),
// Strehl, divergence, frames, retrieval time per frame; calibrate: the
// fitted focal length, its error against the point's scene (the truth) and
// 1-sigma, the largest plane-distance error, chi^2 per dof at the nominal
// and fitted values, the fit's evaluations and time.
std::vector<MetricColumn> MetricColumns(const std::string& command);

// DIR/points/0007 for point 7 (four digits, more when needed).
std::string PointFolder(const std::string& out_dir, int index);

// Runs `point` into its folder (emptied first: what an interrupted attempt
// left is removed): its resolved scene.toml, then for run
// run.h5, result.h5 and the pictures `nlcs run` writes, for design
// design.json and design.svg, for loop loop.h5 and the pictures of `nlcs
// loop --png`, for calibrate nominal.toml (where the fit starts),
// calibrated.toml and calibrated.report.txt. Finally writes point.json atomically. A bad
// input (a value the scene refuses, a retrieval that fails) does not throw:
// the marker records status "failed" and the error's one line. Returns the
// marker.
nlohmann::json RunPoint(const Study& study, const StudyPoint& point, const std::string& out_dir,
                        const Provenance& provenance);

// The marker of a point whose process died before writing its own:
// status "failed", crashed true, `error` saying what happened. Written
// atomically; a rerun redoes crashed points.
nlohmann::json WriteCrashMarker(const Study& study, const StudyPoint& point,
                                const std::string& out_dir, const std::string& error);

// The point's marker, or nullopt when it has none (not run, or its process
// died while running it). Throws IoError for a marker that is not one.
std::optional<nlohmann::json> ReadMarker(const std::string& out_dir, int index);

}  // namespace nlcs
