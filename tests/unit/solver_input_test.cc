// The result file's /entry/solver_input (issue 19, item 7): the planes and
// pupil amplitude stored are the ones the solver saw, so a retrieval can be
// rerun from the file alone.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "core/files.h"
#include "io/dataset.h"
#include "io/result.h"
#include "optics/unwrap.h"
#include "pipeline/retrieve.h"
#include "pipeline/simulate.h"
#include "retrieval/solver.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "test_util.h"

namespace nlcs {
namespace {

// The lab scene, small: a 96-sample pupil, a 128-sample retrieval grid.
const std::vector<std::string> kSmall = {"simulation.pupil_samples=96", "simulation.pixel_oversample=1",
                                         "retrieval.grid=128"};

TEST_CASE("the result's solver input is the sensor's stretch of the dataset, and reruns to the stored phase") {
  const test::ScratchFolder dir("solver-input");
  const std::string scene_path = std::string(NLCS_SOURCE_DIR) + "/scenes/lab-f500.toml";
  const Scene scene = LoadScene(scene_path, kSmall);
  const std::string run_path = dir / "run.h5", result_path = dir / "result.h5";
  SimulateToFile(scene, OutputTarget{run_path, false, {}, "dataset"}, 1, false, Provenance{});

  RetrieveRequest request;
  request.dataset_path = run_path;
  request.scene_path = scene_path;
  request.overrides = kSmall;
  request.algorithm = "gs";
  request.iterations = 25;
  WriteResult({result_path, false, {}, "result"}, RetrieveFromDataset(request, Provenance{}));
  const ResultRecord stored = ReadResult(result_path);

  // The planes, bit for bit: the sensor's own stretch of the dataset's frame 0.
  const Sensor sensor(scene);
  const RunReader run(run_path);
  std::vector<RealArray<double>> electrons;
  for (size_t c = 0; c < sensor.channels().size(); ++c) electrons.push_back(run.ChannelImage(static_cast<int>(c), 0));
  const std::vector<Plane> planes = sensor.Stretch(electrons);
  REQUIRE(stored.solver_planes.size() == planes.size());
  CHECK(stored.grid.SameAs(sensor.grid()));
  CHECK((stored.pupil_amplitude == sensor.pupil()).all());
  for (size_t c = 0; c < planes.size(); ++c) {
    const SolverPlane& s = stored.solver_planes[c];
    CAPTURE(s.name);
    CHECK(s.name == planes[c].name);
    CHECK(!s.focal);
    CHECK(s.z_eff == planes[c].z_eff);
    CHECK(s.scale == *sensor.channels()[c].scale);
    CHECK((s.amplitude == planes[c].amplitude).all());
    CHECK((s.weight == planes[c].weight).all());
    CHECK((s.electrons == planes[c].electrons).all());
    CHECK(s.cell_variance == planes[c].cell_variance);
    CHECK(s.cell_variance > 0.0);  // the lab scene's camera has read noise
  }

  // The rerun from the file alone: the same solver, options and planes.
  std::vector<Plane> from_file;
  for (const SolverPlane& s : stored.solver_planes) {
    Plane p;
    p.name = s.name;
    p.z_eff = s.z_eff;
    p.amplitude = s.amplitude;
    p.weight = s.weight;
    from_file.push_back(std::move(p));
  }
  RetrievalOptions options;
  options.algorithm = "gs";
  options.iterations = 25;
  options.fft_rigor = FftRigor::kEstimate;
  const RetrievalResult rerun =
      MultiPlaneRetrieval<double>(stored.grid, stored.wavelength, from_file, stored.pupil_amplitude, options).Run();
  REQUIRE(rerun.phase_is_wrapped);
  CHECK(rerun.summary.iterations == stored.iterations);
  CHECK(rerun.summary.final_cost == doctest::Approx(stored.final_cost).epsilon(1e-9));
  // The rerun plans its FFTs by estimate, the pipeline by measurement: the
  // two differ only in rounding (1e-16 per transform), which 25 iterations
  // of 8 transforms each do not raise anywhere near 1e-9 rad.
  const RealArray<double> difference = WrapPhase(rerun.phase - stored.phase_wrapped);
  double worst = 0.0;
  for (Eigen::Index k = 0; k < difference.size(); ++k) {
    if (stored.mask.data()[k] > 0.5) worst = std::max(worst, std::abs(difference.data()[k]));
  }
  MESSAGE("rerun from the stored planes: largest phase difference inside the pupil ", worst, " rad");
  CHECK(worst < 1e-9);
  // And the file's planes are not a copy of anything trivially equal: a
  // rerun without the pupil amplitude gives another phase.
  options.use_pupil_amplitude = false;
  const RetrievalResult other =
      MultiPlaneRetrieval<double>(stored.grid, stored.wavelength, from_file, stored.pupil_amplitude, options).Run();
  CHECK(std::abs(other.summary.final_cost - stored.final_cost) > 1e-6 * stored.final_cost);

  // Without images (nlcs info) the per-plane numbers, not the stacks.
  const ResultRecord brief = ReadResult(result_path, false);
  REQUIRE(brief.solver_planes.size() == planes.size());
  CHECK(brief.solver_planes[0].z_eff == planes[0].z_eff);
  CHECK(brief.solver_planes[0].amplitude.size() == 0);
  CHECK(brief.solver_planes[0].electrons.size() == 0);
  CHECK(brief.solver_planes[0].cell_variance == planes[0].cell_variance);
  CHECK(brief.pupil_amplitude.size() == 0);
}

}  // namespace
}  // namespace nlcs
