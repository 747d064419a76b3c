// The retrieval pipeline on a dataset or FITS lab frames: the scene's sensor
// (sensor/sensor.h: counts -> dark/bias/ROI -> calibrated geometry -> stretch
// by S onto one grid -> multi-plane retrieval -> unwrap -> piston) ->
// Zernike (-> residual against truth when the dataset has it). Used by
// `nlcs retrieve` and `nlcs run`.
#pragma once

#include <optional>
#include <string>

#include "core/progress.h"
#include "io/result.h"
#include "optics/resample.h"
#include "retrieval/solver.h"
#include "scene/scene.h"
#include "sensor/sensor.h"

namespace nlcs {

struct RetrieveRequest {
  std::string dataset_path;
  std::optional<std::string> scene_path;  // a (calibrated) scene instead of the stored one
  std::vector<std::string> overrides;     // --set on the scene
  int frame = 0;
  std::optional<std::string> algorithm;   // overrides retrieval.algorithm
  std::optional<std::string> misfit;      // overrides retrieval.misfit
  std::optional<int> iterations;          // overrides retrieval.iterations
  std::string png_dir;                    // empty = no pictures
  // FITS images of the result (RetrieveFitsFiles) go here; empty = none.
  std::string fits_dir;
  int num_zernike = 36;
  // How a wrapped (GS) phase is unwrapped: "reliability" (Herraez et al. 2002)
  // or "least-squares" (weighted DCT/CG, Ghiglia & Romero 1994). L-BFGS
  // returns a continuous phase, which needs neither.
  std::string unwrap = "reliability";
  // Arithmetic of the retrieval solver: "double" or "float".
  std::string precision = "double";
  // Lab frames (RetrieveFromFits): one whole detector frame in ADU, or one ROI
  // image per channel in the scene's channel order; optional dark frames of
  // the same shapes (in ADU, holding bias and dark signal).
  std::vector<std::string> fits_paths;
  std::vector<std::string> dark_paths;
  // Every file the command reads (the paths above, the scene's includes):
  // no picture is written over one of them.
  std::vector<std::string> inputs;
  // --force: replace existing pictures, and retrieve even where the memory
  // estimate (retrieval/estimate.h) exceeds what the machine has.
  bool force = false;
  // When given, hears the solver's iterations and cost per stage
  // (RetrievalOptions::progress).
  ProgressSink progress;
};

// The pictures a retrieval writes into RetrieveRequest::png_dir; the last
// two only when the input holds the truth.
inline constexpr const char* kRetrievePictures[] = {"measured.png", "stretched.png", "retrieved-wrapped.png",
                                                    "retrieved.png", "truth.png", "residual.png"};

// The FITS images a retrieval writes into RetrieveRequest::fits_dir, for
// the channels of `layout` (docs/fits-output.md): the unwrapped and wrapped
// phase, the residual (only when the input holds the truth), the pupil
// amplitude, the stretched planes and their weights (cubes, one plane per
// channel), and each channel's measured plane.
std::vector<std::string> RetrieveFitsFiles(const SensorLayout& layout);

// The accepted values of RetrieveRequest::unwrap and ::precision are the
// sensor's kUnwrapChoices and kPrecisionChoices (sensor/sensor.h).
// Throws InvalidArgument naming the field, its value and the choices.
void ValidateRetrieveRequest(const RetrieveRequest& request);

// The --fits / --dark file counts against the scene's `num_channels`:
// InvalidArgument unless one whole frame or one ROI image per channel is
// given, with as many darks (or none).
void ValidateFitsRequest(const RetrieveRequest& request, size_t num_channels);

// Throws IoError / SceneError / InvalidArgument with one clear line: a
// missing channel, wrong attributes, an all-zero or NaN image, a scene
// whose channels disagree with the dataset's, or (unless request.force) a
// retrieval whose memory estimate exceeds the machine's, refused before it
// starts.
ResultRecord RetrieveFromDataset(const RetrieveRequest& request, const Provenance& provenance);

// The same from FITS lab frames (request.fits_paths, .dark_paths) and the
// scene they were taken with (request.scene_path, required): ADU -> electrons
// with the dark frame, or with the scene's detector bias and dark current;
// gain from the scene; a whole frame is cut at the scene's ROIs, whose pixel
// (n/2, n/2) (integer division) has the optical axis at its centre (or at
// the calibrated shift from it). Throws
// IoError naming the file for a missing or bad file, a shape that is neither
// the detector's nor the channel's ROI, or NaN pixels.
ResultRecord RetrieveFromFits(const RetrieveRequest& request, const Provenance& provenance);

// The same from channel images in memory (the Python module's retrieve):
// one ROI image per channel in the scene's channel order, in electrons above
// bias (dark kInImages: the sensor removes the mean dark signal) or above a
// dark frame (kRemoved), and the truth pupil phase (rad) when known, for the
// residual. `input` names the images in messages and in the result. Throws
// as RetrieveFromDataset (InvalidArgument for a wrong count or ROI size).
ResultRecord RetrieveFromImages(const RetrieveRequest& request, const Scene& scene,
                                std::vector<RealArray<double>> electrons, DarkSignal dark,
                                const std::optional<Image>& truth, const std::string& input,
                                const Provenance& provenance);

}  // namespace nlcs
