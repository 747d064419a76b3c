// Study files: many points of one scene for `nlcs sweep` (issue 20).
//
//   [study]
//   scene = "../paper-sim-f300.toml"    # relative to the study file
//   command = "run"                     # run | design | loop | calibrate (what each point does)
//   combine = "cross"                   # cross (every combination) | zip (i-th with i-th)
//   seeds = [1, 2, 3]                   # or {from = 1, count = 10}; absent: the scene's seeds
//   seed_keys = ["turbulence.seed", "simulation.noise_seed"]   # the default
//   frames = 1                          # run: frames simulated (default 1); loop: loop frames
//   (100); calibrate: frames averaged per poke (1)
//   [[axis]]
//   key = "source.photons_per_frame"    # any scene key (a value of the schema)
//   log = {from = 1e5, to = 1e9, count = 5}   # or values = [...] or range = {from, to, count}
//   [set]                               # fixed overrides of the scene, as --set
//   "retrieval.iterations" = 200
//   [calibrate]                         # only with command = "calibrate"
//   amplitude = "100 nm"                # push-pull poke amplitude (DM surface)
//   max_pokes = 4                       # pokes fitted besides the flat
//   global_evaluations = 300            # the fit's budgets (nlcs calibrate's defaults)
//   local_evaluations = 2000
//   [calibrate.nominal]                 # the drawing the fit starts from, as --set on
//   "lens.focal_length" = "500 mm"      # the point's scene (the built sensor, the truth)
//
// Points are the axes' combinations (cross: the first axis varies slowest;
// zip: axes of one length taken together) times the seeds (fastest),
// numbered 0..N-1 in that order. Every error is a SceneError of one line
// starting with the study file's file:line:column.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace nlcs {

struct AxisValue {
  std::string toml;              // the value as a scene override writes it (TOML)
  std::string text;              // as the summary shows it ("1e+05", "60 mm", "[...]")
  std::optional<double> number;  // in SI, when the value is one number
};

struct StudyAxis {
  std::string key;   // the scene key ("source.photons_per_frame")
  std::string unit;  // SI unit of the key's values ("m", "" when dimensionless)
  bool log = false;  // a log range: plots use a log scale
  std::vector<AxisValue> values;
  std::string where;  // "study.toml:7:7", for messages
};

// What a calibrate point does beyond its scene ([calibrate] of the study
// file): the simulated acquisition and the fit's budgets. The point's scene
// is the built sensor (the truth the pokes are simulated from); the fit
// starts from that scene with `nominal` applied after the point's own
// overrides (the drawing's values), as `nlcs calibrate` starts from the
// drawing's scene. Without `nominal` the fit starts at the truth.
struct StudyCalibration {
  double amplitude = 50e-9;  // m of DM surface per unit push-pull pattern (nlcs acquire's default)
  int max_pokes = 4;         // CalibrationFitOptions::max_pokes
  int global_evaluations = 300;
  int local_evaluations = 2000;
  std::vector<std::string> nominal;  // "key=value" overrides, in file order
};

struct Study {
  std::string path;        // the study file as given
  std::string scene_path;  // the base scene, resolved against the study file's folder
  std::string command = "run";
  bool zip = false;                 // combine = "zip"
  std::vector<std::int64_t> seeds;  // empty: one point per combination, the scene's own seeds
  std::vector<std::string> seed_keys = {"turbulence.seed", "simulation.noise_seed"};
  int frames = 0;                // 0: the command's default (run 1, loop 100, calibrate 1 per poke)
  StudyCalibration calibration;  // command = "calibrate" only
  std::vector<StudyAxis> axes;
  // Scene overrides for every point: [set], then the command line's --set.
  std::vector<std::string> overrides;
  // Everything that decides the points' results, as text (the base scene
  // resolved, the command, the points' overrides): its hash tells a
  // resumed study from a changed one.
  std::string canonical;
};

struct StudyPoint {
  int index = 0;
  std::optional<std::int64_t> seed;
  std::vector<size_t> value_index;     // per axis
  std::vector<std::string> overrides;  // Study::overrides, then the axes' and seeds' values
};

inline constexpr const char* kStudyCommands[] = {"run", "design", "loop", "calibrate"};

// Reads and checks the study file: its keys, the values of each axis, the
// base scene with the fixed overrides, and every axis and seed key against
// the scene schema, so that nothing wrong is found after points have run. A
// value the scene refuses (out of range) is not checked here: that point
// fails and records why. Throws SceneError (one line, file:line:column).
Study LoadStudy(const std::string& path, const std::vector<std::string>& cli_overrides = {});

// The study's points in order (see above).
std::vector<StudyPoint> ExpandPoints(const Study& study);

// The shortest text that reads back as `v` ("1e+30", "0.35", "3").
std::string ShortestText(double v);

// 64-bit FNV-1a of `text`, as 16 hex digits: stable across builds and machines.
std::string HashText(const std::string& text);

}  // namespace nlcs
