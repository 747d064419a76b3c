// Replay of a lab's FITS folder (the convention is in docs/hardware.md).
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "core/files.h"
#include "hw/replay.h"
#include "io/fits.h"

namespace nlcs::hw {
namespace {

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) out.push_back(Trim(cell));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

double Number(const std::string& text, const std::string& where) {
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v)) {
    throw IoError(Concat(where, ": '", text, "' is not a finite number"));
  }
  return v;
}

}  // namespace

Recording LoadFitsFolderRecording(const std::string& folder, const DetectorConfig& detector) {
  namespace fs = std::filesystem;
  const fs::path manifest = fs::path(folder) / "manifest.csv";
  std::error_code ec;
  if (!fs::exists(manifest, ec)) {
    throw IoError(Concat(manifest.string(), ": cannot read it; a FITS poke folder needs a manifest.csv "
                         "listing one FITS file and DM command per poke (docs/hardware.md)"));
  }
  std::istringstream in(ReadRegularFile(manifest.string(), "poke manifest", kMaxManifestBytes));
  Recording r;
  r.source = "replay of " + folder;
  r.pattern = "replay";
  r.nx = detector.nx;
  r.ny = detector.ny;
  r.pixel_pitch = detector.pixel_pitch;
  r.bias = detector.bias;
  r.gain = detector.gain;
  std::map<std::string, std::string> meta;
  std::vector<std::string> files;
  std::vector<std::vector<double>> rows;
  int columns = -1;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::string where = Concat(manifest.string(), ":", number);
    const std::string t = Trim(line);
    if (t.empty()) continue;
    if (t[0] == '#') {
      const size_t eq = t.find('=');
      if (columns < 0 && eq != std::string::npos) meta[Trim(t.substr(1, eq - 1))] = Trim(t.substr(eq + 1));
      continue;
    }
    const std::vector<std::string> cells = SplitCsv(t);
    if (columns < 0) {
      if (cells.size() < 2 || cells[0] != "file") {
        throw IoError(Concat(where, ": expected the column header file,a0,a1,... (docs/hardware.md)"));
      }
      columns = static_cast<int>(cells.size()) - 1;
      continue;
    }
    if (static_cast<int>(cells.size()) != columns + 1) {
      throw IoError(Concat(where, ": ", cells.size(), " columns, the header has ", columns + 1));
    }
    files.push_back(cells[0]);
    std::vector<double> command;
    for (int k = 0; k < columns; ++k) command.push_back(Number(cells[k + 1], Concat(where, ": column a", k)));
    rows.push_back(std::move(command));
  }
  if (rows.empty()) throw IoError(Concat(manifest.string(), ": lists no poke (the flat comes first)"));
  const auto value = [&](const std::string& key) {
    return Number(meta.at(key), Concat(manifest.string(), ": ", key));
  };
  if (!meta.count("amplitude_m")) {
    throw IoError(Concat(manifest.string(), ": needs '# amplitude_m = ...' (m of DM surface per unit "
                         "pattern value) before the column header"));
  }
  r.amplitude = value("amplitude_m");
  if (!(r.amplitude > 0)) throw IoError(Concat(manifest.string(), ": amplitude_m must be > 0"));
  if (meta.count("pattern")) r.pattern = meta.at("pattern");
  if (meta.count("frames_per_poke")) {
    const double frames = value("frames_per_poke");
    if (!(frames >= 1 && frames <= 1e6) || frames != std::floor(frames)) {
      throw IoError(Concat(manifest.string(), ": frames_per_poke = ", meta.at("frames_per_poke"),
                           ": must be a whole number in [1, 1000000]"));
    }
    r.frames_per_poke = static_cast<int>(frames);
  }
  if (meta.count("settle_time_s")) r.settle_time = value("settle_time_s");
  if (meta.count("bias_adu")) r.bias = value("bias_adu");
  if (meta.count("gain_e_per_adu")) r.gain = value("gain_e_per_adu");

  const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
  r.commands.resize(n, columns);
  for (Eigen::Index p = 0; p < n; ++p)
    for (int k = 0; k < columns; ++k) r.commands(p, k) = rows[static_cast<size_t>(p)][static_cast<size_t>(k)];
  r.patterns = (r.commands - r.commands.row(0).replicate(n, 1)) / r.amplitude;
  if (!r.patterns.allFinite()) {
    throw IoError(Concat(manifest.string(), ": amplitude_m = ", r.amplitude, " is too small for the "
                         "commands: (command - flat) / amplitude_m overflows; give it in m of DM surface"));
  }
  r.applied = r.commands;
  std::vector<std::string> paths;
  r.files = {manifest.string()};
  for (const std::string& f : files) {
    const fs::path p = fs::path(folder) / f;
    std::error_code ec;  // a name the file system refuses (too long, ...) is missing too
    if (!fs::exists(p, ec)) {
      const bool odd = ec && ec != std::errc::no_such_file_or_directory;
      throw IoError(Concat(p.string(), ": listed in ", manifest.string(), " but missing",
                           odd ? " (" + ec.message() + ")" : ""));
    }
    RequireRegularFile(p.string(), "FITS frame");
    paths.push_back(p.string());
    if (paths.size() == 1 || paths[paths.size() - 2] != paths.back()) r.files.push_back(p.string());
  }
  const int nx = r.nx, ny = r.ny;
  r.load_frame = [paths, nx, ny](int poke) {
    const std::string& path = paths.at(static_cast<size_t>(poke));
    const FitsImage image = ReadFitsImage(path);
    if (image.data.cols() != nx || image.data.rows() != ny) {
      throw IoError(Concat(path, ": image of ", image.data.cols(), "x", image.data.rows(),
                           " pixels, the scene's detector is ", nx, "x", ny));
    }
    std::vector<float> adu(static_cast<size_t>(nx) * ny);
    for (Eigen::Index i = 0; i < image.data.size(); ++i) adu[static_cast<size_t>(i)] = static_cast<float>(image.data.data()[i]);
    return adu;
  };
  return r;
}

}  // namespace nlcs::hw
