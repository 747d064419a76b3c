// The real-time reconstructor (issue 7, retrieval/realtime.h) on the
// lab-like loop scene: frozen-flow frames made by the simulator's exact
// Collins route, read through the binned camera, reconstructed on 128^2 in
// float with 5 warm-started GS iterations per frame; the result is compared
// with the truth resampled onto the grid, and the path is checked to
// allocate nothing per frame and to give the same frames on two threads.
#include <doctest/doctest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <new>

#include "core/error.h"
#include "optics/resample.h"
#include "retrieval/realtime.h"
#include "scene/parse.h"
#include "sensor/sensor.h"
#include "sim/system.h"

using namespace nlcs;

// Every allocation of this test program is counted, so that a frame can be
// shown to allocate nothing.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

constexpr int kFrames = 30;

struct Fixture {
  Scene scene = LoadScene(Source("scenes/loop-lab.toml"));
  SystemSimulator sim{scene, kFrames};
  Sensor sensor{scene};
  Grid grid = sensor.grid();
  RealArray<double> pupil = sensor.pupil();
  RealtimeRetrieval retrieval{grid, scene.source.wavelength, sensor.RealtimeChannels(), pupil};

  // Frame k's noiseless channel images as floats, and its truth at the pupil samples.
  std::vector<std::vector<float>> Images(int k) const {
    std::vector<std::vector<float>> out;
    for (const RealArray<double>& roi : sim.ChannelElectrons(sim.PupilPhase(k))) {
      out.emplace_back(roi.data(), roi.data() + roi.size());
    }
    return out;
  }
  Eigen::VectorXd Truth(int k) const {
    Image truth(sim.pupil_grid());
    truth.data = sim.PupilPhase(k);
    const RealArray<double> on_grid = SampleScaled(truth, grid, 1.0);
    Eigen::VectorXd v(static_cast<Eigen::Index>(retrieval.pupil_samples().size()));
    for (size_t i = 0; i < retrieval.pupil_samples().size(); ++i) v(i) = on_grid.data()[retrieval.pupil_samples()[i]];
    return v.array() - v.mean();
  }
};

std::vector<const float*> Pointers(const std::vector<std::vector<float>>& images) {
  std::vector<const float*> p;
  for (const auto& i : images) p.push_back(i.data());
  return p;
}

double RmsWaves(const Eigen::VectorXd& v) { return std::sqrt(v.squaredNorm() / v.size()) / (2 * M_PI); }

}  // namespace

TEST_CASE("real-time path tracks frozen-flow turbulence at 5 warm-started float iterations, allocating nothing") {
  Fixture f;
  auto w = f.retrieval.NewWorkspace();
  Eigen::VectorXf phase;
  std::vector<std::vector<std::vector<float>>> frames;
  for (int k = 0; k < kFrames; ++k) frames.push_back(f.Images(k));
  std::string curve;
  double worst = 0.0, truth_rms = 0.0;
  long allocations = 0;
  for (int k = 0; k < kFrames; ++k) {
    const std::vector<const float*> images = Pointers(frames[k]);
    const long before = g_allocations.load();
    REQUIRE(f.retrieval.Reconstruct(*w, images.data(), phase));
    if (k > 0) allocations += g_allocations.load() - before;
    const Eigen::VectorXd truth = f.Truth(k);
    const double error = RmsWaves(phase.cast<double>() - truth);
    curve += Concat(k % 10 == 0 ? "\n  " : " ", error);
    truth_rms = std::max(truth_rms, RmsWaves(truth));
    if (k >= 5) worst = std::max(worst, error);
  }
  MESSAGE("turbulence up to ", truth_rms, " waves RMS; reconstruction error (waves RMS) per frame:", curve);
  // The goal: residual <= 0.05 waves. Measured worst from frame 5 on: see MESSAGE.
  CHECK(worst <= 0.05);
  // Frame 0 (cold) unwraps with Herraez, which allocates; no later frame does.
  CHECK(allocations == 0);
}

TEST_CASE("real-time pipeline: two workers give each frame exactly what one workspace per parity gives") {
  Fixture f;
  constexpr int kRun = 8;
  std::vector<std::vector<std::vector<float>>> frames;
  for (int k = 0; k < kRun; ++k) frames.push_back(f.Images(k));
  // Reference: worker k % 2 warm-starts from frame k - 2.
  std::vector<std::unique_ptr<RealtimeRetrieval::Workspace>> ws;
  ws.push_back(f.retrieval.NewWorkspace());
  ws.push_back(f.retrieval.NewWorkspace());
  std::vector<Eigen::VectorXf> expected(kRun);
  for (int k = 0; k < kRun; ++k) {
    const std::vector<const float*> images = Pointers(frames[k]);
    REQUIRE(f.retrieval.Reconstruct(*ws[k % 2], images.data(), expected[k]));
  }
  RealtimePipeline pipeline(f.retrieval, 2);
  Eigen::VectorXf got;
  int next = 0;
  for (int k = 0; k < kRun; ++k) {
    const std::vector<const float*> images = Pointers(frames[k]);
    if (k >= 2) {
      REQUIRE(pipeline.Collect(got));
      CHECK((got - expected[next]).cwiseAbs().maxCoeff() == 0.0f);
      ++next;
    }
    pipeline.Submit(images.data());
  }
  while (next < kRun) {
    REQUIRE(pipeline.Collect(got));
    CHECK((got - expected[next]).cwiseAbs().maxCoeff() == 0.0f);
    ++next;
  }
  CHECK_THROWS_AS(pipeline.Collect(got), std::logic_error);
}

TEST_CASE("real-time path refuses bad channels and reports a dark frame") {
  Fixture f;
  std::vector<RealtimeChannel> channels = f.sensor.RealtimeChannels();
  channels[1].scale = 0.0;
  CHECK_THROWS_WITH_AS(RealtimeRetrieval(f.grid, 633e-9, channels, f.pupil), doctest::Contains("z250"),
                       InvalidArgument);
  RealtimeOptions bad;
  bad.iterations = 0;
  CHECK_THROWS_WITH_AS(bad.Validate(), doctest::Contains("realtime.iterations = 0"), InvalidArgument);
  auto w = f.retrieval.NewWorkspace();
  std::vector<std::vector<float>> dark = f.Images(0);
  std::fill(dark[2].begin(), dark[2].end(), 0.0f);
  const std::vector<const float*> images = Pointers(dark);
  Eigen::VectorXf phase;
  CHECK_FALSE(f.retrieval.Reconstruct(*w, images.data(), phase));
}

// A channel rotated by 1.5 degrees about an axis 2 pixels off its ROI
// centre (the simulator turns its image): the real-time path built from the
// calibrated scene (its sparse rotated stretch) tracks the frames as well as
// on the unrotated sensor, and allocates nothing per frame; built as if the
// channel were not rotated, it does worse.
TEST_CASE("real-time path undoes a calibrated channel rotation, allocating nothing per frame") {
  constexpr int kRun = 12;
  const std::vector<std::string> calibrated = {"calibration.rotation = [0, \"1.5 deg\", 0, 0]",
                                               "calibration.shift_x = [0, 2, 0, 0]"};
  const Scene rotated = LoadScene(Source("scenes/loop-lab.toml"), calibrated);
  const SystemSimulator sim(rotated, kRun);
  Scene unaware = rotated;
  unaware.calibration.rotation.clear();
  auto worst_error = [&](const SystemSimulator& frames, const Scene& sensor_scene, long* allocations) {
    const Sensor sensor(sensor_scene);
    const RealtimeRetrieval retrieval(sensor.grid(), sensor.wavelength(), sensor.RealtimeChannels(), sensor.pupil());
    auto w = retrieval.NewWorkspace();
    Eigen::VectorXf phase;
    double worst = 0.0;
    for (int k = 0; k < kRun; ++k) {
      std::vector<std::vector<float>> images;
      for (const RealArray<double>& roi : frames.ChannelElectrons(frames.PupilPhase(k))) {
        images.emplace_back(roi.data(), roi.data() + roi.size());
      }
      const std::vector<const float*> pointers = Pointers(images);
      const long before = g_allocations.load();
      REQUIRE(retrieval.Reconstruct(*w, pointers.data(), phase));
      if (k > 0 && allocations) *allocations += g_allocations.load() - before;
      Image truth(frames.pupil_grid());
      truth.data = frames.PupilPhase(k);
      const RealArray<double> on_grid = SampleScaled(truth, sensor.grid(), 1.0);
      Eigen::VectorXd t(static_cast<Eigen::Index>(retrieval.pupil_samples().size()));
      for (size_t i = 0; i < retrieval.pupil_samples().size(); ++i) t(i) = on_grid.data()[retrieval.pupil_samples()[i]];
      t.array() -= t.mean();
      if (k >= 5) worst = std::max(worst, RmsWaves(phase.cast<double>() - t));
    }
    return worst;
  };
  Fixture f;
  const double plain = worst_error(f.sim, f.scene, nullptr);
  long allocations = 0;
  const double undone = worst_error(sim, rotated, &allocations);
  const double ignored = worst_error(sim, unaware, nullptr);
  MESSAGE("worst error from frame 5 (waves RMS): unrotated sensor ", plain, ", rotated channel undone ", undone,
          ", rotation ignored ", ignored);
  // The goal for this path, and no worse than 10 % above the unrotated sensor.
  CHECK(undone <= 0.05);
  CHECK(undone <= 1.10 * plain);
  CHECK(ignored > undone);
  CHECK(allocations == 0);
}
