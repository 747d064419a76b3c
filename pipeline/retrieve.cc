#include "pipeline/retrieve.h"

#include <cmath>
#include <numbers>

#include "io/dataset.h"
#include "io/fits.h"
#include "io/png.h"
#include "core/error.h"
#include "core/files.h"
#include "core/resources.h"
#include "optics/resample.h"
#include "pipeline/measured.h"
#include "optics/unwrap.h"
#include "retrieval/estimate.h"
#include "retrieval/metrics.h"
#include "retrieval/stretch.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/pupil.h"

namespace nlcs {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// The scene's channels must be the dataset's: same names, ROIs and (unless a
// calibrated scene is given on purpose) the same z_eff and S.
void CheckChannels(const SensorLayout& layout, const RunHeader& header, bool strict_optics,
                   const std::string& scene_origin) {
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

RetrievalResult Solve(const std::string& precision, const Grid& grid, double wavelength,
                      const std::vector<Plane>& planes, const RealArray<double>& pupil,
                      const RetrievalOptions& options) {
  if (precision == "float") {
    return MultiPlaneRetrieval<float>(grid, wavelength, planes, pupil, options).Run();
  }
  return MultiPlaneRetrieval<double>(grid, wavelength, planes, pupil, options).Run();
}

void CheckChoice(const char* field, const std::string& value, const auto& choices) {
  std::string list;
  for (const char* c : choices) {
    if (value == c) return;
    list += list.empty() ? Concat("\"", c, "\"") : Concat(" or \"", c, "\"");
  }
  throw InvalidArgument(Concat(field, " = \"", value, "\": must be ", list));
}

}  // namespace

void ValidateRetrieveRequest(const RetrieveRequest& request) {
  CheckChoice("retrieve unwrap", request.unwrap, kUnwrapChoices);
  CheckChoice("retrieve precision", request.precision, kPrecisionChoices);
}

namespace {

// Channel images from any input, ready for the retrieval.
struct ChannelFrames {
  std::string input;                        // where they came from (messages, result)
  std::vector<RealArray<double>> electrons;  // per channel ROI: electrons, bias and dark removed
  std::vector<std::string> origins;         // per channel: where, for messages
  std::vector<double> pitch;                // per channel: detector pixel pitch, m
  std::optional<Image> truth;               // pupil phase (rad) when the input holds it
};

ResultRecord RetrieveImages(const RetrieveRequest& request, const Scene& scene,
                            const SensorLayout& layout, const ChannelFrames& frames,
                            const Provenance& provenance);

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
  const SensorLayout layout = DeriveLayout(scene);
  CheckChannels(layout, header, !request.scene_path.has_value(),
                request.scene_path.value_or(stored_origin));
  // Electrons above bias -> minus the dark signal.
  const double dark = scene.detector.DarkElectrons();
  ChannelFrames frames;
  frames.input = request.dataset_path;
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    frames.electrons.push_back(run.ChannelImage(static_cast<int>(c), request.frame) - dark);
    frames.pitch.push_back(header.channels[c].pitch);
    frames.origins.push_back(Concat(request.dataset_path, ":/entry/channels/", layout.channels[c].name,
                                    "/data: frame ", request.frame));
  }
  if (run.has_truth()) {
    frames.truth = Image(header.pupil_grid);
    frames.truth->data = run.TruthPhase(request.frame);
  }
  ResultRecord r = RetrieveImages(request, scene, layout, frames, provenance);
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
  const SensorLayout layout = DeriveLayout(scene);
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
  // ADU -> electrons: minus the dark frame (which holds bias and dark signal),
  // or minus the scene's bias and mean dark signal.
  std::vector<RealArray<double>> electrons;
  for (size_t k = 0; k < num_files; ++k) {
    const RealArray<double> adu = read(request.fits_paths[k], k);
    if (!request.dark_paths.empty()) {
      electrons.push_back((adu - read(request.dark_paths[k], k)) * det.gain);
    } else {
      electrons.push_back((adu - det.bias) * det.gain - det.DarkElectrons());
    }
  }
  ChannelFrames frames;
  frames.pitch.assign(num_channels, det.pixel_pitch);
  for (size_t k = 0; k < num_files; ++k) {
    frames.input += Concat(k ? " " : "", request.fits_paths[k]);
  }
  for (size_t c = 0; c < num_channels; ++c) {
    const Roi& r = layout.channels[c].roi;
    if (whole) {
      // The ROI cut of the dataset writer: row i of the ROI is detector row r.y + i; off-chip is 0.
      RealArray<double> roi = RealArray<double>::Zero(r.size, r.size);
      for (int i = 0; i < r.size; ++i) {
        const int y = r.y + i;
        if (y < 0 || y >= det.ny) continue;
        for (int j = 0; j < r.size; ++j) {
          const int x = r.x + j;
          if (x >= 0 && x < det.nx) roi(i, j) = electrons[0](y, x);
        }
      }
      frames.electrons.push_back(std::move(roi));
      frames.origins.push_back(Concat(request.fits_paths[0], ": channel ", layout.channels[c].name,
                                      " (ROI x ", r.x, ", y ", r.y, ", ", r.size, " pixels)"));
    } else {
      frames.electrons.push_back(std::move(electrons[c]));
      frames.origins.push_back(Concat(request.fits_paths[c], " (channel ", layout.channels[c].name, ")"));
    }
  }
  ResultRecord r = RetrieveImages(request, scene, layout, frames, provenance);
  r.frame = 0;
  return r;
}

namespace {

ResultRecord RetrieveImages(const RetrieveRequest& request, const Scene& scene,
                            const SensorLayout& layout, const ChannelFrames& frames,
                            const Provenance& provenance) {
  const double saturation = SaturationElectrons(scene.detector);
  std::vector<MeasuredChannel> channels;
  std::vector<RealArray<double>> measured;
  for (size_t c = 0; c < layout.channels.size(); ++c) {
    const ChannelLayout& ch = layout.channels[c];
    const RealArray<double>& image = frames.electrons[c];
    if (!image.allFinite()) {
      throw IoError(Concat(frames.origins[c], " holds NaN or infinite pixels"));
    }
    measured.push_back(image);
    channels.push_back({ch.name, image, frames.pitch[c], ch.optics.z_eff, ch.optics.scale,
                        ch.optics.fraunhofer_distance, saturation});
    ApplyCalibration(scene.calibration, c, &channels.back());
  }
  const Grid grid = RetrievalGrid(scene);
  const std::string algorithm = request.algorithm.value_or(scene.retrieval.algorithm);
  CheckResources(EstimateRetrieval(grid.nx, static_cast<int>(channels.size()), algorithm, request.precision),
                 "the retrieval", request.png_dir, request.force);
  std::vector<Plane> planes;
  try {
    planes = StretchToCommonGrid(channels, grid, scene.source.wavelength);
  } catch (const InvalidArgument& e) {
    throw IoError(Concat(frames.input, ": ", e.what()));
  }
  const RealArray<double> pupil = TelescopePupil(scene.telescope, scene.relay.beam_diameter, grid);
  RetrievalOptions options;
  options.algorithm = algorithm;
  options.iterations = request.iterations.value_or(scene.retrieval.iterations);
  const RetrievalResult result =
      Solve(request.precision, grid, scene.source.wavelength, planes, pupil, options);

  ResultRecord r;
  r.scene_name = scene.name;
  r.scene_toml = SceneToToml(scene);
  r.input_path = frames.input;
  r.grid = grid;
  r.wavelength = scene.source.wavelength;
  r.mask = (pupil > 0.999).cast<double>();
  r.amplitude = result.amplitude;
  r.precision = request.precision;
  r.unwrap = request.unwrap;
  if (result.phase_is_wrapped) {
    r.phase_wrapped = result.phase;
    if (request.unwrap == "least-squares") {
      UnwrapSummary unwrap;
      r.phase_unwrapped = UnwrapLeastSquares(result.phase, r.mask, {}, &unwrap);
      r.unwrapper = Concat("Ghiglia & Romero 1994 (weighted least squares, ", unwrap.message, ")");
    } else {
      r.phase_unwrapped = UnwrapReliability(result.phase, r.mask);
      r.unwrapper = "Herraez et al. 2002 (reliability sorting)";
    }
  } else {
    r.phase_unwrapped = (result.phase * r.mask);
    r.phase_wrapped = WrapPhase(result.phase) * r.mask;
    r.unwrapper = "none needed (L-BFGS works on the continuous phase)";
  }
  // Piston out, inside the pupil.
  const double piston = (r.phase_unwrapped * r.mask).sum() / r.mask.sum();
  r.phase_unwrapped = (r.phase_unwrapped - piston) * r.mask;
  std::vector<double> z = ZernikeCoefficients(r.phase_unwrapped, r.mask, grid,
                                              0.5 * scene.relay.beam_diameter, request.num_zernike);
  for (double& c : z) c /= kTwoPi;
  r.zernike_waves = z;
  r.algorithm = result.summary.algorithm;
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
  r.warnings = PlaneWarnings(planes);

  std::optional<RealArray<double>> truth_on_grid;
  if (frames.truth) {
    truth_on_grid = SampleScaled(*frames.truth, grid, 1.0);
    const PhaseResidual residual = ComparePhase(result.phase, *truth_on_grid, r.mask, grid);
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
    PictureOptions o;
    std::vector<std::string> names;
    std::vector<RealArray<double>> stretched;
    for (size_t c = 0; c < planes.size(); ++c) {
      names.push_back(planes[c].name);
      stretched.push_back(planes[c].amplitude.square());
    }
    o.title = "measured planes (detector frame)";
    o.units = "e-";
    WritePictureRow(picture("measured.png"), measured, names, o);
    o.title = "stretched by S onto the common grid";
    o.units = "norm.";
    WritePictureRow(picture("stretched.png"), stretched, names, o);
    o = PictureOptions{};
    o.mask = &r.mask;
    o.units = "rad";
    o.title = "retrieved phase (wrapped)";
    o.colormap = Colormap::kTwilight;
    WritePicture(picture("retrieved-wrapped.png"), r.phase_wrapped, o);
    o.colormap = Colormap::kViridis;
    o.title = "retrieved phase (unwrapped, piston removed)";
    WritePicture(picture("retrieved.png"), r.phase_unwrapped, o);
    if (truth_on_grid) {
      const double truth_piston = (*truth_on_grid * r.mask).sum() / r.mask.sum();
      o.title = "truth phase (piston removed)";
      WritePicture(picture("truth.png"), (*truth_on_grid - truth_piston) * r.mask, o);
      o.title = Concat("residual: ", r.residual_rms_waves, " waves RMS");
      o.colormap = Colormap::kRedBlue;
      WritePicture(picture("residual.png"), *r.residual, o);
    }
  }
  return r;
}

}  // namespace
}  // namespace nlcs
