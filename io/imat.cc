#include "io/imat.h"

#include <cmath>
#include <cstdio>

#include "core/error.h"

namespace nlcs {
namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::uint64_t U(Eigen::Index n) { return static_cast<std::uint64_t>(n); }

// Every array carries its sampling (STYLE.md habit 3): the grid its samples
// live on, even for a matrix whose rows are measurement samples.
void Sampling(const h5::Object& o, const std::string& units, double pitch, const char* plane) {
  o.SetAttribute("units", units);
  o.SetAttribute("pitch_m", pitch);
  o.SetAttribute("plane", plane);
}

void CheckSampling(const h5::Object& o) {
  o.StringAttribute("units");
  const double pitch = o.DoubleAttribute("pitch_m");
  if (!(pitch > 0.0) || !std::isfinite(pitch)) {
    throw IoError(Concat(o.Where(), ": attribute pitch_m = ", pitch, ": must be finite and > 0"));
  }
  o.StringAttribute("plane");
}

h5::Dataset WriteMatrix(const h5::Group& g, const std::string& name, const Eigen::MatrixXd& m,
                        const std::string& units, double pitch, const char* plane) {
  const RowMatrix row_major = m;  // HDF5 is row-major (C order)
  const h5::Dataset d = g.Write(name, row_major.data(), {U(m.rows()), U(m.cols())});
  Sampling(d, units, pitch, plane);
  return d;
}

h5::Dataset WriteVector(const h5::Group& g, const std::string& name, const Eigen::VectorXd& v,
                        const std::string& units, double pitch, const char* plane) {
  const h5::Dataset d = g.Write(name, v.data(), {U(v.size())}, false);
  Sampling(d, units, pitch, plane);
  return d;
}

// An NXdata axis that numbers the entries of a dimension: 0, 1, ..., n - 1.
h5::Dataset WriteIndexAxis(const h5::Group& g, const std::string& name, Eigen::Index n,
                           const std::string& description) {
  std::vector<std::int64_t> index(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) index[static_cast<size_t>(i)] = i;
  const h5::Dataset d = g.Write(name, index.data(), {U(n)}, false);
  d.SetAttribute("units", "1");
  d.SetAttribute("description", description);
  return d;
}

// A reader never hands on a NaN or an infinity: the file is refused instead.
void RequireFiniteValues(const std::vector<double>& v, const h5::Dataset& d) {
  for (const double x : v) {
    if (!std::isfinite(x)) {
      throw IoError(Concat(d.Where(), ": holds a non-finite value (NaN or infinite); the file is damaged"));
    }
  }
}

Eigen::MatrixXd ReadMatrix(const h5::Group& g, const std::string& name, Eigen::Index rows,
                           Eigen::Index cols) {
  const h5::Dataset d = g.OpenDataset(name);
  CheckSampling(d);
  const h5::Dims shape = d.Shape();
  if (shape.size() != 2 || (rows >= 0 && shape[0] != U(rows)) || (cols >= 0 && shape[1] != U(cols))) {
    throw IoError(Concat(d.Where(), ": expected a ", rows, " x ", cols, " matrix"));
  }
  const std::vector<double> v = d.Read<double>();
  RequireFiniteValues(v, d);
  return Eigen::Map<const RowMatrix>(v.data(), static_cast<Eigen::Index>(shape[0]),
                                     static_cast<Eigen::Index>(shape[1]));
}

Eigen::VectorXd ReadVector(const h5::Group& g, const std::string& name, Eigen::Index size) {
  const h5::Dataset d = g.OpenDataset(name);
  CheckSampling(d);
  const h5::Dims shape = d.Shape();
  if (shape.size() != 1 || (size >= 0 && shape[0] != U(size))) {
    throw IoError(Concat(d.Where(), ": expected ", size, " values"));
  }
  const std::vector<double> v = d.Read<double>();
  RequireFiniteValues(v, d);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

RealArray<double> ReadImage(const h5::Dataset& d, const Grid& grid, Eigen::Index index = -1) {
  CheckSampling(d);
  const h5::Dims s = d.Shape();
  const bool stacked = index >= 0;
  if (s.size() != (stacked ? 3u : 2u) || s[s.size() - 2] != U(grid.ny) || s.back() != U(grid.nx)) {
    throw IoError(Concat(d.Where(), ": expected ", stacked ? "planes x " : "", grid.ny, " x ",
                         grid.nx, " samples"));
  }
  const std::vector<double> v = stacked ? d.ReadSlice<double>(U(index)) : d.Read<double>();
  RequireFiniteValues(v, d);
  return Eigen::Map<const RealArray<double>>(v.data(), grid.ny, grid.nx);
}

void WriteSpace(const h5::Group& entry, const InteractionMatrix& m, const ImatRecord& r) {
  const bool phase = m.space == "phase";
  const char* plane = phase ? "pupil" : "free-space planes";
  const std::string& mu = m.measurement_units;
  const std::string per_m = mu == "1" ? "1/m" : mu + "/m";
  const std::string m_per = mu == "1" ? "m" : "m/" + mu;
  const double pitch = r.grid.dx;
  const h5::Group g = entry.CreateGroup(m.space, "NXdata");
  g.SetAttribute("signal", "matrix");
  g.SetAttribute("axes", std::vector<std::string>{"measurement", "actuator"});
  g.SetAttribute("measurement_units", mu);
  g.SetAttribute("num_measurements", static_cast<std::int64_t>(m.matrix.rows()));
  g.SetAttribute("condition_number", m.condition_number);
  g.SetAttribute("fit_residual_rms", m.fit_residual_rms);
  g.SetAttribute("regularization", m.regularization);
  g.SetAttribute("regularization_value", m.regularization_value);
  g.SetAttribute("modes_kept", m.modes_kept);
  const h5::Dataset measurement = WriteIndexAxis(
      g, "measurement", m.matrix.rows(),
      phase ? "measurement index: the pupil samples where /entry/pupil/mask is 1, row-major"
            : "measurement index: plane after plane, the samples where /entry/planes/support is 1, "
              "row-major");
  const h5::Dataset actuator = WriteIndexAxis(
      g, "actuator", m.matrix.cols(), "active actuator index, in the DM's row-major numbering");
  const h5::Dataset mode = WriteIndexAxis(g, "mode", m.singular_values.size(),
                                          "SVD mode index, by descending singular value");
  const h5::Dataset matrix = WriteMatrix(g, "matrix", m.matrix, per_m, pitch, plane);
  matrix.AttachScale(measurement, 0);
  matrix.AttachScale(actuator, 1);
  WriteVector(g, "reference", m.reference, mu, pitch, plane).AttachScale(measurement, 0);
  WriteVector(g, "singular_values", m.singular_values, per_m, pitch, plane).AttachScale(mode, 0);
  const h5::Dataset modes = WriteMatrix(g, "modes", m.modes, "1", pitch, plane);
  modes.AttachScale(actuator, 0);
  modes.AttachScale(mode, 1);
  WriteVector(g, "mode_gains", m.mode_gains, m_per, pitch, plane).AttachScale(mode, 0);
  const h5::Dataset control = WriteMatrix(g, "control", m.control, m_per, pitch, plane);
  control.AttachScale(actuator, 0);
  control.AttachScale(measurement, 1);
}

InteractionMatrix ReadSpace(const h5::Group& entry, const std::string& space, int num_actuators) {
  InteractionMatrix m;
  m.space = space;
  const h5::Group g = entry.OpenGroup(space);
  m.measurement_units = g.StringAttribute("measurement_units");
  const Eigen::Index n = static_cast<Eigen::Index>(g.IntAttribute("num_measurements"));
  m.condition_number = g.DoubleAttribute("condition_number");
  m.fit_residual_rms = g.DoubleAttribute("fit_residual_rms");
  m.regularization = g.StringAttribute("regularization");
  m.regularization_value = g.DoubleAttribute("regularization_value");
  m.modes_kept = static_cast<int>(g.IntAttribute("modes_kept"));
  m.matrix = ReadMatrix(g, "matrix", n, num_actuators);
  m.reference = ReadVector(g, "reference", n);
  m.singular_values = ReadVector(g, "singular_values", -1);
  const Eigen::Index k = m.singular_values.size();
  m.modes = ReadMatrix(g, "modes", num_actuators, k);
  m.mode_gains = ReadVector(g, "mode_gains", k);
  m.control = ReadMatrix(g, "control", num_actuators, n);
  return m;
}

void WriteAll(const h5::File& f, const ImatRecord& r) {
  const h5::Group entry = CreateNlcsEntry(f, kImatSchema, kImatSchemaVersion, r.provenance.nlcs_version);
  std::vector<std::string> spaces;
  if (r.phase) spaces.push_back("phase");
  if (r.intensity) spaces.push_back("intensity");
  entry.SetAttribute("default", spaces.empty() ? std::string("pupil") : spaces.front());
  entry.SetAttribute("spaces", spaces);
  entry.SetAttribute("title", r.scene_name);
  entry.SetAttribute("input", r.input_path);
  entry.SetAttribute("pattern", r.pattern);
  entry.SetAttribute("amplitude_m", r.amplitude);
  entry.SetAttribute("num_pokes", r.num_pokes);
  entry.SetAttribute("num_actuators", r.num_actuators);
  entry.SetAttribute("wavelength_m", r.wavelength);
  entry.SetAttribute("warnings", r.warnings);
  entry.SetAttribute("seconds", r.seconds);

  const Grid& grid = r.grid;
  const h5::Dims image = {U(grid.ny), U(grid.nx)};
  const h5::Group pupil = entry.CreateGroup("pupil", "NXdata");
  pupil.SetAttribute("signal", "mask");
  pupil.SetAttribute("axes", std::vector<std::string>{"y", "x"});
  std::vector<double> x(grid.nx), y(grid.ny);
  for (int j = 0; j < grid.nx; ++j) x[j] = grid.X(j);
  for (int i = 0; i < grid.ny; ++i) y[i] = grid.Y(i);
  const h5::Dataset xd = pupil.Write("x", x.data(), {x.size()}, false);
  const h5::Dataset yd = pupil.Write("y", y.data(), {y.size()}, false);
  Sampling(xd, "m", grid.dx, "pupil");
  Sampling(yd, "m", grid.dy, "pupil");
  const h5::Dataset mask = pupil.Write("mask", r.pupil_mask.data(), image);
  Sampling(mask, "1", grid.dx, "pupil");
  mask.SetAttribute("z_m", 0.0);
  mask.AttachScale(yd, 0);
  mask.AttachScale(xd, 1);

  const h5::Group actuators = entry.CreateGroup("actuators", "NXcollection");
  RowMatrix positions(r.actuator_positions.size(), 2);
  for (size_t k = 0; k < r.actuator_positions.size(); ++k) {
    positions(static_cast<Eigen::Index>(k), 0) = r.actuator_positions[k].first;
    positions(static_cast<Eigen::Index>(k), 1) = r.actuator_positions[k].second;
  }
  Sampling(actuators.Write("positions", positions.data(), {U(positions.rows()), 2}, false), "m",
           grid.dx, "pupil");

  const h5::Group planes = entry.CreateGroup("planes", "NXcollection");
  planes.SetAttribute("order", r.plane_names);
  planes.SetAttribute("z_eff_m", r.plane_z_eff);
  if (!r.plane_support.empty()) {
    RealArray<double> stack(static_cast<Eigen::Index>(r.plane_support.size()) * grid.ny, grid.nx);
    for (size_t c = 0; c < r.plane_support.size(); ++c) {
      stack.middleRows(static_cast<Eigen::Index>(c) * grid.ny, grid.ny) = r.plane_support[c];
    }
    Sampling(planes.Write("support", stack.data(), {r.plane_support.size(), U(grid.ny), U(grid.nx)}),
             "1", grid.dx, "free-space planes");
  }

  if (r.phase) {
    WriteSpace(entry, *r.phase, r);
    const h5::Group g = entry.OpenGroup("phase");
    g.SetAttribute("retrieval_algorithm", r.retrieval_algorithm);
    g.SetAttribute("flat_iterations", r.flat_iterations);
    g.SetAttribute("poke_iterations", r.poke_iterations);
    g.SetAttribute("flat_cost", r.flat_cost);
    g.SetAttribute("worst_poke_cost", r.worst_poke_cost);
  }
  if (r.intensity) WriteSpace(entry, *r.intensity, r);
  entry.WriteString("scene", r.scene_toml).SetAttribute("format", "toml");
  WriteProvenance(entry, r.provenance);
}

}  // namespace

void WriteImat(const OutputTarget& target, const ImatRecord& record) {
  NLCS_CHECK(record.pupil_mask.rows() == record.grid.ny && record.pupil_mask.cols() == record.grid.nx,
             "imat pupil mask shape");
  h5::WriteAtomically(target, [&](const h5::File& f) { WriteAll(f, record); });
}

ImatRecord ReadImat(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  CheckNlcsSchema(f, path, kImatSchema, kImatSchemaVersion, "interaction-matrix file");
  ImatRecord r;
  const h5::Group entry = f.OpenGroup("entry");
  r.scene_name = entry.StringAttribute("title");
  r.input_path = entry.StringAttribute("input");
  r.pattern = entry.StringAttribute("pattern");
  r.amplitude = entry.DoubleAttribute("amplitude_m");
  r.num_pokes = static_cast<int>(entry.IntAttribute("num_pokes"));
  r.num_actuators = static_cast<int>(entry.IntAttribute("num_actuators"));
  r.wavelength = entry.DoubleAttribute("wavelength_m");
  r.seconds = entry.DoubleAttribute("seconds");
  r.scene_toml = entry.OpenDataset("scene").ReadString();

  const h5::Group pupil = entry.OpenGroup("pupil");
  const h5::Dataset mask = pupil.OpenDataset("mask");
  CheckSampling(mask);
  const h5::Dims s = mask.Shape();
  if (s.size() != 2) throw IoError(Concat(mask.Where(), ": expected ny x nx samples"));
  const double pitch = mask.DoubleAttribute("pitch_m");
  r.grid = Grid::Make(static_cast<int>(s[1]), static_cast<int>(s[0]), pitch, pitch, mask.Where());
  r.pupil_mask = ReadImage(mask, r.grid);

  const Eigen::MatrixXd positions =
      ReadMatrix(entry.OpenGroup("actuators"), "positions", r.num_actuators, 2);
  for (Eigen::Index k = 0; k < positions.rows(); ++k) {
    r.actuator_positions.emplace_back(positions(k, 0), positions(k, 1));
  }
  const h5::Group planes = entry.OpenGroup("planes");
  r.plane_names = planes.StringsAttribute("order");
  r.plane_z_eff = planes.DoublesAttribute("z_eff_m");
  if (planes.Has("support")) {
    const h5::Dataset support = planes.OpenDataset("support");
    const h5::Dims shape = support.Shape();
    if (shape.size() != 3 || shape[0] != r.plane_names.size()) {
      throw IoError(Concat(support.Where(), ": expected one support per plane (",
                           r.plane_names.size(), ")"));
    }
    for (size_t c = 0; c < r.plane_names.size(); ++c) {
      r.plane_support.push_back(ReadImage(support, r.grid, static_cast<Eigen::Index>(c)));
    }
  }
  for (const std::string& space : entry.StringsAttribute("spaces")) {
    if (space == "phase") {
      r.phase = ReadSpace(entry, space, r.num_actuators);
      const h5::Group g = entry.OpenGroup("phase");
      r.retrieval_algorithm = g.StringAttribute("retrieval_algorithm");
      r.flat_iterations = static_cast<int>(g.IntAttribute("flat_iterations"));
      r.poke_iterations = static_cast<int>(g.IntAttribute("poke_iterations"));
      r.flat_cost = g.DoubleAttribute("flat_cost");
      r.worst_poke_cost = g.DoubleAttribute("worst_poke_cost");
    } else if (space == "intensity") {
      r.intensity = ReadSpace(entry, space, r.num_actuators);
      if (r.plane_support.empty()) {
        throw IoError(Concat(path, ":/entry/planes/support: missing (an intensity matrix needs it)"));
      }
    } else {
      throw IoError(Concat(path, ":/entry: attribute spaces holds '", space,
                           "': expected \"phase\" or \"intensity\""));
    }
  }
  r.provenance = ReadProvenance(entry);
  return r;
}

}  // namespace nlcs
