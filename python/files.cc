// nlcs files from Python: run datasets (io/dataset.h), poke files
// (io/pokes.h), interaction-matrix files (io/imat.h), and the two calls
// that consume pokes: the interaction-matrix builder (calib/imat.h) and
// the calibration (calib/calibrate.h), both with a progress callback.
#include <filesystem>
#include <memory>

#include "calib/calibrate.h"
#include "calib/estimate.h"
#include "calib/imat.h"
#include "core/error.h"
#include "core/files.h"
#include "core/resources.h"
#include "io/dataset.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "io/result.h"
#include "python/common.h"
#include "scene/parse.h"
#include "sim/dm.h"

namespace nlcs::python {
namespace {

py::list ChannelList(const std::vector<ChannelRecord>& channels) {
  py::list out;
  for (const ChannelRecord& c : channels) {
    py::dict d;
    d["name"] = c.name;
    d["regime"] = c.regime;
    d["z"] = c.z;
    d["physical_length"] = c.physical_length;
    d["z_eff"] = c.z_eff ? py::cast(*c.z_eff) : py::none();
    d["S"] = c.scale ? py::cast(*c.scale) : py::none();
    d["ABCD"] = c.abcd;
    d["ROI"] = py::make_tuple(c.roi.x, c.roi.y, c.roi.size);
    d["pitch"] = c.pitch;
    d["flux_fraction"] = c.flux_fraction;
    out.append(d);
  }
  return out;
}

SampledImage RoiImage(RealArray<double>&& a, const ChannelRecord& c) {
  const double origin = static_cast<double>(c.roi.size / 2);
  return {ToNumpy(std::move(a)), c.pitch, c.pitch, origin, origin, "e-", c.name};
}

int CheckedIndex(int k, int n, const char* what) {
  if (k < 0 || k >= n) throw InvalidArgument(Concat(what, " ", k, ": the file has ", what, "s 0..", n - 1));
  return k;
}

py::dict InteractionDict(const InteractionMatrix& m) {
  py::dict d;
  d["space"] = m.space;
  d["measurement_units"] = m.measurement_units;
  d["matrix"] = MatrixToNumpy(m.matrix);
  d["reference"] = VectorToNumpy(m.reference);
  d["fit_residual_rms"] = m.fit_residual_rms;
  d["singular_values"] = VectorToNumpy(m.singular_values);
  d["modes"] = MatrixToNumpy(m.modes);
  d["condition_number"] = m.condition_number;
  d["regularization"] = m.regularization;
  d["regularization_value"] = m.regularization_value;
  d["modes_kept"] = m.modes_kept;
  d["mode_gains"] = VectorToNumpy(m.mode_gains);
  d["control"] = MatrixToNumpy(m.control);
  return d;
}

ControlRegularization Regularization(const py::object& threshold, const py::object& modes, const py::object& tikhonov) {
  ControlRegularization r;
  const int chosen = !threshold.is_none() + !modes.is_none() + !tikhonov.is_none();
  if (chosen > 1) throw py::value_error("threshold, modes and tikhonov exclude each other: give one");
  if (!threshold.is_none()) r.threshold = threshold.cast<double>();
  if (!modes.is_none()) {
    r.kind = ControlRegularization::Kind::kModes;
    r.modes = modes.cast<int>();
  }
  if (!tikhonov.is_none()) {
    r.kind = ControlRegularization::Kind::kTikhonov;
    r.tikhonov = tikhonov.cast<double>();
  }
  return r;
}


// A float64 C-contiguous 2-D array (rows x cols when >= 0) as an Eigen matrix; else one-line ValueError.
Eigen::MatrixXd MatrixArg(const py::handle& obj, const std::string& what, long rows = -1, long cols = -1) {
  const std::string wanted =
      rows >= 0 ? Concat("a C-contiguous float64 array of shape (", rows, ", ", cols, ")")
                : std::string("a C-contiguous float64 2-D array");
  if (!py::isinstance<py::array>(obj)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a ", std::string(py::str(obj.get_type().attr("__name__")))));
  }
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<double>())) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got dtype ", std::string(py::str(a.dtype())),
                                 "; convert it with .astype(numpy.float64)"));
  }
  if (a.ndim() != 2 || a.shape(0) < 1 || a.shape(1) < 1 || (rows >= 0 && (a.shape(0) != rows || a.shape(1) != cols))) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got shape ", ShapeText(a)));
  }
  if (!(a.flags() & py::array::c_style)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a non-contiguous array (a slice or a "
                                 "transpose); pass numpy.ascontiguousarray(...)"));
  }
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return Eigen::Map<const RowMajor>(static_cast<const double*>(a.data()), a.shape(0), a.shape(1));
}

template <typename T>
bool CopyAs(const py::array& a, std::vector<double>* out) {
  if (!a.dtype().is(py::dtype::of<T>())) return false;
  const T* p = static_cast<const T*>(a.data());
  out->assign(p, p + a.size());
  return true;
}

// A camera frame or ROI (ADU, rows x cols): a C-contiguous 2-D array of
// float64, float32 or a native integer type, copied to double (exact: the
// journal checks the values are whole ADU in the detector's range).
std::vector<double> AduArg(const py::handle& obj, const std::string& what, long rows, long cols) {
  const std::string wanted = Concat("a C-contiguous array of ADU (float64, float32 or integer) of shape (", rows,
                                    ", ", cols, ")");
  if (!py::isinstance<py::array>(obj)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a ", std::string(py::str(obj.get_type().attr("__name__")))));
  }
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  if (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got shape ", ShapeText(a)));
  }
  if (!(a.flags() & py::array::c_style)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a non-contiguous array (a slice or a "
                                 "transpose); pass numpy.ascontiguousarray(...)"));
  }
  std::vector<double> out;
  if (CopyAs<double>(a, &out) || CopyAs<float>(a, &out) || CopyAs<std::uint16_t>(a, &out) ||
      CopyAs<std::uint32_t>(a, &out) || CopyAs<std::uint8_t>(a, &out) || CopyAs<std::uint64_t>(a, &out) ||
      CopyAs<std::int16_t>(a, &out) || CopyAs<std::int32_t>(a, &out) || CopyAs<std::int64_t>(a, &out)) {
    return out;
  }
  throw py::value_error(Concat(what, ": expected ", wanted, ", got dtype ", std::string(py::str(a.dtype())),
                               "; convert it with .astype(numpy.float64)"));
}

// A poke journal written from Python (io/pokes.h PokeWriter), with the plan
// (for the default applied command) and the lock `nlcs acquire` holds.
class PythonPokeWriter {
 public:
  PythonPokeWriter(PokeWriter writer, std::string path, Eigen::MatrixXd commands, int nx, int ny)
      : writer_(std::move(writer)), path_(std::move(path)), commands_(std::move(commands)), nx_(nx), ny_(ny),
        lock_(std::make_unique<FileLock>(path_, "poke file")) {}

  const std::string& path() const { return path_; }
  int num_planned() const { return writer_.num_planned(); }
  int num_completed() const { return writer_.num_completed(); }
  bool complete() const { return writer_.num_completed() == writer_.num_planned(); }
  bool full_frames() const { return writer_.full_frames(); }
  const std::vector<Roi>& rois() const { return writer_.rois(); }
  const Eigen::MatrixXd& commands() const { return commands_; }

  void Append(const py::handle& frame, int num_frames, const py::object& applied, const py::object& utc_time) {
    Check(num_frames);
    std::vector<double> adu = AduArg(frame, Concat("frame (poke ", num_completed(), ")"), ny_, nx_);
    const Eigen::VectorXd command = Applied(applied);
    const std::string time = utc_time.is_none() ? UtcNow() : utc_time.cast<std::string>();
    writer_.Append(adu, num_frames, command, time);
    if (complete()) lock_.reset();
  }

  void AppendRois(const py::sequence& rois, int num_frames, const py::object& applied, const py::object& utc_time) {
    Check(num_frames);
    if (writer_.full_frames()) {
      throw py::value_error(Concat(path_, ": the journal stores whole detector frames (full_frames=True): "
                                   "give append() the frame"));
    }
    if (rois.size() != writer_.rois().size()) {
      throw py::value_error(Concat("rois: expected ", writer_.rois().size(), " arrays (one per channel, scene "
                                   "order), got ", rois.size()));
    }
    std::vector<std::vector<double>> sums;
    for (size_t c = 0; c < rois.size(); ++c) {
      const long side = writer_.rois()[c].size;
      sums.push_back(AduArg(rois[c], Concat("rois[", c, "] (poke ", num_completed(), ")"), side, side));
    }
    const Eigen::VectorXd command = Applied(applied);
    const std::string time = utc_time.is_none() ? UtcNow() : utc_time.cast<std::string>();
    writer_.AppendRois(sums, num_frames, command, time);
    if (complete()) lock_.reset();
  }

  void RecordFault(const PokeFault& fault) { writer_.RecordFault(fault); }

 private:
  void Check(int num_frames) const {
    if (complete()) {
      throw InvalidArgument(Concat(path_, ": already complete (", num_planned(), " pokes); nothing to append"));
    }
    if (num_frames < 1) throw py::value_error(Concat("num_frames = ", num_frames, ": must be >= 1"));
  }
  Eigen::VectorXd Applied(const py::object& applied) const {
    const long p = num_completed();
    if (applied.is_none()) return commands_.row(p).transpose();
    if (!py::isinstance<py::array>(applied)) {
      throw py::value_error(Concat("applied_command: expected a float64 array of ", commands_.cols(), " values"));
    }
    const py::array a = py::reinterpret_borrow<py::array>(applied);
    if (!a.dtype().is(py::dtype::of<double>()) || a.ndim() != 1 || a.shape(0) != commands_.cols()) {
      throw py::value_error(Concat("applied_command: expected a float64 array of shape (", commands_.cols(),
                                   ",), got dtype ", std::string(py::str(a.dtype())), " shape ", ShapeText(a)));
    }
    const py::array_t<double> v = py::array_t<double>::ensure(a);
    return Eigen::Map<const Eigen::VectorXd, Eigen::Unaligned, Eigen::InnerStride<>>(
        v.data(), v.shape(0), Eigen::InnerStride<>(v.strides(0) / static_cast<py::ssize_t>(sizeof(double))));
  }

  PokeWriter writer_;
  std::string path_;
  Eigen::MatrixXd commands_;
  int nx_ = 0, ny_ = 0;              // the detector
  std::unique_ptr<FileLock> lock_;  // released once complete
};

bool PathExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::symlink_status(path, ec).type() != std::filesystem::file_type::not_found &&
         !ec;
}

}  // namespace

void DefineFiles(py::module_& m) {
  py::class_<RunReader>(m, "Dataset",
                        "A run dataset (`nlcs simulate`, schema nlcs.run) opened for reading; schema, datasets "
                        "and attributes are checked on opening (IoError naming the HDF5 path).")
      .def(py::init<const std::string&>(), py::arg("path"), "Opens and checks the dataset at `path`.")
      .def_property_readonly("num_frames", &RunReader::num_frames, "Frames stored.")
      .def_property_readonly("has_truth", &RunReader::has_truth, "Whether the truth (pupil phase) is stored.")
      .def_property_readonly("scene_toml", [](const RunReader& r) { return r.header().scene_toml; },
                             "The fully resolved scene the run was made with.")
      .def("scene", [](const RunReader& r) { return ParseSceneText(r.header().scene_toml, "dataset:/entry/scene"); },
           "The stored scene as an nlcs.Scene.")
      .def_property_readonly("channels", [](const RunReader& r) { return ChannelList(r.header().channels); },
                             "Per channel: name, regime, z, z_eff, S, ABCD, ROI (x, y, size), pitch (m), "
                             "flux_fraction.")
      .def_property_readonly("noiseless", [](const RunReader& r) { return r.header().noiseless; },
                             "Whether frames are expected values (float) rather than noisy counts.")
      .def_property_readonly("pupil_grid", [](const RunReader& r) { return r.header().pupil_grid; },
                             "The truth's pupil grid.")
      .def("channel_image", [](const RunReader& r, int channel, int frame) {
             CheckedIndex(channel, static_cast<int>(r.header().channels.size()), "channel");
             CheckedIndex(frame, r.num_frames(), "frame");
             RealArray<double> a = [&] { py::gil_scoped_release release; return r.ChannelImage(channel, frame); }();
             return RoiImage(std::move(a), r.header().channels[channel]); },
           py::arg("channel"), py::arg("frame") = 0,
           "Channel `channel`'s ROI image of frame `frame`, electrons above bias (checked: ADU in range, finite).")
      .def("channel_images", [](const RunReader& r, int frame) {
             CheckedIndex(frame, r.num_frames(), "frame");
             std::vector<SampledImage> out;
             for (size_t c = 0; c < r.header().channels.size(); ++c) {
               RealArray<double> a = [&] { py::gil_scoped_release release; return r.ChannelImage(static_cast<int>(c), frame); }();
               out.push_back(RoiImage(std::move(a), r.header().channels[c]));
             }
             return out; },
           py::arg("frame") = 0, "Every channel's ROI image of frame `frame` (scene order), electrons above bias.")
      .def("truth", [](const RunReader& r, int frame) {
             CheckedIndex(frame, r.num_frames(), "frame");
             return OnGrid(ToNumpy(r.TruthPhase(frame)), r.header().pupil_grid, "rad", "pupil"); },
           py::arg("frame") = 0, "The truth pupil phase (rad) of frame `frame`.")
      .def("pupil", [](const RunReader& r) {
             return OnGrid(ToNumpy(r.PupilAmplitude()), r.header().pupil_grid, "1", "pupil"); },
           "The truth pupil amplitude.");

  py::class_<PokeReader>(m, "Pokes",
                         "A poke file (`nlcs acquire`, schema nlcs.pokes v1/v2) opened for reading; every poke "
                         "is checked as it is read (CRC-32, ADU range, read-back command).")
      .def(py::init([](const std::string& path) { py::gil_scoped_release release; return std::make_unique<PokeReader>(path); }),
           py::arg("path"), "Opens and checks the poke file at `path`.")
      .def_property_readonly("path", &PokeReader::path, "The file.")
      .def_property_readonly("num_planned", &PokeReader::num_planned, "Pokes planned (the flat included).")
      .def_property_readonly("num_completed", &PokeReader::num_completed, "Pokes on disk; only these are read.")
      .def_property_readonly("complete", &PokeReader::complete, "Whether every planned poke is in.")
      .def_property_readonly("pattern", [](const PokeReader& r) { return r.header().pattern; },
                             "'pushpull', 'hadamard', 'zernike' or 'replay'.")
      .def_property_readonly("amplitude", [](const PokeReader& r) { return r.header().amplitude; },
                             "m of DM surface per unit pattern value.")
      .def_property_readonly("commands", [](const PokeReader& r) { return MatrixToNumpy(r.header().commands); },
                             "Planned absolute DM commands (pokes x actuators, m of surface); row 0 the flat.")
      .def_property_readonly("patterns", [](const PokeReader& r) { return MatrixToNumpy(r.header().patterns); },
                             "Pattern coefficients (pokes x actuators); row 0 zero.")
      .def_property_readonly("scene_toml", [](const PokeReader& r) { return r.header().scene_toml; },
                             "The fully resolved scene of the acquisition.")
      .def_property_readonly("channels", [](const PokeReader& r) { return ChannelList(r.header().channels); },
                             "Per channel: name, regime, z, z_eff, S, ABCD, ROI, pitch, flux_fraction.")
      .def("channel_image", [](const PokeReader& r, int channel, int poke) {
             CheckedIndex(channel, static_cast<int>(r.header().channels.size()), "channel");
             CheckedIndex(poke, r.num_completed(), "poke");
             RealArray<double> a = [&] { py::gil_scoped_release release; return r.ChannelImage(channel, poke); }();
             return RoiImage(std::move(a), r.header().channels[channel]); },
           py::arg("channel"), py::arg("poke"), "Channel `channel`'s ROI image of poke `poke`, electrons above bias.")
      .def("applied_command", [](const PokeReader& r, int poke) {
             CheckedIndex(poke, r.num_completed(), "poke");
             return VectorToNumpy(r.AppliedCommand(poke)); },
           py::arg("poke"), "The command the DM reported for poke `poke` (m of surface per actuator).")
      .def("mean_frame", [](const PokeReader& r, int poke) {
             CheckedIndex(poke, r.num_completed(), "poke");
             std::vector<float> frame = [&] { py::gil_scoped_release release; return r.MeanFrame(poke); }();
             RealArray<float> a = Eigen::Map<const RealArray<float>>(frame.data(), r.header().detector_ny,
                                                                     r.header().detector_nx);
             return ToNumpy(std::move(a)); },
           py::arg("poke"),
           "Poke `poke`'s detector frame in ADU (float32, (ny, nx)): the stored sum over frames_per_poke, or, "
           "without full frames, the channels' ROIs on a frame at the bias level.")
      .def_property_readonly("frames_per_poke", [](const PokeReader& r) { return r.header().frames_per_poke; },
                             "Frames summed (stored) per poke.")
      .def_property_readonly("full_frames", &PokeReader::has_full_frames, "Whether whole frames are stored.")
      .def_property_readonly("integer_counts", [](const PokeReader& r) { return r.header().integer_counts; },
                             "Whether the frames are stored as integer sums (camera counts), not float32 means.")
      .def_property_readonly("source", [](const PokeReader& r) { return r.header().source; },
                             "Where the frames came from ('simulation', a camera's description, ...).");


  py::class_<PythonPokeWriter>(m, "PokeWriter",
      "A poke file (schema nlcs.pokes v2) written from Python, for a lab that drives its own DM and camera: "
      "the same journal `nlcs acquire` writes, which `nlcs calibrate`, `nlcs imat` and nlcs.Pokes read. "
      "Each append() stores one poke and leaves the file closed and valid, so a crash keeps every completed "
      "poke (PokeWriter.resume finishes it); the file is locked against other nlcs processes until complete.")
      .def(py::init([](const std::string& path, const Scene& scene, const py::handle& commands, double amplitude,
                       const py::object& patterns, const std::string& pattern, int frames_per_poke,
                       double settle_time, bool full_frames, bool integer_counts, const std::string& source,
                       bool force) {
             PokeAcquisition a;
             a.commands = MatrixArg(commands, "commands");
             if (!patterns.is_none()) {
               a.patterns = MatrixArg(patterns, "patterns", static_cast<long>(a.commands.rows()),
                                      static_cast<long>(a.commands.cols()));
             }
             if (scene.dm.enabled) {
               const int active = DeformableMirror(scene.dm, Grid::Square(8, 1.0), 2.0).num_actuators();
               if (a.commands.cols() != active) {
                 throw py::value_error(Concat("commands: ", a.commands.cols(), " columns, but the scene's DM has ",
                                              active, " active actuators (one column each)"));
               }
             }
             a.pattern = pattern;
             a.amplitude = amplitude;
             a.frames_per_poke = frames_per_poke;
             a.settle_time = settle_time;
             a.full_frames = full_frames;
             a.integer_counts = integer_counts;
             a.source = source;
             a.provenance = PythonProvenance(Concat("nlcs.PokeWriter('", path, "', ...)"));
             Scene calm = scene;
             calm.turbulence.enabled = false;  // as nlcs acquire records it: pokes are taken without turbulence
             const PokeHeader header = NewPokeHeader(calm, ScenePokeCamera(calm), a);
             if (PathExists(path) && !force) {
               throw IoError(Concat(path, ": already exists; nlcs will not overwrite it (finish it with "
                                    "nlcs.PokeWriter.resume, replace it with force=True, or choose another name)"));
             }
             const OutputTarget target{path, force, {}, "poke file"};
             CheckOutput(target);
             PokeWriter w = [&] { py::gil_scoped_release release; return PokeWriter::Create(target, header); }();
             return std::make_unique<PythonPokeWriter>(std::move(w), path, a.commands, header.detector_nx,
                                                       header.detector_ny); }),
           py::arg("path"), py::arg("scene"), py::arg("commands"), py::arg("amplitude"), py::arg("patterns") = py::none(),
           py::arg("pattern") = "custom", py::arg("frames_per_poke") = 1, py::arg("settle_time") = 0.0,
           py::arg("full_frames") = false, py::arg("integer_counts") = true, py::arg("source") = "python",
           py::arg("force") = false,
           "Creates the poke file `path` (atomically: written under a temporary name, then renamed) for `scene` "
           "(its channels, ROIs and detector: size, pitch, bias, gain, bit depth; turbulence off, as nlcs acquire "
           "records it). `commands`: float64 (pokes, actuators), m of DM surface, row 0 the flat; `amplitude`: m "
           "per unit pattern value; `patterns`: (commands - commands[0]) / amplitude unless given (then it must "
           "agree to 1e-9). `frames_per_poke`: frames summed into each stored poke; `integer_counts`: the frames "
           "are camera counts (stored as integer sums), else expected values (float32 means); `full_frames`: "
           "store whole frames beside the ROIs. An existing file is replaced only with force=True.")
      .def_static("resume", [](const std::string& path, const py::handle& commands) {
             const Eigen::MatrixXd c = MatrixArg(commands, "commands");
             int nx = 0, ny = 0;
             PokeWriter w = [&] {
               py::gil_scoped_release release;
               const PokeReader reader(path);
               nx = reader.header().detector_nx;
               ny = reader.header().detector_ny;
               return PokeWriter::Resume(path, c);
             }();
             return std::make_unique<PythonPokeWriter>(std::move(w), path, c, nx, ny); },
           py::arg("path"), py::arg("commands"),
           "Reopens the unfinished poke file `path` to append its remaining pokes; `commands` must be its plan "
           "(IoError otherwise, or if it is complete).")
      .def_property_readonly("path", &PythonPokeWriter::path, "The file.")
      .def_property_readonly("num_planned", &PythonPokeWriter::num_planned, "Pokes planned (the flat included).")
      .def_property_readonly("num_completed", &PythonPokeWriter::num_completed,
                             "Pokes stored; the next append() stores poke num_completed.")
      .def_property_readonly("complete", &PythonPokeWriter::complete, "Whether every planned poke is in.")
      .def_property_readonly("full_frames", &PythonPokeWriter::full_frames, "Whether whole frames are stored.")
      .def_property_readonly("command", [](const PythonPokeWriter& w) -> py::object {
             if (w.complete()) return py::none();
             return VectorToNumpy(w.commands().row(w.num_completed()).transpose()); },
                             "The planned DM command of the next poke (m of surface per actuator), None once complete.")
      .def_property_readonly("rois", [](const PythonPokeWriter& w) {
             py::list out;
             for (const Roi& r : w.rois()) out.append(py::make_tuple(r.x, r.y, r.size));
             return out; },
                             "Each channel's ROI on the detector as (x, y, size), scene order: what append_rois takes.")
      .def("append", [](PythonPokeWriter& w, const py::handle& frame, int num_frames, const py::object& applied,
                        const py::object& utc_time) { w.Append(frame, num_frames, applied, utc_time); },
           py::arg("frame"), py::arg("num_frames") = 1, py::arg("applied_command") = py::none(),
           py::arg("utc_time") = py::none(),
           "Stores the next poke: `frame` (ny, nx) is the SUM of `num_frames` camera frames in ADU as the camera "
           "read them (float or integer dtype; not dark-subtracted), scaled to frames_per_poke frames; the ROIs "
           "are cut from it. `applied_command`: what the DM reported (m; default the planned command); "
           "`utc_time`: ISO 8601 (default now). InvalidArgument (nothing stored) for values outside [0, max ADU] "
           "or not whole ADU with integer_counts.")
      .def("append_rois", [](PythonPokeWriter& w, const py::sequence& rois, int num_frames, const py::object& applied,
                             const py::object& utc_time) { w.AppendRois(rois, num_frames, applied, utc_time); },
           py::arg("rois"), py::arg("num_frames") = 1, py::arg("applied_command") = py::none(),
           py::arg("utc_time") = py::none(),
           "The same from the channels' ROIs alone (one (size, size) array per channel, scene order, cut at "
           "`rois`), for a journal without full frames: the file is the one append() of the whole frame writes.")
      .def("record_fault", [](PythonPokeWriter& w, int attempt, const std::string& kind, const std::string& message,
                              bool recovered) {
             if (attempt < 1) throw py::value_error(Concat("attempt = ", attempt, ": must be >= 1"));
             w.RecordFault(PokeFault{w.num_completed(), attempt, kind, message, recovered}); },
           py::arg("attempt"), py::arg("kind"), py::arg("message"), py::arg("recovered") = false,
           "Records a fault of the next poke's attempt `attempt` ('timeout', 'dropped', 'corrupted', 'dm-refused', "
           "...) in /entry/faults, kept even if a later attempt succeeds.");

  m.def("compress_pokes", [](const std::string& path) {
          const PokeCompression c = [&] { py::gil_scoped_release release; return CompressPokeFile(path); }();
          return py::make_tuple(c.compressed, c.bytes_before, c.bytes_after); },
        py::arg("path"),
        "Rewrites the complete poke file `path` compressed, as nlcs acquire does once the last poke is in "
        "(atomically; the frames are checked against their CRC-32 first). Returns (compressed, bytes_before, "
        "bytes_after); compressed is False for a file that already was.");

  py::class_<ImatRecord>(m, "InteractionMatrices",
                         "Interaction and control matrices (`nlcs imat`, schema nlcs.imat): per measurement "
                         "space ('phase', 'intensity') the matrix, its SVD and the control matrix.")
      .def_property_readonly("phase", [](const ImatRecord& r) -> py::object {
            return r.phase ? py::object(InteractionDict(*r.phase)) : py::object(py::none()); },
                             "The phase-space matrices as a dict (matrix: measurements x actuators, rad per m; "
                             "control: actuators x measurements; singular_values, modes, condition_number, "
                             "regularization, ...), or None.")
      .def_property_readonly("intensity", [](const ImatRecord& r) -> py::object {
            return r.intensity ? py::object(InteractionDict(*r.intensity)) : py::object(py::none()); },
                             "The intensity-space matrices as a dict, or None.")
      .def_readonly("pattern", &ImatRecord::pattern, "Poke pattern.")
      .def_readonly("amplitude", &ImatRecord::amplitude, "m of surface per unit pattern value.")
      .def_readonly("num_pokes", &ImatRecord::num_pokes, "Pokes, the flat included.")
      .def_readonly("num_actuators", &ImatRecord::num_actuators, "Active actuators.")
      .def_readonly("grid", &ImatRecord::grid, "The retrieval grid.")
      .def_property_readonly("pupil_mask", [](const ImatRecord& r) {
            return OnGrid(ToNumpy(r.pupil_mask), r.grid, "1", "pupil"); },
                             "1 at a phase measurement sample (row-major order of the measurement vector).")
      .def_readonly("seconds", &ImatRecord::seconds, "Wall time of the measurement, s.")
      .def_readonly("warnings", &ImatRecord::warnings, "The flat poke's plane warnings.")
      .def("write", [](const ImatRecord& r, const std::string& path, bool force) {
             const OutputTarget target{path, force, {r.input_path}, "interaction matrices"};
             CheckOutput(target);
             py::gil_scoped_release release;
             WriteImat(target, r); },
           py::arg("path"), py::arg("force") = false,
           "Writes the file `nlcs imat` writes, atomically; an existing file only with force=True.");

  m.def("read_result", [](const std::string& path) { py::gil_scoped_release release; return ReadResult(path); },
        py::arg("path"), "Reads and checks a result file (`nlcs retrieve`'s, or Result.write's) as an nlcs.Result.");

  m.def("read_imat", [](const std::string& path) { py::gil_scoped_release release; return ReadImat(path); },
        py::arg("path"), "Reads and checks an interaction-matrix file (nlcs.InteractionMatrices).");

  m.def("interaction_matrices", [](const Scene& scene, const std::string& pokes_path, const std::string& space,
                                   const py::object& threshold, const py::object& modes, const py::object& tikhonov,
                                   int poke_iterations, const std::string& poke_algorithm, bool allow_incomplete,
                                   bool force, const py::object& progress) {
          ImatOptions o;
          if (space == "phase") {
            o.intensity = false;
          } else if (space == "intensity") {
            o.phase = false;
          } else if (space != "both") {
            throw py::value_error(Concat("space = '", space, "': must be 'phase', 'intensity' or 'both'"));
          }
          o.regularization = Regularization(threshold, modes, tikhonov);
          o.poke_iterations = poke_iterations;
          o.poke_algorithm = poke_algorithm;
          o.Validate();
          const Provenance provenance = PythonProvenance(Concat("nlcs.interaction_matrices(scene, '", pokes_path, "')"));
          return RunWithProgress(progress, [&](const ProgressSink& sink) {
            o.progress = sink;
            const PokeReader reader(pokes_path);
            CheckResources(EstimateInteractionMatrices(scene, reader.num_completed(), reader.header().num_actuators, o),
                           "the interaction matrices", "", force);
            const PokeFileSource pokes(reader, allow_incomplete);
            ImatRecord record = MeasureInteractionMatrices(pokes, scene, o);
            record.input_path = pokes_path;
            record.provenance = provenance;
            return record;
          }); },
        py::arg("scene"), py::arg("pokes"), py::arg("space") = "both", py::arg("threshold") = py::none(),
        py::arg("modes") = py::none(), py::arg("tikhonov") = py::none(), py::arg("poke_iterations") = 0,
        py::arg("poke_algorithm") = "", py::arg("allow_incomplete") = false, py::arg("force") = false,
        py::arg("progress") = py::none(),
        "`nlcs imat`: the interaction matrices of the poke file `pokes` taken with `scene`, inverted by a "
        "relative singular-value threshold (default 0.01), a mode count or Tikhonov alpha / s_max (give "
        "one). `progress(nlcs.Progress)` hears each poke; Ctrl-C stops the call. force=True measures "
        "even where the memory estimate exceeds the machine's. Returns nlcs.InteractionMatrices (.write(path)).");

  m.def("calibrate", [](const std::string& scene_path, const std::string& pokes_path, const std::string& output,
                        const std::string& report, const py::object& overrides, int max_pokes, int global_evaluations,
                        int local_evaluations, bool fit_pixel_scale, bool fit_rotation, bool fit_registration,
                        bool fit_focal_length, int threads, std::uint64_t seed, bool allow_incomplete, bool force,
                        const py::object& progress) {
          CalibrateRequest request;
          request.scene_path = scene_path;
          request.pokes_path = pokes_path;
          request.output_path = output;
          request.report_path = report;
          if (!overrides.is_none()) {
            for (const py::handle& o : overrides) request.overrides.push_back(o.cast<std::string>());
          }
          CalibrationFitOptions& fit = request.fit;
          fit.max_pokes = max_pokes;
          fit.global_evaluations = global_evaluations;
          fit.local_evaluations = local_evaluations;
          fit.fit_pixel_scale = fit_pixel_scale;
          fit.fit_rotation = fit_rotation;
          fit.fit_registration = fit_registration;
          fit.fit_focal_length = fit_focal_length;
          fit.threads = threads;
          fit.seed = seed;
          fit.Validate();
          request.allow_incomplete = allow_incomplete;
          request.force = force;
          request.provenance = PythonProvenance(Concat("nlcs.calibrate('", scene_path, "', '", pokes_path, "')"));
          // The fit stops within the model evaluation whose report raises (calib/fit.h).
          const CalibrateOutcome outcome = RunWithProgress(progress, [&](const ProgressSink& sink) {
            request.fit.progress = sink;
            return Calibrate(request);
          });
          py::dict d;
          py::dict parameters;
          for (const FitParameter& p : outcome.summary.parameters) {
            py::dict q;
            q["unit"] = p.unit;
            q["nominal"] = p.nominal;
            q["value"] = p.value;
            q["sigma"] = p.sigma;
            q["fitted"] = p.fitted;
            q["at_bound"] = p.at_bound;
            parameters[py::str(p.name)] = q;
          }
          d["parameters"] = parameters;
          d["initial_reduced_chi2"] = outcome.summary.initial_reduced_chi2;
          d["reduced_chi2"] = outcome.summary.reduced_chi2;
          d["termination"] = outcome.summary.termination;
          d["seconds"] = outcome.summary.seconds;
          d["scene"] = outcome.summary.calibrated;
          d["report"] = outcome.report;
          d["report_path"] = outcome.report_path;
          return d; },
        py::arg("scene"), py::arg("pokes"), py::arg("output"), py::arg("report") = "", py::arg("overrides") = py::none(),
        py::arg("max_pokes") = 4, py::arg("global_evaluations") = 300, py::arg("local_evaluations") = 2000,
        py::arg("fit_pixel_scale") = false, py::arg("fit_rotation") = true, py::arg("fit_registration") = true,
        py::arg("fit_focal_length") = true, py::arg("threads") = 2, py::arg("seed") = 1,
        py::arg("allow_incomplete") = false, py::arg("force") = false, py::arg("progress") = py::none(),
        "`nlcs calibrate SCENE POKES -o OUTPUT`: fits plane offsets, focal length, centre shifts, rotations, "
        "fluxes and DM registration to the pokes; writes the calibrated scene to `output` and the report "
        "beside it (or to `report`). `progress(nlcs.Progress)` hears each model evaluation; Ctrl-C (or an "
        "exception from `progress`) stops the fit within the evaluation it comes in (NLopt is force-stopped), "
        "nothing is written, and the exception's note names the last report. Returns a dict: parameters {name: {unit, nominal, value, sigma, fitted, at_bound}}, "
        "initial_reduced_chi2, reduced_chi2, termination, seconds, scene (the calibrated nlcs.Scene), "
        "report, report_path.");
}

}  // namespace nlcs::python
