// nlcs.Simulator / nlcs.simulate (sim/system.h, pipeline/simulate.h), the
// retrieval (pipeline/retrieve.h: nlcs.retrieve, nlcs.retrieve_dataset ->
// nlcs.Result) and the real-time reconstructor (retrieval/realtime.h via
// sensor/sensor.h: nlcs.Realtime).
#include <mutex>
#include <random>

#include "core/error.h"
#include "io/result.h"
#include "pipeline/retrieve.h"
#include "pipeline/simulate.h"
#include "python/common.h"
#include "scene/detector.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

namespace nlcs::python {
namespace {

// A read-only NumPy view of an array that `owner` (a Python object) keeps alive.
template <typename T>
py::array View(const RealArray<T>& a, const py::handle& owner) {
  py::array_t<T> v({a.rows(), a.cols()}, a.data(), owner);
  v.attr("setflags")(py::arg("write") = false);
  return v;
}

// ------------------------------------------------------------------ simulator

struct Frame {
  int index = 0;
  SampledImage detector;               // ADU: uint16 (noisy) or float32 (noiseless)
  std::vector<SampledImage> channels;  // ROI images, electrons above bias
  SampledImage truth;                  // pupil phase, rad
};

class Simulator {
 public:
  Simulator(const Scene& scene, int frames) : sim_(scene, frames), noise_(scene.simulation.noise_seed) {}
  const SystemSimulator& sim() const { return sim_; }

  // Frame k with the next noise draws: frames 0, 1, ... in order give what
  // `nlcs simulate` writes (SimulateToFile draws them so).
  Frame Next(int k, bool noiseless) {
    if (k < 0 || k >= sim_.num_frames()) {
      throw InvalidArgument(Concat("frame ", k, ": the simulator was prepared for frames 0..", sim_.num_frames() - 1,
                                   " (Simulator(scene, frames=N))"));
    }
    SimulatedFrame f = [&] {
      py::gil_scoped_release release;
      return sim_.Frame(k, noiseless, noise_);
    }();
    const Scene& scene = sim_.scene();
    const DetectorConfig& det = scene.detector;
    Frame out;
    out.index = k;
    // The ROIs as the dataset stores them (float, RunWriter::Append) and
    // RunReader::ChannelImage reads them back: electrons above bias.
    std::vector<float> as_float = noiseless ? f.adu_noiseless : std::vector<float>(f.adu.begin(), f.adu.end());
    for (const ChannelLayout& ch : sim_.layout().channels) {
      std::vector<float> roi(static_cast<size_t>(ch.roi.size) * ch.roi.size);
      CutRoi(as_float.data(), det.nx, det.ny, ch.roi, roi.data());
      RealArray<double> e(ch.roi.size, ch.roi.size);
      for (Eigen::Index q = 0; q < e.size(); ++q) e.data()[q] = AduToElectrons(roi[q], det.bias, det.gain);
      out.channels.push_back({ToNumpy(std::move(e)), det.pixel_pitch, det.pixel_pitch,
                              static_cast<double>(ch.roi.size / 2), static_cast<double>(ch.roi.size / 2), "e-",
                              ch.name});
    }
    py::array detector;
    if (noiseless) {
      RealArray<float> a = Eigen::Map<const RealArray<float>>(f.adu_noiseless.data(), det.ny, det.nx);
      detector = ToNumpy(std::move(a));
    } else {
      RealArray<std::uint16_t> a = Eigen::Map<const RealArray<std::uint16_t>>(f.adu.data(), det.ny, det.nx);
      detector = ToNumpy(std::move(a));
    }
    // Coordinates from the chip centre, pixel (nx/2, ny/2), as the dataset's /entry/frames/x, y.
    out.detector = {detector, det.pixel_pitch, det.pixel_pitch, static_cast<double>(det.nx / 2),
                    static_cast<double>(det.ny / 2), "ADU", "detector"};
    out.truth = OnGrid(ToNumpy(std::move(f.pupil_phase)), sim_.pupil_grid(), "rad", "pupil");
    return out;
  }

 private:
  SystemSimulator sim_;
  std::mt19937_64 noise_;
};

// ------------------------------------------------------------------ retrieval

RetrieveRequest MakeRequest(const py::object& algorithm, const py::object& iterations, const std::string& unwrap,
                            const std::string& precision, int num_zernike, const py::object& progress) {
  RetrieveRequest r;
  if (!algorithm.is_none()) r.algorithm = algorithm.cast<std::string>();
  if (!iterations.is_none()) r.iterations = iterations.cast<int>();
  r.unwrap = unwrap;
  r.precision = precision;
  r.num_zernike = num_zernike;
  r.progress = SinkFor(progress);
  return r;
}

py::dict Summary(const ResultRecord& r) {
  py::dict s;
  s["algorithm"] = r.algorithm;
  s["misfit"] = r.misfit;
  s["iterations"] = r.iterations;
  s["initial_cost"] = r.initial_cost;
  s["final_cost"] = r.final_cost;
  s["termination"] = r.termination;
  s["seconds"] = r.seconds;
  s["cost_history"] = ToNumpy(std::vector<double>(r.cost_history));
  return s;
}

// ------------------------------------------------------------------ real time

class Realtime {
 public:
  Realtime(const Scene& scene, const RealtimeOptions& options)
      : sensor_(scene),
        retrieval_(sensor_.grid(), scene.source.wavelength, sensor_.RealtimeChannels(), sensor_.pupil(), options),
        input_(sensor_),
        workspace_(retrieval_.NewWorkspace()),
        views_double_(static_cast<size_t>(retrieval_.num_channels())),
        views_float_(static_cast<size_t>(retrieval_.num_channels())) {
    phase_.resize(static_cast<Eigen::Index>(retrieval_.pupil_samples().size()));
  }

  const Sensor& sensor() const { return sensor_; }
  const RealtimeRetrieval& retrieval() const { return retrieval_; }
  void Reset() { retrieval_.Reset(*workspace_); }
  int LastIterations() const { return RealtimeRetrieval::LastIterations(*workspace_); }

  // One frame; false as RealtimeRetrieval::Reconstruct (or a non-finite pixel).
  bool Reconstruct(const py::sequence& images, float* out) {
    // One workspace: a second thread's call (the GIL is released below) is refused, not raced.
    const std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) {
      throw py::value_error("Realtime.reconstruct: already running in another thread; make one nlcs.Realtime "
                            "per thread");
    }
    const size_t n = views_double_.size();
    if (static_cast<size_t>(py::len(images)) != n) {
      throw py::value_error(Concat("images: ", py::len(images), " channel images given, the scene has ", n,
                                   " channels (one ROI image each, in the scene's order)"));
    }
    bool all_float = true, all_double = true;
    for (size_t c = 0; c < n; ++c) {
      const int size = retrieval_.roi_size(static_cast<int>(c));
      const py::array a = CheckImageArray(images[c], Concat("images[", c, "] (channel ", sensor_.channels()[c].name, ")"),
                                          size, size);
      const bool f = IsFloat32(a);
      all_float = all_float && f;
      all_double = all_double && !f;
      views_float_[c] = {f ? static_cast<const float*>(a.data()) : nullptr, size, size};
      views_double_[c] = {f ? nullptr : static_cast<const double*>(a.data()), size, size};
    }
    if (!all_float && !all_double) {
      throw py::value_error("images: mixed float32 and float64 channel images; give them all in one dtype");
    }
    // The arrays stay alive: `images` holds them for the call.
    py::gil_scoped_release release;
    const float* const* converted = all_float ? input_.Convert(views_float_) : input_.Convert(views_double_);
    if (converted == nullptr || !retrieval_.Reconstruct(*workspace_, converted, phase_)) return false;
    std::copy(phase_.data(), phase_.data() + phase_.size(), out);
    return true;
  }

 private:
  Sensor sensor_;
  RealtimeRetrieval retrieval_;
  RealtimeInput input_;
  std::unique_ptr<RealtimeRetrieval::Workspace> workspace_;
  std::vector<RealtimeInput::View<double>> views_double_;
  std::vector<RealtimeInput::View<float>> views_float_;
  Eigen::VectorXf phase_;
  std::mutex busy_;
};

std::vector<RealArray<double>> ChannelImages(const py::sequence& images, const Scene& scene) {
  const SensorLayout layout = DeriveLayout(scene);
  if (static_cast<size_t>(py::len(images)) != layout.channels.size()) {
    throw py::value_error(Concat("images: ", py::len(images), " channel images given, the scene has ",
                                 layout.channels.size(), " channels (one ROI image each, in the scene's order)"));
  }
  std::vector<RealArray<double>> out;
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    const int size = layout.channels[c].roi.size;
    out.push_back(ToRealArray(images[c], Concat("images[", c, "] (channel ", layout.channels[c].name, ")"), size, size));
  }
  return out;
}

}  // namespace

void DefineRuns(py::module_& m) {
  py::class_<Frame>(m, "Frame", "One simulated exposure: the detector frame, each channel's ROI image and the truth.")
      .def_readonly("index", &Frame::index, "Frame number (frozen-flow time step).")
      .def_readonly("detector", &Frame::detector,
                    "The whole detector frame in ADU (uint16 noisy, float32 noiseless); origin at the chip centre (nx/2, ny/2).")
      .def_readonly("channels", &Frame::channels,
                    "Each channel's ROI image (scene order) in electrons above bias, as a dataset's "
                    "/entry/channels/NAME/data reads back; origin at the optical axis, pixel (n/2, n/2).")
      .def_readonly("truth", &Frame::truth, "The pupil phase (rad) on the simulator's pupil grid.");

  py::class_<Simulator>(m, "Simulator",
                        "The full-system simulator of `nlcs simulate` (turbulence, DM, each channel by the "
                        "exact paraxial operator, detector noise), prepared once for `frames` frames.")
      .def(py::init([](const Scene& scene, int frames) {
             if (frames < 1) throw InvalidArgument(Concat("frames = ", frames, ": must be >= 1"));
             py::gil_scoped_release release;
             return std::make_unique<Simulator>(scene, frames); }),
           py::arg("scene"), py::arg("frames") = 1,
           "Prepares pupil, DM fit, phase screens and one operator per channel (seconds at the paper's size).")
      .def("frame", &Simulator::Next, py::arg("k"), py::arg("noiseless") = false,
           "Frame k (0-based). Detector noise comes from one generator seeded with simulation.noise_seed, "
           "drawn in call order: frames 0, 1, ... requested in order are those `nlcs simulate` writes.")
      .def_property_readonly("pupil", [](const Simulator& s) {
            return OnGrid(ToNumpy(s.sim().pupil_amplitude()), s.sim().pupil_grid(), "1", "pupil"); },
                             "The pupil amplitude on the simulator's pupil grid.")
      .def_property_readonly("pupil_grid", [](const Simulator& s) { return s.sim().pupil_grid(); },
                             "The simulator's pupil grid (nlcs.Grid).")
      .def_property_readonly("num_frames", [](const Simulator& s) { return s.sim().num_frames(); },
                             "Frames prepared for.")
      .def_property_readonly("scene", [](const Simulator& s) { return s.sim().scene(); }, "The scene simulated.");

  m.def("simulate", [](const Scene& scene, int frames, bool noiseless) {
          if (frames < 1) throw InvalidArgument(Concat("frames = ", frames, ": must be >= 1"));
          Simulator sim = [&] { py::gil_scoped_release release; return Simulator(scene, frames); }();
          std::vector<Frame> out;
          for (int k = 0; k < frames; ++k) out.push_back(sim.Next(k, noiseless));
          return out; },
        py::arg("scene"), py::arg("frames") = 1, py::arg("noiseless") = false,
        "Simulates frames 0..frames-1 of `scene` (a list of nlcs.Frame), the same numbers `nlcs simulate` "
        "writes to its dataset.");

  m.def("simulate_to_file", [](const Scene& scene, const std::string& path, int frames, bool noiseless, bool force,
                               const py::object& progress) {
          if (frames < 1) throw InvalidArgument(Concat("frames = ", frames, ": must be >= 1"));
          const OutputTarget target{path, force, {}, "dataset"};
          CheckOutput(target);
          const ProgressSink sink = SinkFor(progress);
          const Provenance provenance = PythonProvenance(Concat("nlcs.simulate_to_file('", path, "', frames=", frames, ")"));
          py::gil_scoped_release release;
          const SimulationReport r = SimulateToFile(scene, target, frames, noiseless, provenance, sink);
          return r.frames; },
        py::arg("scene"), py::arg("path"), py::arg("frames") = 1, py::arg("noiseless") = false,
        py::arg("force") = false, py::arg("progress") = py::none(),
        "Writes `nlcs simulate`'s dataset (HDF5, docs/hdf5-schema.md) to `path`, atomically; an existing "
        "file is replaced only with force=True. `progress(nlcs.Progress)` hears each frame. Returns the "
        "number of frames written.");

  py::class_<ResultRecord>(m, "Result",
                           "A retrieval: the pupil phase (wrapped and unwrapped), amplitude, mask, Zernike "
                           "terms, grid, the solver's summary and, when the truth was known, the residual.")
      .def_property_readonly("phase", [](py::object self) {
            const auto& r = self.cast<const ResultRecord&>();
            return OnGrid(View(r.phase_unwrapped, self), r.grid, "rad", "pupil"); },
                             "Unwrapped pupil phase (rad), piston removed inside the mask, 0 outside.")
      .def_property_readonly("phase_wrapped", [](py::object self) {
            const auto& r = self.cast<const ResultRecord&>();
            return OnGrid(View(r.phase_wrapped, self), r.grid, "rad", "pupil"); },
                             "The pupil phase wrapped to (-pi, pi] (rad).")
      .def_property_readonly("amplitude", [](py::object self) {
            const auto& r = self.cast<const ResultRecord&>();
            return OnGrid(View(r.amplitude, self), r.grid, "1", "pupil"); }, "Retrieved pupil amplitude.")
      .def_property_readonly("mask", [](py::object self) {
            const auto& r = self.cast<const ResultRecord&>();
            return OnGrid(View(r.mask, self), r.grid, "1", "pupil"); }, "1 inside the pupil used for metrics.")
      .def_property_readonly("residual", [](py::object self) -> py::object {
            const auto& r = self.cast<const ResultRecord&>();
            if (!r.residual) return py::none();
            return py::cast(OnGrid(View(*r.residual, self), r.grid, "rad", "pupil")); },
                             "Retrieved minus truth (rad, piston removed), or None without truth.")
      .def_property_readonly("solver_planes", [](py::object self) {
            const auto& r = self.cast<const ResultRecord&>();
            py::list planes;
            for (const SolverPlane& p : r.solver_planes) {
              py::dict d;
              d["name"] = p.name;
              d["focal"] = p.focal;
              d["z_eff"] = p.z_eff;
              d["scale"] = p.scale;
              d["focal_distance"] = p.focal_distance;
              d["amplitude"] = OnGrid(View(p.amplitude, self), r.grid, "1", "z_eff");
              d["weight"] = OnGrid(View(p.weight, self), r.grid, "1", "z_eff");
              if (p.electrons.size() > 0) {
                d["electrons"] = OnGrid(View(p.electrons, self), r.grid, "e-", "z_eff");
                d["cell_variance"] = p.cell_variance;
              }
              planes.append(std::move(d));
            }
            return planes; },
                             "What the solver saw, per channel (scene order): dicts of name, focal, z_eff (m, 0 at "
                             "focus), scale (S, 0 at focus), focal_distance (m, at focus), amplitude (the plane "
                             "stretched onto the grid, sqrt of intensity, unit power), weight (0..1) and, where the "
                             "file has them, electrons (e- per cell, read noise of either sign kept) and "
                             "cell_variance (e-^2); empty for a result file written before they were stored.")
      .def_property_readonly("pupil_amplitude", [](py::object self) -> py::object {
            const auto& r = self.cast<const ResultRecord&>();
            if (r.pupil_amplitude.size() == 0) return py::none();
            return py::cast(OnGrid(View(r.pupil_amplitude, self), r.grid, "1", "pupil")); },
                             "The pupil amplitude the solver imposed (None for an older result file).")
      .def_property_readonly("zernike", [](const ResultRecord& r) { return ToNumpy(std::vector<double>(r.zernike_waves)); },
                             "Noll coefficients Z1.. of the unwrapped phase, waves RMS (index 0 is Z1).")
      .def_readonly("grid", &ResultRecord::grid, "The retrieval grid (the relay pupil, free-space frame).")
      .def_readonly("wavelength", &ResultRecord::wavelength, "m.")
      .def_property_readonly("summary", &Summary,
                             "The solver's summary: algorithm, iterations, initial_cost, final_cost, "
                             "termination (why it stopped), seconds, cost_history.")
      .def_readonly("iterations", &ResultRecord::iterations, "Solver iterations (GS) or evaluations (L-BFGS).")
      .def_readonly("final_cost", &ResultRecord::final_cost, "The solver's final cost.")
      .def_readonly("termination", &ResultRecord::termination, "Why the solver stopped.")
      .def_readonly("seconds", &ResultRecord::seconds, "Solver wall time, s.")
      .def_property_readonly("residual_rms_waves", [](const ResultRecord& r) -> py::object {
            return r.residual ? py::cast(r.residual_rms_waves) : py::none(); },
                             "Residual against truth, waves RMS (None without truth).")
      .def_property_readonly("residual_rms_waves_no_tilt", [](const ResultRecord& r) -> py::object {
            return r.residual ? py::cast(r.residual_rms_waves_no_tilt) : py::none(); },
                             "The same with tip/tilt removed.")
      .def_readonly("warnings", &ResultRecord::warnings, "Per-channel warnings (light leaving an ROI, dropped pixels).")
      .def_readonly("unwrapper", &ResultRecord::unwrapper, "How the phase was unwrapped, in words.")
      .def_readonly("scene_toml", &ResultRecord::scene_toml, "The fully resolved scene the retrieval used.")
      .def("write", [](const ResultRecord& r, const std::string& path, bool force) {
             const OutputTarget target{path, force, {}, "result"};
             CheckOutput(target);
             py::gil_scoped_release release;
             WriteResult(target, r); },
           py::arg("path"), py::arg("force") = false,
           "Writes the result file of `nlcs retrieve` (HDF5, schema nlcs.result) atomically; an existing file "
           "is replaced only with force=True.")
      .def("__repr__", [](const ResultRecord& r) {
        return Concat("nlcs.Result(", r.algorithm, ", ", r.iterations, " iterations, cost ", r.final_cost,
                      r.residual ? Concat(", residual ", r.residual_rms_waves, " waves RMS") : std::string(), ")");
      });

  m.def("retrieve", [](const Scene& scene, const py::sequence& images, const py::object& truth, bool dark_removed,
                       const py::object& algorithm, const py::object& iterations, const std::string& unwrap,
                       const std::string& precision, int num_zernike, const py::object& progress) {
          std::vector<RealArray<double>> electrons = ChannelImages(images, scene);
          std::optional<Image> truth_image;
          if (!truth.is_none()) {
            if (!py::isinstance<SampledImage>(truth)) {
              throw py::value_error("truth: expected an nlcs.Image (its pitch places it on the pupil), e.g. a "
                                    "Frame's .truth");
            }
            const auto& t = truth.cast<const SampledImage&>();
            const RealArray<double> data = ToRealArray(truth, "truth");
            truth_image = Image(Grid::Make(static_cast<int>(data.cols()), static_cast<int>(data.rows()), t.dx, t.dy, "truth"));
            truth_image->data = data;
          }
          RetrieveRequest request = MakeRequest(algorithm, iterations, unwrap, precision, num_zernike, progress);
          const Provenance provenance = PythonProvenance("nlcs.retrieve(...)");
          py::gil_scoped_release release;
          return RetrieveFromImages(request, scene, std::move(electrons),
                                    dark_removed ? DarkSignal::kRemoved : DarkSignal::kInImages, truth_image,
                                    "images", provenance); },
        py::arg("scene"), py::arg("images"), py::arg("truth") = py::none(), py::arg("dark_removed") = false,
        py::arg("algorithm") = py::none(), py::arg("iterations") = py::none(), py::arg("unwrap") = "reliability",
        py::arg("precision") = "double", py::arg("num_zernike") = 36, py::arg("progress") = py::none(),
        "Retrieves the pupil wavefront from one ROI image per channel (scene order; 2-D float64 or float32, "
        "C order, copied once into the sensor's own images; electrons above bias, or above a dark frame with dark_removed=True) through the scene's "
        "sensor, as `nlcs retrieve` does. `truth` (an nlcs.Image of the pupil phase, rad) adds the "
        "residual. algorithm 'lbfgs' or 'gs' and iterations default to the scene's; unwrap "
        "'reliability' or 'least-squares'; precision 'double' or 'float'. `progress(nlcs.Progress)` "
        "hears each iteration; Ctrl-C stops the call (KeyboardInterrupt). Returns nlcs.Result.");

  m.def("retrieve_dataset", [](const std::string& path, int frame, const py::object& scene_path,
                               const py::object& overrides, const py::object& algorithm, const py::object& iterations,
                               const std::string& unwrap, const std::string& precision, int num_zernike,
                               const py::object& progress) {
          RetrieveRequest request = MakeRequest(algorithm, iterations, unwrap, precision, num_zernike, progress);
          request.dataset_path = path;
          request.frame = frame;
          if (!scene_path.is_none()) request.scene_path = scene_path.cast<std::string>();
          if (!overrides.is_none()) {
            for (const py::handle& o : overrides) request.overrides.push_back(o.cast<std::string>());
          }
          const Provenance provenance = PythonProvenance(Concat("nlcs.retrieve_dataset('", path, "', frame=", frame, ")"));
          py::gil_scoped_release release;
          return RetrieveFromDataset(request, provenance); },
        py::arg("path"), py::arg("frame") = 0, py::arg("scene") = py::none(), py::arg("overrides") = py::none(),
        py::arg("algorithm") = py::none(), py::arg("iterations") = py::none(), py::arg("unwrap") = "reliability",
        py::arg("precision") = "double", py::arg("num_zernike") = 36, py::arg("progress") = py::none(),
        "`nlcs retrieve PATH`: frame `frame` of a dataset with its stored scene (or `scene`, a path to a "
        "calibrated scene; `overrides` a list of 'key=value'), the residual against its truth. Returns nlcs.Result.");

  py::class_<Realtime>(m, "Realtime",
                       "The real-time reconstructor (retrieval/realtime.h): single-precision GS with every plan "
                       "and buffer prepared here once; each call warm-starts from the previous frame, "
                       "allocates nothing in C++ and runs without the GIL. One call at a time per object (another "
                       "thread's concurrent call raises ValueError): make one per thread.")
      .def(py::init([](const Scene& scene, int iterations, int cold_iterations, const std::string& fft) {
             RealtimeOptions o;
             o.iterations = iterations;
             o.cold_iterations = cold_iterations;
             if (fft == "patient") {
               o.fft_rigor = FftRigor::kPatient;
             } else if (fft == "measure") {
               o.fft_rigor = FftRigor::kMeasure;
             } else if (fft != "estimate") {
               throw py::value_error(Concat("fft = '", fft, "': must be 'patient', 'measure' or 'estimate'"));
             } else {
               o.fft_rigor = FftRigor::kEstimate;
             }
             o.Validate();
             py::gil_scoped_release release;
             return std::make_unique<Realtime>(scene, o); }),
           py::arg("scene"), py::arg("iterations") = 5, py::arg("cold_iterations") = 200, py::arg("fft") = "patient",
           "Prepares the reconstructor for the scene's sensor (its retrieval grid; channels at focus are "
           "refused). `iterations` GS iterations per warm frame, `cold_iterations` for the first (or after "
           "reset()); fft 'patient' (lowest latency, slow to plan the first time), 'measure' or 'estimate'.")
      .def("reconstruct", [](Realtime& r, const py::sequence& images, const py::object& out) -> py::object {
             const py::ssize_t m = static_cast<py::ssize_t>(r.retrieval().pupil_samples().size());
             py::array_t<float> target;
             if (out.is_none()) {
               target = py::array_t<float>(m);
             } else {
               if (!py::isinstance<py::array_t<float>>(out) || !(out.cast<py::array>().flags() & py::array::c_style) ||
                   out.cast<py::array>().ndim() != 1 || out.cast<py::array>().shape(0) != m ||
                   !out.cast<py::array>().dtype().is(py::dtype::of<float>())) {
                 throw py::value_error(Concat("out: expected a C-contiguous float32 array of shape (", m, ",)"));
               }
               target = out.cast<py::array_t<float>>();
             }
             if (!r.Reconstruct(images, target.mutable_data())) return py::none();
             return target; },
           py::arg("images"), py::arg("out") = py::none(),
           "One frame: one ROI image per channel (electrons above bias; float32 or float64, C order, all one "
           "dtype, read in place). Returns the pupil phase (rad, piston removed, float32) at pupil_samples, "
           "written into `out` when given (no allocation), or None if a channel holds no light or the "
           "result is not finite (the next frame then starts cold).")
      .def("reset", &Realtime::Reset, "The next frame starts flat and cold.")
      .def_property_readonly("last_iterations", &Realtime::LastIterations, "GS iterations the last frame ran.")
      .def_property_readonly("pupil_samples", [](const Realtime& r) {
            return ToNumpy(std::vector<int>(r.retrieval().pupil_samples())); },
                             "Row-major indices on `grid` of the samples the phase is reported at.")
      .def_property_readonly("grid", [](const Realtime& r) { return r.retrieval().grid(); }, "The retrieval grid.")
      .def_property_readonly("roi_sizes", [](const Realtime& r) {
            std::vector<int> s;
            for (int c = 0; c < r.retrieval().num_channels(); ++c) s.push_back(r.retrieval().roi_size(c));
            return s; }, "Each channel's ROI side, pixels.")
      .def("phase_image", [](const Realtime& r, const py::array_t<float, py::array::c_style | py::array::forcecast>& phase) {
             const std::vector<int>& samples = r.retrieval().pupil_samples();
             if (phase.ndim() != 1 || phase.shape(0) != static_cast<py::ssize_t>(samples.size())) {
               throw py::value_error(Concat("phase: expected shape (", samples.size(), ",)"));
             }
             const Grid& g = r.retrieval().grid();
             RealArray<double> a = RealArray<double>::Zero(g.ny, g.nx);
             for (size_t i = 0; i < samples.size(); ++i) a.data()[samples[i]] = phase.data()[i];
             return OnGrid(ToNumpy(std::move(a)), g, "rad", "pupil"); },
           py::arg("phase"), "A reconstruct() result placed on the grid (0 outside the pupil samples).");
}

}  // namespace nlcs::python
