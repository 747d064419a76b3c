#include "io/result.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <tuple>

#include "core/error.h"

namespace nlcs {
namespace {

// The NXdata group's axes: the grid's sample coordinates (m), `y` then `x`.
struct GridAxes {
  h5::Dataset x, y;
};
GridAxes WriteGridAxes(const h5::Group& g, const Grid& grid) {
  std::vector<double> x(grid.nx), y(grid.ny);
  for (int j = 0; j < grid.nx; ++j) x[j] = grid.X(j);
  for (int i = 0; i < grid.ny; ++i) y[i] = grid.Y(i);
  GridAxes axes{g.Write("x", x.data(), {x.size()}, false), g.Write("y", y.data(), {y.size()}, false)};
  axes.x.SetAttribute("units", "m");
  axes.y.SetAttribute("units", "m");
  g.SetAttribute("axes", std::vector<std::string>{"y", "x"});
  return axes;
}

void WriteImage(const h5::Group& g, const std::string& name, const RealArray<double>& image,
                const Grid& grid, const GridAxes& axes, const char* units) {
  const h5::Dataset d = g.Write(name, image.data(), {static_cast<std::uint64_t>(image.rows()),
                                                     static_cast<std::uint64_t>(image.cols())});
  d.SetAttribute("units", units);
  d.SetAttribute("pitch_m", grid.dx);
  d.SetAttribute("plane", "pupil");
  d.SetAttribute("z_m", 0.0);
  d.AttachScale(axes.y, 0);
  d.AttachScale(axes.x, 1);
}

// /entry/solver_input: the planes and the pupil amplitude the solver was
// given, as [plane, y, x] stacks on the retrieval grid (docs/hdf5-schema.md).
void WriteSolverInput(const h5::Group& entry, const ResultRecord& r) {
  const h5::Group g = entry.CreateGroup("solver_input", "NXdata");
  g.SetAttribute("signal", "amplitude");
  const GridAxes axes = WriteGridAxes(g, r.grid);
  g.SetAttribute("axes", std::vector<std::string>{".", "y", "x"});  // [plane, y, x] stacks
  g.SetAttribute("wavelength_m", r.wavelength);
  const size_t n = r.solver_planes.size(), cells = static_cast<size_t>(r.grid.nx) * r.grid.ny;
  std::vector<double> amplitude(n * cells), weight(n * cells), electrons(n * cells), z_eff(n), scale(n),
      focal_distance(n), cell_variance(n);
  std::vector<std::int64_t> focal(n);
  std::vector<std::string> names(n);
  for (size_t p = 0; p < n; ++p) {
    const SolverPlane& plane = r.solver_planes[p];
    NLCS_CHECK(plane.amplitude.rows() == r.grid.ny && plane.amplitude.cols() == r.grid.nx &&
                   plane.weight.rows() == r.grid.ny && plane.weight.cols() == r.grid.nx,
               "solver plane ", plane.name, " is ", plane.amplitude.cols(), " x ", plane.amplitude.rows(),
               ", the grid ", r.grid.nx, " x ", r.grid.ny);
    NLCS_CHECK(plane.electrons.rows() == r.grid.ny && plane.electrons.cols() == r.grid.nx, "solver plane ",
               plane.name, " has electrons of ", plane.electrons.cols(), " x ", plane.electrons.rows());
    std::copy(plane.amplitude.data(), plane.amplitude.data() + cells, amplitude.begin() + p * cells);
    std::copy(plane.electrons.data(), plane.electrons.data() + cells, electrons.begin() + p * cells);
    cell_variance[p] = plane.cell_variance;
    std::copy(plane.weight.data(), plane.weight.data() + cells, weight.begin() + p * cells);
    names[p] = plane.name;
    focal[p] = plane.focal ? 1 : 0;
    z_eff[p] = plane.z_eff;
    scale[p] = plane.scale;
    focal_distance[p] = plane.focal_distance;
  }
  g.SetAttribute("names", names);
  const h5::Dims stack = {n, static_cast<std::uint64_t>(r.grid.ny), static_cast<std::uint64_t>(r.grid.nx)};
  for (const auto& [name, data, what, units] :
       {std::tuple{"amplitude", &amplitude, "sqrt of the stretched intensity, unit power (sum of squares 1) per plane",
                   "1"},
        std::tuple{"weight", &weight, "fraction of each cell that valid pixels cover (0..1)", "1"},
        std::tuple{"electrons", &electrons, "electrons per cell, read noise of either sign kept", "e-"}}) {
    const h5::Dataset d = g.Write(name, data->data(), stack);
    d.SetAttribute("units", units);
    d.SetAttribute("pitch_m", r.grid.dx);
    d.SetAttribute("plane", "z_eff");
    d.SetAttribute("long_name", what);
    d.AttachScale(axes.y, 1);
    d.AttachScale(axes.x, 2);
  }
  g.Write("z_eff", z_eff.data(), {n}, false).SetAttribute("units", "m");
  g.Write("scale", scale.data(), {n}, false).SetAttribute("units", "1");
  g.Write("focal_distance", focal_distance.data(), {n}, false).SetAttribute("units", "m");
  g.Write("focal", focal.data(), {n}, false).SetAttribute("units", "1");
  g.Write("cell_variance", cell_variance.data(), {n}, false).SetAttribute("units", "e-^2");
  NLCS_CHECK(r.pupil_amplitude.rows() == r.grid.ny && r.pupil_amplitude.cols() == r.grid.nx,
             "pupil amplitude of ", r.pupil_amplitude.cols(), " x ", r.pupil_amplitude.rows(), " on ",
             r.grid.Describe());
  WriteImage(g, "pupil_amplitude", r.pupil_amplitude, r.grid, axes, "1");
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
  phase.SetAttribute("auxiliary_signals", std::vector<std::string>{"wrapped", "amplitude", "mask"});
  const GridAxes phase_axes = WriteGridAxes(phase, r.grid);
  WriteImage(phase, "unwrapped", r.phase_unwrapped, r.grid, phase_axes, "rad");
  WriteImage(phase, "wrapped", r.phase_wrapped, r.grid, phase_axes, "rad");
  WriteImage(phase, "amplitude", r.amplitude, r.grid, phase_axes, "1");
  WriteImage(phase, "mask", r.mask, r.grid, phase_axes, "1");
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
  summary.SetAttribute("misfit", r.misfit);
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
  if (!r.solver_planes.empty()) WriteSolverInput(entry, r);
  if (r.residual) {
    const h5::Group residual = entry.CreateGroup("residual", "NXdata");
    residual.SetAttribute("signal", "data");
    WriteImage(residual, "data", *r.residual, r.grid, WriteGridAxes(residual, r.grid), "rad");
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
  nlohmann::json o = {{"algorithm", r.algorithm},   {"misfit", r.misfit},
                      {"precision", r.precision},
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


namespace {

// A pupil image of `grid` (taken from the first one read when empty), with its sampling checked.
RealArray<double> ReadImage(const h5::Group& g, const std::string& name, Grid* grid) {
  const h5::Dataset d = g.OpenDataset(name);
  d.StringAttribute("units");
  d.StringAttribute("plane");
  const double pitch = d.DoubleAttribute("pitch_m");
  const h5::Dims s = d.Shape();
  if (s.size() != 2) throw IoError(Concat(d.Where(), ": expected ny x nx samples"));
  if (grid->nx == 0) {
    *grid = Grid::Make(static_cast<int>(s[1]), static_cast<int>(s[0]), pitch, pitch, d.Where());
  } else if (s[0] != static_cast<std::uint64_t>(grid->ny) || s[1] != static_cast<std::uint64_t>(grid->nx) ||
             std::abs(pitch - grid->dx) > 1e-12 * grid->dx) {
    throw IoError(Concat(d.Where(), ": ", s[1], " x ", s[0], " samples at pitch ", pitch, " m, but the phase is on ",
                         grid->Describe(), "; the file is damaged"));
  }
  const std::vector<double> v = d.Read<double>();
  CheckFinite(v, grid->nx, d.Where(), name, d.StringAttribute("units"));
  return Eigen::Map<const RealArray<double>>(v.data(), grid->ny, grid->nx);
}

std::vector<double> ReadVector(const h5::Group& g, const std::string& name) {
  const h5::Dataset d = g.OpenDataset(name);
  if (d.Shape().size() != 1) throw IoError(Concat(d.Where(), ": expected a 1-D dataset"));
  std::vector<double> v = d.Read<double>();
  CheckFinite(v, static_cast<int>(std::max<size_t>(v.size(), 1)), d.Where(), name, "");
  return v;
}

// What WriteSolverInput wrote; the stacks on the phase's grid (read first).
void ReadSolverInput(const h5::Group& g, const std::string& path, bool images, ResultRecord* r) {
  const std::vector<std::string> names = g.StringsAttribute("names");
  const std::vector<double> z_eff = ReadVector(g, "z_eff"), scale = ReadVector(g, "scale"),
                            focal_distance = ReadVector(g, "focal_distance"), focal = ReadVector(g, "focal");
  const size_t n = names.size();
  if (n == 0 || z_eff.size() != n || scale.size() != n || focal_distance.size() != n || focal.size() != n) {
    throw IoError(Concat(path, ":/entry/solver_input: ", n, " plane name(s) but ", z_eff.size(), " z_eff, ",
                         scale.size(), " scale, ", focal_distance.size(), " focal_distance and ", focal.size(),
                         " focal value(s); the file is damaged: make it again"));
  }
  r->solver_planes.resize(n);
  for (size_t p = 0; p < n; ++p) {
    SolverPlane& plane = r->solver_planes[p];
    plane.name = names[p];
    plane.focal = focal[p] != 0.0;
    plane.z_eff = z_eff[p];
    plane.scale = scale[p];
    plane.focal_distance = focal_distance[p];
  }
  // Files written before the likelihood misfit hold no counts.
  const bool counts = g.Has("electrons") && g.Has("cell_variance");
  if (counts) {
    const std::vector<double> v = ReadVector(g, "cell_variance");
    if (v.size() != n) {
      throw IoError(Concat(path, ":/entry/solver_input/cell_variance: ", v.size(), " value(s) for ", n,
                           " plane(s); the file is damaged: make it again"));
    }
    for (size_t p = 0; p < n; ++p) r->solver_planes[p].cell_variance = v[p];
  }
  if (!images) return;
  const size_t cells = static_cast<size_t>(r->grid.nx) * r->grid.ny;
  for (const char* name : {"amplitude", "weight", "electrons"}) {
    if (name[0] == 'e' && !counts) continue;
    const h5::Dataset d = g.OpenDataset(name);
    d.StringAttribute("units");
    const double pitch = d.DoubleAttribute("pitch_m");
    const h5::Dims expect = {n, static_cast<std::uint64_t>(r->grid.ny), static_cast<std::uint64_t>(r->grid.nx)};
    if (d.Shape() != expect || std::abs(pitch - r->grid.dx) > 1e-12 * r->grid.dx) {
      throw IoError(Concat(d.Where(), ": expected ", n, " planes of ", r->grid.Describe(),
                           "; the file is damaged: make it again"));
    }
    const std::vector<double> v = d.Read<double>(&expect);
    CheckFinite(v, r->grid.nx, d.Where(), name, name[0] == 'e' ? "e-" : "1");
    for (size_t p = 0; p < n; ++p) {
      RealArray<double> a = Eigen::Map<const RealArray<double>>(v.data() + p * cells, r->grid.ny, r->grid.nx);
      SolverPlane& plane = r->solver_planes[p];
      (name[0] == 'a' ? plane.amplitude : name[0] == 'w' ? plane.weight : plane.electrons) = std::move(a);
    }
  }
  r->pupil_amplitude = ReadImage(g, "pupil_amplitude", &r->grid);
}

}  // namespace

ResultRecord ReadResult(const std::string& path, bool images) {
  const h5::File f = h5::File::OpenReadOnly(path);
  CheckNlcsSchema(f, path, kResultSchema, kResultSchemaVersion, "result file");
  ResultRecord r;
  const h5::Group entry = f.OpenGroup("entry");
  r.scene_name = entry.StringAttribute("title");
  r.input_path = entry.StringAttribute("input");
  r.frame = static_cast<int>(entry.IntAttribute("frame"));
  r.wavelength = entry.DoubleAttribute("wavelength_m");
  const h5::Group phase = entry.OpenGroup("phase");
  if (images) {
    r.phase_unwrapped = ReadImage(phase, "unwrapped", &r.grid);
    r.phase_wrapped = ReadImage(phase, "wrapped", &r.grid);
    r.amplitude = ReadImage(phase, "amplitude", &r.grid);
    r.mask = ReadImage(phase, "mask", &r.grid);
  }
  r.unwrapper = phase.StringAttribute("unwrapper");
  r.unwrap = phase.StringAttribute("unwrap");
  r.zernike_waves = ReadVector(entry.OpenGroup("zernike"), "coefficients");
  const h5::Group planes = entry.OpenGroup("planes");
  r.plane_names = planes.StringsAttribute("names");
  for (double v : ReadVector(planes, "unusable_pixels")) r.unusable_pixels.push_back(static_cast<std::int64_t>(v));
  r.edge_light = ReadVector(planes, "edge_light");
  if (r.unusable_pixels.size() != r.plane_names.size() || r.edge_light.size() != r.plane_names.size()) {
    throw IoError(Concat(path, ":/entry/planes: ", r.plane_names.size(), " plane name(s) but ",
                         r.unusable_pixels.size(), " unusable-pixel count(s) and ", r.edge_light.size(),
                         " edge-light value(s); the file is damaged: make it again"));
  }
  const h5::Group summary = entry.OpenGroup("summary");
  r.warnings = summary.StringsAttribute("warnings");
  r.algorithm = summary.StringAttribute("algorithm");
  // Results written before the likelihood misfit existed minimised the amplitude.
  r.misfit = summary.HasAttribute("misfit") ? summary.StringAttribute("misfit") : "amplitude";
  r.precision = summary.StringAttribute("precision");
  r.termination = summary.StringAttribute("termination");
  r.iterations = static_cast<int>(summary.IntAttribute("iterations"));
  r.initial_cost = summary.DoubleAttribute("initial_cost");
  r.final_cost = summary.DoubleAttribute("final_cost");
  r.seconds = summary.DoubleAttribute("seconds");
  if (summary.Has("cost_history")) r.cost_history = ReadVector(summary, "cost_history");
  if (entry.Has("solver_input")) ReadSolverInput(entry.OpenGroup("solver_input"), path, images, &r);
  if (entry.Has("residual")) {
    const h5::Group residual = entry.OpenGroup("residual");
    r.residual = images ? ReadImage(residual, "data", &r.grid) : RealArray<double>();
    r.residual_rms_waves = residual.DoubleAttribute("rms_waves");
    r.residual_rms_waves_no_tilt = residual.DoubleAttribute("rms_waves_no_tilt");
  }
  r.scene_toml = entry.OpenDataset("scene").ReadString();
  r.provenance = ReadProvenance(entry);
  return r;
}

}  // namespace nlcs
