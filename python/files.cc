// nlcs files from Python: run datasets (io/dataset.h), poke files
// (io/pokes.h), interaction-matrix files (io/imat.h), and the two calls
// that consume pokes: the interaction-matrix builder (calib/imat.h) and
// the calibration (calib/calibrate.h), both with a progress callback.
#include "calib/calibrate.h"
#include "calib/estimate.h"
#include "calib/imat.h"
#include "core/error.h"
#include "core/resources.h"
#include "io/dataset.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "io/result.h"
#include "python/common.h"
#include "scene/parse.h"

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
           py::arg("poke"), "The command the DM reported for poke `poke` (m of surface per actuator).");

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
          o.progress = SinkFor(progress);
          const Provenance provenance = PythonProvenance(Concat("nlcs.interaction_matrices(scene, '", pokes_path, "')"));
          py::gil_scoped_release release;
          const PokeReader reader(pokes_path);
          CheckResources(EstimateInteractionMatrices(scene, reader.num_completed(), reader.header().num_actuators, o),
                         "the interaction matrices", "", force);
          const PokeFileSource pokes(reader, allow_incomplete);
          ImatRecord record = MeasureInteractionMatrices(pokes, scene, o);
          record.input_path = pokes_path;
          record.provenance = provenance;
          return record; },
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
          // The fit reports from inside NLopt's C callbacks: it stops at the next stage (StopAt).
          fit.progress = SinkFor(progress, StopAt::kStageStart);
          request.allow_incomplete = allow_incomplete;
          request.force = force;
          request.provenance = PythonProvenance(Concat("nlcs.calibrate('", scene_path, "', '", pokes_path, "')"));
          const CalibrateOutcome outcome = [&] { py::gil_scoped_release release; return Calibrate(request); }();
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
        "exception from `progress`) stops it when the next stage begins (global, local, uncertainties: "
        "the fit runs inside NLopt's C code, which an exception must not cross). Returns a dict: parameters {name: {unit, nominal, value, sigma, fitted, at_bound}}, "
        "initial_reduced_chi2, reduced_chi2, termination, seconds, scene (the calibrated nlcs.Scene), "
        "report, report_path.");
}

}  // namespace nlcs::python
