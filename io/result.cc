#include "io/result.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "core/error.h"

namespace nlcs {
namespace {

void WriteImage(const h5::Group& g, const std::string& name, const RealArray<double>& image,
                const Grid& grid, const char* units) {
  const h5::Dataset d = g.Write(name, image.data(), {static_cast<std::uint64_t>(image.rows()),
                                                     static_cast<std::uint64_t>(image.cols())});
  d.SetAttribute("units", units);
  d.SetAttribute("pitch_m", grid.dx);
  d.SetAttribute("plane", "pupil");
  d.SetAttribute("z_m", 0.0);
}

void WriteAll(const h5::File& f, const ResultRecord& r) {
  const h5::Group entry = CreateNlcsEntry(f, kResultSchema, kResultSchemaVersion, r.provenance.nlcs_version);
  entry.SetAttribute("default", "phase");
  entry.SetAttribute("title", r.scene_name);
  entry.SetAttribute("input", r.input_path);
  entry.SetAttribute("frame", r.frame);
  entry.SetAttribute("wavelength_m", r.wavelength);

  const h5::Group phase = entry.CreateGroup("phase", "NXdata");
  phase.SetAttribute("signal", "unwrapped");
  phase.SetAttribute("axes", std::vector<std::string>{"y", "x"});
  std::vector<double> x(r.grid.nx), y(r.grid.ny);
  for (int j = 0; j < r.grid.nx; ++j) x[j] = r.grid.X(j);
  for (int i = 0; i < r.grid.ny; ++i) y[i] = r.grid.Y(i);
  phase.Write("x", x.data(), {x.size()}, false).SetAttribute("units", "m");
  phase.Write("y", y.data(), {y.size()}, false).SetAttribute("units", "m");
  WriteImage(phase, "unwrapped", r.phase_unwrapped, r.grid, "rad");
  WriteImage(phase, "wrapped", r.phase_wrapped, r.grid, "rad");
  WriteImage(phase, "amplitude", r.amplitude, r.grid, "1");
  WriteImage(phase, "mask", r.mask, r.grid, "1");
  phase.SetAttribute("unwrapper", r.unwrapper);
  phase.SetAttribute("unwrap", r.unwrap);

  const h5::Group zernike = entry.CreateGroup("zernike", "NXcollection");
  zernike.SetAttribute("convention", "Noll 1976, unit RMS over the pupil disk; j = 8 is x coma");
  std::vector<std::int64_t> noll(r.zernike_waves.size());
  for (size_t j = 0; j < noll.size(); ++j) noll[j] = static_cast<std::int64_t>(j + 1);
  zernike.Write("noll", noll.data(), {noll.size()}, false).SetAttribute("units", "1");
  zernike.Write("coefficients", r.zernike_waves.data(), {r.zernike_waves.size()}, false)
      .SetAttribute("units", "waves");

  const h5::Group planes = entry.CreateGroup("planes", "NXcollection");
  planes.SetAttribute("names", r.plane_names);
  planes.Write("unusable_pixels", r.unusable_pixels.data(), {r.unusable_pixels.size()}, false)
      .SetAttribute("units", "1");
  planes.Write("edge_light", r.edge_light.data(), {r.edge_light.size()}, false).SetAttribute("units", "1");

  const h5::Group summary = entry.CreateGroup("summary", "NXcollection");
  summary.SetAttribute("warnings", r.warnings);
  summary.SetAttribute("algorithm", r.algorithm);
  summary.SetAttribute("precision", r.precision);
  summary.SetAttribute("termination", r.termination);
  summary.SetAttribute("iterations", r.iterations);
  summary.SetAttribute("initial_cost", r.initial_cost);
  summary.SetAttribute("final_cost", r.final_cost);
  summary.SetAttribute("seconds", r.seconds);
  if (!r.cost_history.empty()) {
    summary.Write("cost_history", r.cost_history.data(), {r.cost_history.size()}, false)
        .SetAttribute("units", "1");
  }
  if (r.residual) {
    const h5::Group residual = entry.CreateGroup("residual", "NXdata");
    residual.SetAttribute("signal", "data");
    residual.SetAttribute("axes", std::vector<std::string>{"y", "x"});
    residual.Write("x", x.data(), {x.size()}, false).SetAttribute("units", "m");
    residual.Write("y", y.data(), {y.size()}, false).SetAttribute("units", "m");
    WriteImage(residual, "data", *r.residual, r.grid, "rad");
    residual.SetAttribute("rms_waves", r.residual_rms_waves);
    residual.SetAttribute("rms_waves_no_tilt", r.residual_rms_waves_no_tilt);
  }
  entry.WriteString("scene", r.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, r.provenance);
}

}  // namespace

void WriteResult(const OutputTarget& target, const ResultRecord& record) {
  h5::WriteAtomically(target, [&](const h5::File& f) { WriteAll(f, record); });
}

nlohmann::json ResultSummaryJson(const ResultRecord& r) {
  nlohmann::json o = {{"algorithm", r.algorithm},   {"precision", r.precision},
                      {"unwrap", r.unwrap},         {"termination", r.termination},
                      {"iterations", r.iterations}, {"final_cost", r.final_cost},
                      {"seconds", r.seconds}};
  if (r.residual) {
    o["residual_rms_waves"] = r.residual_rms_waves;
    o["residual_rms_waves_no_tilt"] = r.residual_rms_waves_no_tilt;
  }
  o["zernike_noll"] = r.zernike_waves;
  o["zernike_units"] = "waves";
  o["warnings"] = r.warnings;
  return o;
}

ResultRecord ReadResultSummary(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  CheckNlcsSchema(f, path, kResultSchema, kResultSchemaVersion, "result file");
  ResultRecord r;
  const h5::Group entry = f.OpenGroup("entry");
  r.scene_name = entry.StringAttribute("title");
  r.input_path = entry.StringAttribute("input");
  r.frame = static_cast<int>(entry.IntAttribute("frame"));
  r.wavelength = entry.DoubleAttribute("wavelength_m");
  const h5::Group phase = entry.OpenGroup("phase");
  r.unwrapper = phase.StringAttribute("unwrapper");
  r.unwrap = phase.StringAttribute("unwrap");
  const h5::Dataset zernike = entry.OpenGroup("zernike").OpenDataset("coefficients");
  r.zernike_waves = zernike.Read<double>();
  CheckFinite(r.zernike_waves, 0, zernike.Where(), "Zernike coefficients", "waves");
  const h5::Group planes = entry.OpenGroup("planes");
  r.plane_names = planes.StringsAttribute("names");
  r.unusable_pixels = planes.OpenDataset("unusable_pixels").Read<std::int64_t>();
  r.edge_light = planes.OpenDataset("edge_light").Read<double>();
  if (r.unusable_pixels.size() != r.plane_names.size() || r.edge_light.size() != r.plane_names.size()) {
    throw IoError(Concat(path, ":/entry/planes: ", r.plane_names.size(), " plane name(s) but ",
                         r.unusable_pixels.size(), " unusable-pixel count(s) and ", r.edge_light.size(),
                         " edge-light value(s); the file is damaged: make it again"));
  }
  const h5::Group summary = entry.OpenGroup("summary");
  r.warnings = summary.StringsAttribute("warnings");
  r.algorithm = summary.StringAttribute("algorithm");
  r.precision = summary.StringAttribute("precision");
  r.termination = summary.StringAttribute("termination");
  r.iterations = static_cast<int>(summary.IntAttribute("iterations"));
  r.initial_cost = summary.DoubleAttribute("initial_cost");
  r.final_cost = summary.DoubleAttribute("final_cost");
  r.seconds = summary.DoubleAttribute("seconds");
  if (summary.Has("cost_history")) r.cost_history = summary.OpenDataset("cost_history").Read<double>();
  if (entry.Has("residual")) {
    const h5::Group residual = entry.OpenGroup("residual");
    r.residual = RealArray<double>();
    r.residual_rms_waves = residual.DoubleAttribute("rms_waves");
    r.residual_rms_waves_no_tilt = residual.DoubleAttribute("rms_waves_no_tilt");
  }
  r.scene_toml = entry.OpenDataset("scene").ReadString();
  r.provenance = ReadProvenance(entry);
  return r;
}

}  // namespace nlcs
