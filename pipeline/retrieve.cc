#include "pipeline/retrieve.h"

#include <cmath>
#include <filesystem>
#include <iomanip>
#include <numbers>

#include "core/error.h"
#include "io/dataset.h"
#include "io/fits.h"
#include "io/png.h"
#include "core/error.h"
#include "core/files.h"
#include "core/resources.h"
#include "optics/resample.h"
#include "optics/unwrap.h"
#include "retrieval/estimate.h"
#include "retrieval/metrics.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sensor/sensor.h"

namespace nlcs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * kPi;

// The scene's channels must be the dataset's: same names, ROIs and (unless a
// calibrated scene is given on purpose) the same z_eff and S.
void CheckChannels(const Scene& scene, const SensorLayout& layout, const RunHeader& header,
                   bool strict_optics, const std::string& scene_origin) {
  if (layout.channels.size() != header.channels.size()) {
    throw SceneError(Concat(scene_origin, ": the scene has ", layout.channels.size(),
                            " channels, the dataset ", header.channels.size(),
                            "; use the scene the data were taken with"));
  }
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    const ChannelLayout& s = layout.channels[c];
    const ChannelRecord& d = header.channels[c];
    if (s.name != d.name || s.roi.size != d.roi.size) {
      throw SceneError(Concat(scene_origin, ": channel ", c + 1, " is '", s.name, "' with a ",
                              s.roi.size, "-pixel ROI in the scene but '", d.name, "' with ",
                              d.roi.size, " pixels in the dataset"));
    }
    if (std::abs(scene.detector.pixel_pitch - d.pitch) > 1e-9 * d.pitch) {
      throw SceneError(Concat(scene_origin, ": channel ", d.name, " has ", scene.detector.pixel_pitch * 1e6,
                              " um pixels in the scene but ", d.pitch * 1e6,
                              " um in the dataset; use the scene the data were taken with"));
    }
    if (strict_optics && s.optics.z_eff.has_value() != d.z_eff.has_value()) {
      throw SceneError(Concat(scene_origin, ": channel ", d.name, " is ",
                              RegimeName(s.optics.regime), " in the scene but ", d.regime,
                              " in the dataset"));
    }
    if (strict_optics && s.optics.z_eff &&
        std::abs(*s.optics.z_eff - *d.z_eff) > 1e-9 * std::abs(*d.z_eff)) {
      throw SceneError(Concat(scene_origin, ": channel ", d.name, " has z_eff ",
                              *s.optics.z_eff * 1e3, " mm in the scene but ", *d.z_eff * 1e3,
                              " mm in the dataset"));
    }
  }
}

}  // namespace

void ValidateRetrieveRequest(const RetrieveRequest& request) {
  PhaseSensorOptions options;
  options.precision = request.precision;
  options.unwrap = request.unwrap;
  options.Validate();
}

namespace {

// Channel images from any input, ready for the sensor.
struct ChannelFrames {
  std::string input;                         // where they came from (messages, result)
  std::vector<RealArray<double>> electrons;  // per channel ROI: electrons above bias, or above dark
  DarkSignal dark = DarkSignal::kInImages;   // which of the two
  std::vector<std::string> origins;          // per channel: where, for messages
  std::optional<Image> truth;                // pupil phase (rad) when the input holds it
};

// The sensor of `scene` for `request`: its retrieval (algorithm, iterations,
// precision, unwrapping) prepared for one cold run.
PhaseSensorOptions SensorOptions(const RetrieveRequest& request, const Scene& scene) {
  PhaseSensorOptions o;
  o.cold = SceneRetrievalOptions(scene);
  o.cold.algorithm = request.algorithm.value_or(scene.retrieval.algorithm);
  // The scene's misfit is L-BFGS's (GS replaces amplitudes); an explicit
  // --misfit likelihood with GS is refused (RetrievalOptions::Validate).
  o.cold.misfit = request.misfit.value_or(o.cold.algorithm == "gs" ? "amplitude" : scene.retrieval.misfit);
  o.cold.iterations = request.iterations.value_or(scene.retrieval.iterations);
  o.cold.progress = request.progress;
  o.warm = o.cold;
  o.precision = request.precision;
  o.unwrap = request.unwrap;
  return o;
}

ResultRecord RetrieveImages(const RetrieveRequest& request, PhaseSensor& sensor, const ChannelFrames& frames,
                            const Provenance& provenance);
void WriteFitsImages(const RetrieveRequest& request, const PhaseSensor& sensor, const ChannelFrames& frames,
                     const ResultRecord& r);

// Refuses a retrieval larger than the machine before the sensor (its FFT
// plans and grids) is built, which at such sizes is itself the cost.
void CheckRetrievalFits(const RetrieveRequest& request, const Scene& scene) {
  CheckResources(EstimateRetrieval(scene.retrieval.grid, static_cast<int>(DeriveLayout(scene).channels.size()),
                                   request.algorithm.value_or(scene.retrieval.algorithm), request.precision),
                 "the retrieval", request.png_dir, request.force);
}

}  // namespace

ResultRecord RetrieveFromDataset(const RetrieveRequest& request, const Provenance& provenance) {
  ValidateRetrieveRequest(request);
  const RunReader run(request.dataset_path);
  const RunHeader& header = run.header();
  if (request.frame < 0 || request.frame >= run.num_frames()) {
    throw InvalidArgument(Concat("--frame ", request.frame, ": the dataset has frames 0..",
                                 run.num_frames() - 1));
  }
  const std::string stored_origin = request.dataset_path + ":/entry/scene";
  const Scene scene = request.scene_path ? LoadScene(*request.scene_path, request.overrides)
                                         : ParseSceneText(header.scene_toml, stored_origin,
                                                          request.overrides);
  CheckChannels(scene, DeriveLayout(scene), header, !request.scene_path.has_value(),
                request.scene_path.value_or(stored_origin));
  CheckRetrievalFits(request, scene);
  PhaseSensor sensor(scene, SensorOptions(request, scene));
  const SensorLayout& layout = sensor.layout();
  // Electrons above bias (the reader applies the dataset's bias and gain).
  ChannelFrames frames;
  frames.input = request.dataset_path;
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    frames.electrons.push_back(run.ChannelImage(static_cast<int>(c), request.frame));
    frames.origins.push_back(Concat(request.dataset_path, ":/entry/channels/", layout.channels[c].name,
                                    "/data: frame ", request.frame));
  }
  if (run.has_truth()) {
    frames.truth = Image(header.pupil_grid);
    frames.truth->data = run.TruthPhase(request.frame);
  }
  ResultRecord r = RetrieveImages(request, sensor, frames, provenance);
  r.frame = request.frame;
  return r;
}

void ValidateFitsRequest(const RetrieveRequest& request, size_t num_channels) {
  const size_t num_files = request.fits_paths.size();
  if (num_files != 1 && num_files != num_channels) {
    throw InvalidArgument(Concat("--fits: ", num_files, " files given; give one whole detector frame "
                                 "or one ROI image per channel (", num_channels, ")"));
  }
  if (!request.dark_paths.empty() && request.dark_paths.size() != num_files) {
    throw InvalidArgument(Concat("--dark: ", request.dark_paths.size(), " files given for ", num_files,
                                 " --fits file(s); give one dark per frame file"));
  }
}

ResultRecord RetrieveFromFits(const RetrieveRequest& request, const Provenance& provenance) {
  ValidateRetrieveRequest(request);
  if (request.fits_paths.empty()) throw InvalidArgument("retrieve from FITS: no FITS file given");
  if (!request.scene_path) {
    throw InvalidArgument("--fits needs --scene SCENE.toml: the scene the frames were taken with "
                          "(detector bias, gain, ROIs and channel optics)");
  }
  const Scene scene = LoadScene(*request.scene_path, request.overrides);
  CheckRetrievalFits(request, scene);
  PhaseSensor sensor(scene, SensorOptions(request, scene));
  const SensorLayout& layout = sensor.layout();
  const DetectorConfig& det = scene.detector;
  const size_t num_channels = layout.channels.size();
  const size_t num_files = request.fits_paths.size();
  ValidateFitsRequest(request, num_channels);
  const bool whole = num_files == 1;
  // The expected shape of file k (rows x columns) and what it is.
  auto expect = [&](size_t k) {
    return whole ? std::pair<int, int>{det.ny, det.nx}
                 : std::pair<int, int>{layout.channels[k].roi.size, layout.channels[k].roi.size};
  };
  auto read = [&](const std::string& path, size_t k) {
    FitsImage image = ReadFitsImage(path);
    const auto [ny, nx] = expect(k);
    if (image.data.rows() != ny || image.data.cols() != nx) {
      throw IoError(Concat(path, ": the image is ", image.data.cols(), " x ", image.data.rows(),
                           " pixels (x by y) but ",
                           whole ? Concat("the scene's detector is ", nx, " x ", ny)
                                 : Concat("channel ", layout.channels[k].name, "'s ROI is ", nx,
                                          " x ", ny),
                           "; give ", whole ? "a whole detector frame" : "one ROI image per channel",
                           " in the scene's channel order"));
    }
    return std::move(image.data);
  };
  // ADU -> electrons above the dark frame (which holds bias and dark signal),
  // or above the scene's bias (the sensor then removes the mean dark signal).
  ChannelFrames frames;
  frames.dark = request.dark_paths.empty() ? DarkSignal::kInImages : DarkSignal::kRemoved;
  std::vector<RealArray<double>> electrons;
  for (size_t k = 0; k < num_files; ++k) {
    const RealArray<double> adu = read(request.fits_paths[k], k);
    electrons.push_back(request.dark_paths.empty() ? sensor.sensor().Electrons(adu)
                                                   : sensor.sensor().Electrons(adu, read(request.dark_paths[k], k)));
  }
  for (size_t k = 0; k < num_files; ++k) {
    frames.input += Concat(k ? " " : "", request.fits_paths[k]);
  }
  if (whole) {
    frames.electrons = sensor.sensor().CutChannels(electrons[0]);
  } else {
    frames.electrons = std::move(electrons);
  }
  for (size_t c = 0; c < num_channels; ++c) {
    const Roi& r = layout.channels[c].roi;
    frames.origins.push_back(whole ? Concat(request.fits_paths[0], ": channel ", layout.channels[c].name, " (ROI x ",
                                            r.x, ", y ", r.y, ", ", r.size, " pixels)")
                                   : Concat(request.fits_paths[c], " (channel ", layout.channels[c].name, ")"));
  }
  ResultRecord r = RetrieveImages(request, sensor, frames, provenance);
  r.frame = 0;
  return r;
}

ResultRecord RetrieveFromImages(const RetrieveRequest& request, const Scene& scene,
                                std::vector<RealArray<double>> electrons, DarkSignal dark,
                                const std::optional<Image>& truth, const std::string& input,
                                const Provenance& provenance) {
  ValidateRetrieveRequest(request);
  CheckRetrievalFits(request, scene);
  PhaseSensor sensor(scene, SensorOptions(request, scene));
  const SensorLayout& layout = sensor.layout();
  if (electrons.size() != layout.channels.size()) {
    throw InvalidArgument(Concat(input, ": ", electrons.size(), " channel images given, the scene has ",
                                 layout.channels.size(), " channels; give one ROI image per channel in the "
                                 "scene's order"));
  }
  ChannelFrames frames;
  frames.input = input;
  frames.electrons = std::move(electrons);
  frames.dark = dark;
  frames.truth = truth;
  for (const ChannelLayout& ch : layout.channels) frames.origins.push_back(Concat(input, ": channel ", ch.name));
  ResultRecord r = RetrieveImages(request, sensor, frames, provenance);
  r.frame = request.frame;
  return r;
}

namespace {

ResultRecord RetrieveImages(const RetrieveRequest& request, PhaseSensor& sensor, const ChannelFrames& frames,
                            const Provenance& provenance) {
  if (!request.fits_dir.empty() && CheckOutputFolder(request.fits_dir, "FITS folder")) {
    // Refused before the solver runs, not after.
    std::vector<OutputTarget> targets;
    for (const std::string& name : RetrieveFitsFiles(sensor.layout())) {
      targets.push_back({(std::filesystem::path(request.fits_dir) / name).string(), request.force, request.inputs,
                         "FITS image"});
    }
    CheckOutputs(targets);
  }
  const Scene& scene = sensor.sensor().scene();
  for (size_t c = 0; c < frames.electrons.size(); ++c) {
    if (!frames.electrons[c].allFinite()) {
      throw IoError(Concat(frames.origins[c], " holds NaN or infinite pixels"));
    }
  }
  std::vector<std::string> warnings;
  std::vector<Plane> planes;
  try {
    planes = sensor.Stretch(frames.electrons, &warnings, frames.dark);
  } catch (const InvalidArgument& e) {
    throw IoError(Concat(frames.input, ": ", e.what()));
  }
  const SensorPhase result = sensor.Retrieve(planes);
  if (!result.finite) {
    throw Error(Concat(frames.input, ": the retrieval gave a non-finite phase or cost (",
                       result.summary.termination, "); no result is written"));
  }
  const Grid& grid = sensor.grid();

  ResultRecord r;
  r.scene_name = scene.name;
  r.scene_toml = SceneToToml(scene);
  r.input_path = frames.input;
  r.grid = grid;
  r.wavelength = scene.source.wavelength;
  r.mask = sensor.mask();
  r.amplitude = result.amplitude;
  r.precision = request.precision;
  r.unwrap = request.unwrap;
  r.phase_wrapped = result.raw_is_wrapped ? result.raw : RealArray<double>(WrapPhase(result.raw) * r.mask);
  r.phase_unwrapped = result.phase;  // piston removed inside the mask
  r.unwrapper = result.unwrapper;
  std::vector<double> z = ZernikeCoefficients(r.phase_unwrapped, r.mask, grid,
                                              0.5 * scene.relay.beam_diameter, request.num_zernike);
  for (double& c : z) c /= kTwoPi;
  r.zernike_waves = z;
  r.algorithm = result.summary.algorithm;
  r.misfit = result.summary.misfit;
  r.termination = result.summary.termination;
  r.iterations = result.summary.iterations;
  r.initial_cost = result.summary.initial_cost;
  r.final_cost = result.summary.final_cost;
  r.seconds = result.summary.seconds;
  r.cost_history = result.summary.cost_history;
  r.provenance = provenance;
  for (const Plane& plane : planes) {
    r.plane_names.push_back(plane.name);
    r.unusable_pixels.push_back(plane.unusable_pixels);
    r.edge_light.push_back(plane.edge_light);
  }
  // What the solver saw, so that the retrieval can be checked without nlcs.
  const std::vector<SensorChannel>& channels = sensor.sensor().channels();
  NLCS_CHECK(channels.size() == planes.size(), channels.size(), " channels, ", planes.size(), " planes");
  for (size_t c = 0; c < planes.size(); ++c) {
    const Plane& p = planes[c];
    r.solver_planes.push_back({p.name, p.focal, p.focal ? 0.0 : p.z_eff, channels[c].scale.value_or(0.0),
                               p.focal ? p.focal_distance : 0.0, p.amplitude, p.weight, p.electrons,
                               p.cell_variance});
  }
  r.pupil_amplitude = sensor.pupil();
  r.warnings = std::move(warnings);

  std::optional<RealArray<double>> truth_on_grid;
  if (frames.truth) {
    truth_on_grid = SampleScaled(*frames.truth, grid, 1.0);
    const PhaseResidual residual = ComparePhase(result.raw, *truth_on_grid, r.mask, grid);
    r.residual = residual.residual;
    r.residual_rms_waves = residual.rms_rad / kTwoPi;
    r.residual_rms_waves_no_tilt = residual.rms_rad_no_tilt / kTwoPi;
  }

  if (!request.png_dir.empty()) {
    CreateOutputFolder(request.png_dir, "picture folder");
    const std::string dir = request.png_dir + "/";
    const auto picture = [&](const char* name) {
      return OutputTarget{dir + name, request.force, request.inputs, "picture"};
    };
    // Measured planes: each on its own range (a far plane is much fainter
    // than a near one), as a fraction of its peak, the peak in the title.
    PictureOptions o;
    std::vector<std::string> names, stretched_names;
    std::vector<RealArray<double>> measured, stretched;
    for (size_t c = 0; c < planes.size(); ++c) {
      // Electrons above dark, as the sensor measures them.
      RealArray<double> e = frames.dark == DarkSignal::kInImages
                                ? RealArray<double>(frames.electrons[c] - sensor.sensor().dark_electrons())
                                : frames.electrons[c];
      const double peak = e.maxCoeff();
      if (peak > 0.0) e /= peak;
      measured.push_back(std::move(e));
      names.push_back(Concat(planes[c].name, ": peak ", SignificantDigits(peak, 3), " e-"));
      stretched_names.push_back(planes[c].name);
      stretched.push_back(planes[c].amplitude.square());
    }
    o.title = "measured planes (detector frame), each over its own peak";
    o.units = "of peak";
    o.min = 0.0;
    o.max = 1.0;
    o.pitch = scene.detector.pixel_pitch;
    WritePictureRow(picture("measured.png"), measured, names, o);
    o = PictureOptions{};
    o.title = "stretched by S onto the common grid (each plane's power is 1)";
    o.units = "per sample";
    o.pitch = grid.dx;
    WritePictureRow(picture("stretched.png"), stretched, stretched_names, o);
    o = PictureOptions{};
    o.pitch = grid.dx;
    o.mask = &r.mask;
    o.units = "rad";
    o.title = "retrieved phase (wrapped)";
    o.colormap = Colormap::kTwilight;
    o.min = -kPi;
    o.max = kPi;
    o.bar_ticks = {-kPi, 0.0, kPi};
    o.bar_tick_labels = {"-pi", "0", "pi"};
    WritePicture(picture("retrieved-wrapped.png"), r.phase_wrapped, o);
    o.bar_ticks.clear();
    o.bar_tick_labels.clear();
    o.colormap = Colormap::kViridis;
    // Truth and retrieved on one range, so that they compare by eye.
    std::optional<RealArray<double>> truth;
    o.min.reset();
    o.max.reset();
    if (truth_on_grid) {
      const double truth_piston = (*truth_on_grid * r.mask).sum() / r.mask.sum();
      truth = RealArray<double>((*truth_on_grid - truth_piston) * r.mask);
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (const RealArray<double>* a : {&r.phase_unwrapped, &*truth}) {
        for (Eigen::Index k = 0; k < a->size(); ++k) {
          if (!(r.mask.data()[k] > 0.5) || !std::isfinite(a->data()[k])) continue;
          lo = std::min(lo, a->data()[k]);
          hi = std::max(hi, a->data()[k]);
        }
      }
      if (lo < hi) {
        o.min = lo;
        o.max = hi;
      }
    }
    o.title = "retrieved phase (unwrapped, piston removed)";
    WritePicture(picture("retrieved.png"), r.phase_unwrapped, o);
    if (truth) {
      o.title = "truth phase (piston removed), the range of the retrieved";
      WritePicture(picture("truth.png"), *truth, o);
      o.min.reset();
      o.max.reset();
      o.title = Concat("residual: ", SignificantDigits(r.residual_rms_waves * kTwoPi, 3), " rad RMS (",
                       SignificantDigits(r.residual_rms_waves, 3), " waves)");
      o.colormap = Colormap::kRedBlue;
      WritePicture(picture("residual.png"), *r.residual, o);
    }
  }
  if (!request.fits_dir.empty()) WriteFitsImages(request, sensor, frames, r);
  return r;
}


using FitsKeys = std::vector<std::pair<std::string, std::string>>;

// Numbers in full (17 significant digits), so a key reads back as written.
std::string Exact(double v) { return Concat(std::setprecision(17), v); }

// The keys every nlcs FITS image carries: what made it (the result's
// provenance), the scene and input, the wavelength.
FitsKeys CommonKeys(const RetrieveRequest& request, const ResultRecord& r) {
  std::string date = r.provenance.utc_time;
  if (!date.empty() && date.back() == 'Z') date.pop_back();  // FITS DATE is UTC without a zone letter
  FitsKeys k = {{"ORIGIN", "nlcs"},
                {"CREATOR", Concat("nlcs ", r.provenance.nlcs_version)},
                {"NLCSVER", r.provenance.nlcs_version},
                {"GITCOMMT", r.provenance.git_commit},
                {"DATE", date},
                {"CMDLINE", r.provenance.command_line},
                {"OBJECT", r.scene_name},
                {"SCENE", request.scene_path.value_or(request.dataset_path + ":/entry/scene")},
                {"INPUT", r.input_path},
                {"FRAME", Concat(r.frame)},
                {"WAVELEN", Exact(r.wavelength)}};
  for (size_t s = 0; s < r.provenance.seeds.size(); ++s) {
    k.emplace_back(Concat("SEEDNAM", s + 1), r.provenance.seeds[s].first);
    k.emplace_back(Concat("SEED", s + 1), Concat(r.provenance.seeds[s].second));
  }
  return k;
}

// A linear WCS in metres: FITS pixel (p1, p2) is at x = (p1 - CRPIX1) CDELT1,
// y = (p2 - CRPIX2) CDELT2, the optical axis at (0, 0).
void AddWcs(FitsKeys* k, int axes, double crpix1, double crpix2, double pitch) {
  k->insert(k->end(), {{"WCSAXES", Concat(axes)},
                       {"CTYPE1", "X"},
                       {"CTYPE2", "Y"},
                       {"CUNIT1", "m"},
                       {"CUNIT2", "m"},
                       {"CRPIX1", Exact(crpix1)},
                       {"CRPIX2", Exact(crpix2)},
                       {"CRVAL1", "0.0"},
                       {"CRVAL2", "0.0"},
                       {"CDELT1", Exact(pitch)},
                       {"CDELT2", Exact(pitch)},
                       {"PIXSCALE", Exact(pitch)}});
  if (axes == 3) {
    k->insert(k->end(), {{"CTYPE3", "PLANE"}, {"CRPIX3", "1.0"}, {"CRVAL3", "1.0"}, {"CDELT3", "1.0"}});
  }
  k->emplace_back("COMMENT", "PIXSCALE: sample pitch (m); WAVELEN: wavelength (m); x, y in m, the axis at 0");
}

void WriteFitsImages(const RetrieveRequest& request, const PhaseSensor& sensor, const ChannelFrames& frames,
                     const ResultRecord& r) {
  CreateOutputFolder(request.fits_dir, "FITS folder");
  const auto target = [&](const std::string& name) {
    return OutputTarget{(std::filesystem::path(request.fits_dir) / name).string(), request.force, request.inputs,
                        "FITS image"};
  };
  const Grid& grid = r.grid;
  const FitsKeys common = CommonKeys(request, r);
  // On the retrieval grid (the relay pupil): sample (i, j) at (X(j), Y(i)).
  const auto pupil_keys = [&](const char* bunit, const char* what, int axes) {
    FitsKeys k = common;
    k.insert(k.begin(), {{"EXTNAME", what}, {"BUNIT", bunit}});
    AddWcs(&k, axes, grid.nx / 2 + 1.0, grid.ny / 2 + 1.0, grid.dx);
    return k;
  };
  FitsKeys k = pupil_keys("rad", "PHASE", 2);
  k.emplace_back("COMMENT", "retrieved pupil phase, unwrapped, piston removed inside the pupil, 0 outside");
  k.emplace_back("UNWRAP", r.unwrapper);
  WriteFitsImage(target("phase.fits"), r.phase_unwrapped, -64, k);
  k = pupil_keys("rad", "PHASEWRP", 2);
  k.emplace_back("COMMENT", "retrieved pupil phase, wrapped to (-pi, pi]");
  WriteFitsImage(target("phase-wrapped.fits"), r.phase_wrapped, -64, k);
  if (r.residual) {
    k = pupil_keys("rad", "RESIDUAL", 2);
    k.emplace_back("COMMENT", "retrieved minus truth phase, piston removed");
    k.emplace_back("RMSWAVES", Exact(r.residual_rms_waves));
    k.emplace_back("RMSNOTT", Exact(r.residual_rms_waves_no_tilt));
    WriteFitsImage(target("residual.fits"), *r.residual, -64, k);
  }
  k = pupil_keys("", "PUPILAMP", 2);
  k.emplace_back("COMMENT", "the pupil amplitude the solver imposed");
  WriteFitsImage(target("pupil-amplitude.fits"), r.pupil_amplitude, -64, k);
  // The stretched planes: cubes over channels, as /entry/solver_input.
  std::vector<RealArray<double>> amplitude, weight;
  for (const char* name : {"stretched.fits", "stretched-weight.fits"}) {
    const bool is_weight = name[9] == '-';
    k = pupil_keys("", is_weight ? "WEIGHT" : "STRETCH", r.solver_planes.size() > 1 ? 3 : 2);
    k.emplace_back("COMMENT", is_weight ? "per sample the fraction valid pixels cover (0..1), plane k = channel k"
                                        : "sqrt of the stretched intensity, unit power per plane, plane k = channel k");
    std::vector<RealArray<double>> stack;
    for (size_t p = 0; p < r.solver_planes.size(); ++p) {
      const SolverPlane& plane = r.solver_planes[p];
      stack.push_back(is_weight ? plane.weight : plane.amplitude);
      k.emplace_back(Concat("PLANE", p + 1), plane.name);
      k.emplace_back(Concat("ZEFF", p + 1), Exact(plane.z_eff));
      k.emplace_back(Concat("SCALE", p + 1), Exact(plane.scale));
    }
    k.emplace_back("COMMENT", "PLANEk: channel; ZEFFk: free-space distance (m, 0 at focus); SCALEk: stretch S");
    WriteFitsCube(target(name), stack, -64, k);
  }
  // The measured planes: electrons above dark on each ROI, at the channel's
  // calibrated pixel pitch, the optical axis at the ROI's pixel (n/2, n/2)
  // plus the calibrated shift; the calibrated rotation is in ROTATION.
  const std::vector<SensorChannel>& channels = sensor.sensor().channels();
  for (size_t c = 0; c < channels.size(); ++c) {
    const SensorChannel& ch = channels[c];
    const RealArray<double> e = frames.dark == DarkSignal::kInImages
                                    ? RealArray<double>(frames.electrons[c] - sensor.sensor().dark_electrons())
                                    : frames.electrons[c];
    k = common;
    k.insert(k.begin(), {{"EXTNAME", "MEASURED"}, {"BUNIT", "electron"}});
    AddWcs(&k, 2, ch.roi.size / 2 + 1.0 + ch.axis_x, ch.roi.size / 2 + 1.0 + ch.axis_y, ch.pixel_pitch);
    k.insert(k.end(), {{"COMMENT", "measured plane, electrons above dark, on the detector"},
                       {"CHANNEL", ch.name},
                       {"ROI_X", Concat(ch.roi.x)},
                       {"ROI_Y", Concat(ch.roi.y)},
                       {"ROTATION", Exact(ch.rotation * 180.0 / kPi)},
                       {"COMMENT", "ROI_X, ROI_Y: detector pixel (0-based) of the ROI's first pixel; ROTATION (deg)"}});
    if (ch.z_eff) k.emplace_back("ZEFF", Exact(*ch.z_eff));
    if (ch.scale) k.emplace_back("SCALE", Exact(*ch.scale));
    WriteFitsImage(target(Concat("measured-", ch.name, ".fits")), e, -64, k);
  }
}

}  // namespace

std::vector<std::string> RetrieveFitsFiles(const SensorLayout& layout) {
  std::vector<std::string> files = {"phase.fits", "phase-wrapped.fits", "residual.fits", "pupil-amplitude.fits",
                                    "stretched.fits", "stretched-weight.fits"};
  for (const ChannelLayout& ch : layout.channels) files.push_back(Concat("measured-", ch.name, ".fits"));
  return files;
}

}  // namespace nlcs
