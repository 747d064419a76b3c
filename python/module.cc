// `import nlcs`: the Python module over the C++ library (pybind11). This
// file: the module itself, its exceptions, the sampled image and grid
// types, the progress callback, and scenes with their design report. The
// simulator, retrieval and real-time path are in runs.cc; files,
// interaction matrices and calibration in files.cc. Every call goes to the
// same library functions the CLI (tools/*_command.cc) calls.
#include <Python.h>

#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

#include "core/error.h"
#include "design/report.h"
#include "optics/abcd.h"
#include "optics/fft.h"
#include "python/common.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "tools/version.h"

namespace nlcs::python {

// ------------------------------------------------------------------ arrays

py::array_t<double> MatrixToNumpy(const Eigen::MatrixXd& m) {
  RealArray<double> a = m.array();  // row-major copy
  return ToNumpy(std::move(a));
}

py::array_t<double> VectorToNumpy(const Eigen::VectorXd& v) {
  return ToNumpy(std::vector<double>(v.data(), v.data() + v.size()));
}

SampledImage OnGrid(py::array data, const Grid& grid, std::string units, std::string plane) {
  return {std::move(data), grid.dx, grid.dy, static_cast<double>(grid.nx / 2), static_cast<double>(grid.ny / 2),
          std::move(units), std::move(plane)};
}

bool IsFloat32(const py::array& a) { return a.dtype().is(py::dtype::of<float>()); }

std::string ShapeText(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) text += (d ? ", " : "") + std::to_string(a.shape(d));
  return text + (a.ndim() == 1 ? ",)" : ")");
}

py::array CheckImageArray(const py::handle& obj, const std::string& what, long rows, long cols) {
  py::handle source = obj;
  if (py::isinstance<SampledImage>(obj)) source = obj.cast<SampledImage&>().data;
  const std::string wanted = rows > 0 ? Concat("a C-contiguous float64 or float32 array of shape (", rows, ", ", cols, ")")
                                      : std::string("a C-contiguous float64 or float32 2-D array");
  if (!py::isinstance<py::array>(source)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a ", std::string(py::str(source.get_type().attr("__name__")))));
  }
  py::array a = py::reinterpret_borrow<py::array>(source);
  const bool dtype_ok = a.dtype().is(py::dtype::of<double>()) || IsFloat32(a);
  if (!dtype_ok) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got dtype ", std::string(py::str(a.dtype())),
                                 "; convert it with .astype(numpy.float64)"));
  }
  if (a.ndim() != 2 || (rows > 0 && (a.shape(0) != rows || a.shape(1) != cols))) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got shape ", ShapeText(a)));
  }
  if (!(a.flags() & py::array::c_style)) {
    throw py::value_error(Concat(what, ": expected ", wanted, ", got a non-contiguous array (a slice or a "
                                 "transpose); pass numpy.ascontiguousarray(...)"));
  }
  return a;
}

RealArray<double> ToRealArray(const py::handle& obj, const std::string& what, long rows, long cols) {
  const py::array a = CheckImageArray(obj, what, rows, cols);
  const Eigen::Index r = a.shape(0), c = a.shape(1);
  if (IsFloat32(a)) {
    return Eigen::Map<const RealArray<float>>(static_cast<const float*>(a.data()), r, c).cast<double>();
  }
  return Eigen::Map<const RealArray<double>>(static_cast<const double*>(a.data()), r, c);
}

// ------------------------------------------------------------------ progress

struct ProgressCallback::State {
  py::object callback;  // None: only Ctrl-C is checked
  std::thread::id caller = std::this_thread::get_id();
  std::mutex mutex;
  // The exception that stops the call: raised (again) at every report where
  // it may be thrown, so that the call stops even if the library goes on
  // after the first; the callback is not called once it is set.
  std::unique_ptr<py::error_already_set> stop_error;
  Progress last;  // the last report, for NoteStop
  bool reported = false;
  ~State() {
    py::gil_scoped_acquire gil;
    stop_error.reset();
    callback = py::object();
  }
};

ProgressCallback::ProgressCallback(py::object callback) : state_(std::make_shared<State>()) {
  state_->callback = std::move(callback);
}

ProgressSink ProgressCallback::Sink() const {
  std::shared_ptr<State> state = state_;
  return [state](const Progress& p) {
    py::gil_scoped_acquire gil;
    const bool may_throw = std::this_thread::get_id() == state->caller;
    std::lock_guard<std::mutex> lock(state->mutex);
    state->last = p;
    state->reported = true;
    if (!state->stop_error) {
      try {
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
        if (!state->callback.is_none()) state->callback(p);
      } catch (py::error_already_set& e) {
        state->stop_error = std::make_unique<py::error_already_set>(std::move(e));
      }
    }
    if (state->stop_error && may_throw) throw py::error_already_set(*state->stop_error);
  };
}

void ProgressCallback::NoteStop(py::error_already_set& e) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  if (!state_->reported || !py::hasattr(e.value(), "add_note")) return;  // add_note: Python >= 3.11
  const Progress& p = state_->last;
  e.value().attr("add_note")(Concat("nlcs: stopped at '", p.stage, "' ", p.done, "/", p.total));
}

ProgressSink SinkFor(const py::object& callback) { return ProgressCallback(callback).Sink(); }

Provenance PythonProvenance(const std::string& call) { return {kVersion, kGitCommit, "python: " + call, UtcNow(), {}}; }

// ------------------------------------------------------------------ scenes

namespace {

// A Python value as the TOML value of a --set override.
std::string TomlValue(const py::handle& v) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return std::string(py::str(v));
  if (py::isinstance<py::float_>(v)) {
    std::ostringstream o;
    o.precision(17);
    o << v.cast<double>();
    std::string text = o.str();
    if (text.find_first_of(".eEn") == std::string::npos) text += ".0";  // a TOML float
    return text;
  }
  if (py::isinstance<py::str>(v)) {
    std::string text = "\"";
    for (char c : v.cast<std::string>()) {
      if (c == '"' || c == '\\') text += '\\';
      text += c;
    }
    return text + "\"";
  }
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    std::string text = "[";
    bool first = true;
    for (const py::handle& item : v) {
      text += (first ? "" : ", ") + TomlValue(item);
      first = false;
    }
    return text + "]";
  }
  throw py::type_error(Concat("overrides: a value of type ", std::string(py::str(v.get_type().attr("__name__"))),
                              "; give a bool, int, float, str or list"));
}

// {"lens.focal_length": "500 mm", ...} or ["lens.focal_length=\"500 mm\"", ...] -> --set strings.
std::vector<std::string> Overrides(const py::object& overrides) {
  std::vector<std::string> out;
  if (overrides.is_none()) return out;
  if (py::isinstance<py::dict>(overrides)) {
    for (const auto& [key, value] : overrides.cast<py::dict>()) {
      out.push_back(py::str(key).cast<std::string>() + "=" + TomlValue(value));
    }
    return out;
  }
  for (const py::handle& item : overrides) out.push_back(py::str(item).cast<std::string>());
  return out;
}

RoiRule ParseRoiRule(const std::string& rule) {
  if (rule == "must-fit") return RoiRule::kMustFit;
  if (rule == "report") return RoiRule::kReport;
  throw py::value_error(Concat("rois = '", rule, "': must be 'must-fit' or 'report'"));
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The channels as a table: a dict of columns, one entry per channel.
py::dict ChannelTable(const Scene& scene) {
  const SensorLayout layout = DeriveLayout(scene);
  const size_t n = layout.channels.size();
  py::list names, regimes, kinds;
  std::vector<double> z(n), physical(n), z_eff(n), s(n), nf(n), flux(n), fraunhofer(n), beam(n);
  RealArray<double> abcd(static_cast<Eigen::Index>(n), 4);
  RealArray<std::int64_t> roi(static_cast<Eigen::Index>(n), 3);
  for (size_t c = 0; c < n; ++c) {
    const ChannelLayout& ch = layout.channels[c];
    names.append(ch.name);
    regimes.append(RegimeName(ch.optics.regime));
    kinds.append(ch.kind == ChannelKind::kFocal ? "focal" : "fresnel");
    z[c] = ch.reduced_length;
    physical[c] = ch.physical_length;
    z_eff[c] = ch.optics.z_eff.value_or(kNaN);
    s[c] = ch.optics.scale.value_or(kNaN);
    nf[c] = ch.optics.fresnel_number;
    flux[c] = ch.flux_fraction;
    fraunhofer[c] = ch.optics.fraunhofer_distance;
    beam[c] = ch.optics.beam_diameter;
    const Abcd& m = ch.optics.matrix;
    abcd.row(static_cast<Eigen::Index>(c)) << m.a, m.b, m.c, m.d;
    roi.row(static_cast<Eigen::Index>(c)) << ch.roi.x, ch.roi.y, ch.roi.size;
  }
  py::dict t;
  t["name"] = names;
  t["kind"] = kinds;
  t["z"] = ToNumpy(std::move(z));
  t["physical_length"] = ToNumpy(std::move(physical));
  t["z_eff"] = ToNumpy(std::move(z_eff));
  t["S"] = ToNumpy(std::move(s));
  t["regime"] = regimes;
  t["N_F"] = ToNumpy(std::move(nf));
  t["ABCD"] = ToNumpy(std::move(abcd)).attr("reshape")(static_cast<py::ssize_t>(n), 2, 2);
  t["fraunhofer_distance"] = ToNumpy(std::move(fraunhofer));
  t["beam_diameter"] = ToNumpy(std::move(beam));
  t["ROI"] = ToNumpy(std::move(roi));
  t["flux_fraction"] = ToNumpy(std::move(flux));
  return t;
}

// Error classes: Python exception -> the C++ class it stands for.
struct Exceptions {
  py::object error, internal, input, usage, invalid, scene, io, hardware, layout;
};
Exceptions& PythonErrors() {
  static Exceptions e;
  return e;
}

py::object NewException(py::module_& m, const char* name, py::object bases, const char* doc) {
  PyObject* type = PyErr_NewExceptionWithDoc(Concat("nlcs.", name).c_str(), doc, bases.ptr(), nullptr);
  if (!type) throw py::error_already_set();
  py::object t = py::reinterpret_steal<py::object>(type);
  m.attr(name) = t;
  return t;
}

void DefineExceptions(py::module_& m) {
  Exceptions& e = PythonErrors();
  const py::object value_error = py::reinterpret_borrow<py::object>(PyExc_ValueError);
  e.error = NewException(m, "Error", py::reinterpret_borrow<py::object>(PyExc_RuntimeError),
                         "Base of every error nlcs raises on purpose (C++ nlcs::Error).");
  e.internal = NewException(m, "InternalError", e.error,
                            "An nlcs invariant failed: a bug in nlcs (the message names file:line), never the "
                            "user's fault.");
  e.input = NewException(m, "InputError", py::make_tuple(e.error, value_error),
                         "The user's input is wrong; the message says what, where and what to do.");
  e.usage = NewException(m, "UsageError", e.input, "A call's arguments are wrong (C++ nlcs::UsageError).");
  e.invalid = NewException(m, "InvalidArgument", e.input,
                           "A value breaks the contract of the function it reached (named in the message).");
  e.scene = NewException(m, "SceneError", e.input,
                         "A scene file (or an override) is malformed; the message names file:line:column.");
  e.io = NewException(m, "IoError", e.input,
                      "A file could not be read or written, or lacks what nlcs needs; names the path (and the "
                      "HDF5 path inside it).");
  e.hardware = NewException(m, "HardwareError", e.input, "A camera or deformable mirror gave a bad reply or none.");
  e.layout = NewException(m, "LayoutError", py::make_tuple(e.error, value_error),
                          "Impossible sensor geometry (a plane at focus, a path ending in glass, ...).");
  py::register_exception_translator([](std::exception_ptr p) {
    if (!p) return;
    const Exceptions& x = PythonErrors();
    auto raise = [](const py::object& type, const std::exception& err) { PyErr_SetString(type.ptr(), err.what()); };
    try {
      std::rethrow_exception(p);
    } catch (const UsageError& err) {
      raise(x.usage, err);
    } catch (const InvalidArgument& err) {
      raise(x.invalid, err);
    } catch (const SceneError& err) {
      raise(x.scene, err);
    } catch (const IoError& err) {
      raise(x.io, err);
    } catch (const HardwareError& err) {
      raise(x.hardware, err);
    } catch (const InputError& err) {
      raise(x.input, err);
    } catch (const LayoutError& err) {
      raise(x.layout, err);
    } catch (const InternalError& err) {
      raise(x.internal, err);
    } catch (const Error& err) {
      raise(x.error, err);
    }
  });
}

std::string ImageRepr(const SampledImage& s) {
  std::string shape = "(";
  for (py::ssize_t d = 0; d < s.data.ndim(); ++d) shape += (d ? ", " : "") + std::to_string(s.data.shape(d));
  return Concat("nlcs.Image(", s.plane, ", shape ", shape, "), ", std::string(py::str(s.data.dtype())), ", pitch ",
                s.dx * 1e6, " x ", s.dy * 1e6, " um, ", s.units, ")");
}

py::array_t<double> Coordinates(int n, double origin, double pitch) {
  std::vector<double> v(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) v[j] = (j - origin) * pitch;
  return ToNumpy(std::move(v));
}

}  // namespace

void DefineScene(py::module_& m) {
  py::class_<SampledImage>(m, "Image",
                           "A 2-D array with its sampling: `data` (NumPy, row = y, column = x), `pitch` "
                           "(dx, dy) in m and `origin`, the (column, row) index of coordinate (0, 0), so "
                           "x[j] = (j - origin[0]) * dx. np.asarray(image) gives `data` without a copy.")
      .def_readonly("data", &SampledImage::data, "The samples (NumPy array, C order, row = y).")
      .def_property_readonly("pitch", [](const SampledImage& s) { return py::make_tuple(s.dx, s.dy); },
                             "(dx, dy): sample spacing in m.")
      .def_property_readonly("origin", [](const SampledImage& s) { return py::make_tuple(s.origin_x, s.origin_y); },
                             "(column, row) index of the sample at coordinate (0, 0).")
      .def_readonly("units", &SampledImage::units, "Units of the values: 'rad', 'e-', 'ADU' or '1'.")
      .def_readonly("plane", &SampledImage::plane, "Where the image lives: 'pupil', 'detector' or a channel's name.")
      .def_property_readonly("shape", [](const SampledImage& s) { return s.data.attr("shape"); }, "(rows, columns).")
      .def_property_readonly("x", [](const SampledImage& s) {
            return Coordinates(static_cast<int>(s.data.shape(1)), s.origin_x, s.dx); },
                             "Sample coordinates along x (columns), m.")
      .def_property_readonly("y", [](const SampledImage& s) {
            return Coordinates(static_cast<int>(s.data.shape(0)), s.origin_y, s.dy); },
                             "Sample coordinates along y (rows), m.")
      .def_property_readonly("extent", [](const SampledImage& s) {
            const double nx = static_cast<double>(s.data.shape(1)), ny = static_cast<double>(s.data.shape(0));
            return py::make_tuple((-s.origin_x - 0.5) * s.dx, (nx - s.origin_x - 0.5) * s.dx,
                                  (-s.origin_y - 0.5) * s.dy, (ny - s.origin_y - 0.5) * s.dy); },
                             "(left, right, bottom, top) of the outer sample edges in m, for "
                             "matplotlib's imshow(..., origin='lower', extent=...).")
      .def("__array__", [](const SampledImage& s, py::object dtype) {
            return dtype.is_none() ? py::object(s.data) : s.data.attr("astype")(dtype); },
           py::arg("dtype") = py::none(), "The samples as a NumPy array (no copy without a dtype).")
      .def("__repr__", &ImageRepr);

  py::class_<Grid>(m, "Grid", "A centred sampling grid: nx x ny samples at pitch dx, dy (m), the origin at "
                              "index (nx/2, ny/2) (integer division).")
      .def_readonly("nx", &Grid::nx, "Samples along x (columns).")
      .def_readonly("ny", &Grid::ny, "Samples along y (rows).")
      .def_readonly("dx", &Grid::dx, "Pitch along x, m.")
      .def_readonly("dy", &Grid::dy, "Pitch along y, m.")
      .def_property_readonly("x", [](const Grid& g) { return Coordinates(g.nx, g.nx / 2, g.dx); },
                             "Sample coordinates along x, m.")
      .def_property_readonly("y", [](const Grid& g) { return Coordinates(g.ny, g.ny / 2, g.dy); },
                             "Sample coordinates along y, m.")
      .def("__repr__", [](const Grid& g) { return "nlcs.Grid(" + g.Describe() + ")"; });

  py::class_<Progress>(m, "Progress", "One progress report of a long call: what is counted (`stage`), units "
                                      "`done` of `total` (0 = not known), and a short `detail`.")
      .def_readonly("stage", &Progress::stage, "What is being counted, e.g. 'retrieve: lbfgs stage 2/4'.")
      .def_readonly("done", &Progress::done, "Units finished.")
      .def_readonly("total", &Progress::total, "Units in the stage; 0 = not known in advance.")
      .def_readonly("detail", &Progress::detail, "One short phrase, e.g. 'best cost 0.0123'.")
      .def("__repr__", [](const Progress& p) {
        return Concat("nlcs.Progress('", p.stage, "', ", p.done, "/", p.total, p.detail.empty() ? "" : ", ", p.detail, ")");
      });

  py::class_<Scene>(m, "Scene",
                    "A validated scene (SI units): the sensor, its source, telescope, turbulence, DM, "
                    "detector and retrieval settings. Load one with Scene.load(path).")
      .def_static("load", [](const std::string& path, const py::object& overrides, const std::string& rois) {
            const std::vector<std::string> sets = Overrides(overrides);
            const RoiRule rule = ParseRoiRule(rois);
            py::gil_scoped_release release;
            return LoadScene(path, sets, rule); },
                  py::arg("path"), py::arg("overrides") = py::none(), py::arg("rois") = "must-fit",
                  "Loads a scene file (TOML, includes resolved) with `overrides` applied last, as `nlcs "
                  "--set` does: a dict {'lens.focal_length': '500 mm', 'turbulence.seed': 7} (values as "
                  "TOML: str, int, float, bool, list) or a list of 'key=value' strings. rois='report' "
                  "accepts ROIs that leave the chip or overlap (as `nlcs design`). Raises SceneError "
                  "naming file:line:column.")
      .def_static("from_toml", [](const std::string& text, const std::string& origin, const py::object& overrides) {
            return ParseSceneText(text, origin, Overrides(overrides)); },
                  py::arg("text"), py::arg("origin") = "<string>", py::arg("overrides") = py::none(),
                  "Parses scene text held in memory (no includes); `origin` names it in messages.")
      .def("to_toml", &SceneToToml,
           "The fully resolved scene as TOML, every value in SI with its unit; Scene.from_toml gives it back.")
      .def_property_readonly("name", [](const Scene& s) { return s.name; }, "The scene's name.")
      .def_property_readonly("wavelength", [](const Scene& s) { return s.source.wavelength; }, "Source wavelength, m.")
      .def_property_readonly("pixel_pitch", [](const Scene& s) { return s.detector.pixel_pitch; },
                             "Detector pixel pitch, m.")
      .def_property_readonly("beam_diameter", [](const Scene& s) { return s.relay.beam_diameter; },
                             "Collimated beam diameter at the sensor (the retrieval's pupil), m.")
      .def("channels", &ChannelTable,
           "The derived channels as a table: a dict of columns (one entry per channel) 'name', 'kind', "
           "'z' (reduced length, m), 'physical_length' (m), 'z_eff' (m, NaN at focus), 'S' (NaN at "
           "focus), 'regime', 'N_F' (Fresnel number), 'ABCD' (n x 2 x 2; B in m, C in 1/m), "
           "'fraunhofer_distance' (B, m), 'beam_diameter' (on the detector, m), 'ROI' (n x 3: x, y, "
           "size in pixels) and 'flux_fraction'. pandas.DataFrame(scene.channels()) shows it.")
      .def("design_report", [](const Scene& s, const std::string& format) {
            const DesignReport report = MakeDesignReport(s);
            if (format == "table") return DesignTable(s, report);
            if (format == "json") return DesignJson(s, report);
            if (format == "svg") return DesignSvg(s, report);
            throw py::value_error(Concat("format = '", format, "': must be 'table', 'json' or 'svg'")); },
           py::arg("format") = "table",
           "The design report of `nlcs design`: the channel table with warnings ('table'), the same as "
           "JSON ('json') or a to-scale SVG drawing ('svg'), as text.")
      .def("design_warnings", [](const Scene& s) { return MakeDesignReport(s).warnings; },
           "The design report's warnings, one sentence each.")
      .def("__eq__", [](const Scene& a, const Scene& b) { return a == b; })
      .def("__repr__", [](const Scene& s) {
        return Concat("nlcs.Scene('", s.name, "', ", DeriveLayout(s).channels.size(), " channels)");
      });
}

}  // namespace nlcs::python

PYBIND11_MODULE(nlcs, m) {
  m.doc() =
      "nlcs: multi-plane nonlinear curvature wavefront sensing in a convergent beam, over the same C++ "
      "library as the `nlcs` command. SI units throughout (m, rad); images are nlcs.Image (NumPy data "
      "with pitch and origin); errors are nlcs.Error subclasses carrying the library's one-line message.";
  m.attr("__version__") = nlcs::kVersion;
  m.attr("git_commit") = nlcs::kGitCommit;
  // Timed FFT plans from the store the nlcs command opens (optics/fft.h), so
  // that a computation gives the CLI's bits: without it this process times
  // its own plans, whose other codelets round differently. Nothing is
  // written until a timed plan needs the store.
  nlcs::SetFftWisdomStore(nlcs::DefaultFftWisdomStore());
  m.def("set_fft_wisdom_store", [](const std::string& folder) { nlcs::SetFftWisdomStore(folder); },
        pybind11::arg("folder"),
        "Opens `folder` as the FFTW wisdom store (optics/fft.h) for the timed FFT plans made after this call; '' "
        "closes it (plans are then timed in this process, and their last bits may differ from run to run). "
        "At import the module opens the store the nlcs command uses: $NLCS_FFTW_WISDOM when set, else "
        "fftw-wisdom-HOST in $XDG_CACHE_HOME/nlcs or ~/.cache/nlcs; the same store gives the CLI's bits.");
  m.def("fft_wisdom_store", [] { return nlcs::GetFftWisdomStore(); },
        "The FFTW wisdom store's folder ('' when none is open).");
  nlcs::python::DefineExceptions(m);
  nlcs::python::DefineScene(m);
  nlcs::python::DefineRuns(m);
  nlcs::python::DefineFiles(m);
}
