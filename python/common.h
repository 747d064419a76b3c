// What the parts of the Python module share: arrays in and out, sampled
// images, the progress callback, provenance. Only python/ includes it.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "core/progress.h"
#include "io/dataset.h"
#include "optics/grid.h"

namespace nlcs::python {
namespace py = pybind11;

// A 2-D array that knows its sampling (STYLE.md habit 3): `data` (NumPy,
// row = y), the pitch (dx, dy) in m and the origin, the (column, row) index
// of the sample at coordinate (0, 0), so x_j = (j - origin_x) dx.
struct SampledImage {
  py::array data;
  double dx = 0.0, dy = 0.0;
  double origin_x = 0.0, origin_y = 0.0;
  std::string units;  // "rad", "e-", "ADU", "1"
  std::string plane;  // "pupil", "detector", a channel's name
};

// A RealArray handed to NumPy without a copy (the array moves into a capsule
// that the NumPy array owns).
template <typename T>
py::array_t<T> ToNumpy(RealArray<T>&& a) {
  auto* owned = new RealArray<T>(std::move(a));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<RealArray<T>*>(p); });
  return py::array_t<T>({owned->rows(), owned->cols()}, owned->data(), free_when_done);
}
template <typename T>
py::array_t<T> ToNumpy(const RealArray<T>& a) {
  return ToNumpy(RealArray<T>(a));
}
// A vector moved into NumPy (1-D).
template <typename T>
py::array_t<T> ToNumpy(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>({static_cast<py::ssize_t>(owned->size())}, owned->data(), free_when_done);
}
// A row-major (C order) copy of an Eigen matrix or vector.
py::array_t<double> MatrixToNumpy(const Eigen::MatrixXd& m);
py::array_t<double> VectorToNumpy(const Eigen::VectorXd& v);

// An image on a centred grid (optics/grid.h: origin at (nx/2, ny/2)).
SampledImage OnGrid(py::array data, const Grid& grid, std::string units, std::string plane);

// The array `obj` if it is a NumPy array of float64 or float32, C-contiguous,
// 2-D (and rows x cols when given, > 0); else ValueError in one line:
// "<what>: expected a C-contiguous float64 or float32 2-D array ..., got ...".
py::array CheckImageArray(const py::handle& obj, const std::string& what, long rows = -1, long cols = -1);
bool IsFloat32(const py::array& a);
// An array's shape as Python prints it: "(3, 4)", "(5,)".
std::string ShapeText(const py::array& a);
// A checked array (or SampledImage) as a RealArray<double>: the library's
// images own their data, so this is the one copy (float32 widened exactly).
RealArray<double> ToRealArray(const py::handle& obj, const std::string& what, long rows = -1, long cols = -1);

// A Python callable made into the library's progress sink (core/progress.h).
// Each report takes the GIL, checks for a pending signal (Ctrl-C) and calls
// `callback(progress)`. An exception from either (KeyboardInterrupt, or the
// callback's own) stops the library's work by propagating out of the sink
// as py::error_already_set on the thread that made the call; the library
// lets it through, or, where it reports from inside a C library's callback
// (the calibration fit's NLopt objective), stops that library and rethrows
// it once out (calib/fit.cc). On another thread it is kept (the callback is
// not called again) and raised at the call's thread's next report.
class ProgressCallback {
 public:
  explicit ProgressCallback(py::object callback);
  ProgressSink Sink() const;
  // Adds to `e`, the exception that ended the call, a note (PEP 678) naming
  // the last report the library made, heard by the callback or not: "nlcs:
  // stopped at 'calibrate: global' 3/300" (a progress report is made per
  // unit of work, so this says how far the work went before it stopped).
  void NoteStop(py::error_already_set& e) const;

 private:
  struct State;
  std::shared_ptr<State> state_;
};
// The sink of `callback` (None: a sink that only checks for Ctrl-C), what
// every long call installs.
ProgressSink SinkFor(const py::object& callback);

// Runs `work` with the GIL released and the sink of `callback` given to it;
// an exception from the sink leaves with ProgressCallback::NoteStop's note.
template <typename Work>
auto RunWithProgress(const py::object& callback, Work&& work) {
  const ProgressCallback progress(callback);
  try {
    const ProgressSink sink = progress.Sink();
    py::gil_scoped_release release;
    return work(sink);
  } catch (py::error_already_set& e) {
    progress.NoteStop(e);
    throw;
  }
}

// Provenance of a file written from Python: nlcs's version and commit, the
// call ("python: nlcs.simulate_to_file(...)"), the time.
Provenance PythonProvenance(const std::string& call);

// The parts of the module, each defining its names in `m`.
void DefineScene(py::module_& m);
void DefineRuns(py::module_& m);
void DefineFiles(py::module_& m);

}  // namespace nlcs::python
