// The hardware layer and the poke journal: plans, the simulated back ends and
// their injected faults, retries, resume, replay.
#include <doctest/doctest.h>
#include <omp.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <algorithm>
#include <memory>
#include <random>
#include <thread>

#include "core/files.h"
#include "hw/acquire.h"
#include "hw/replay.h"
#include "hw/sequencer.h"
#include "hw/simulated.h"
#include "io/fits.h"
#include "io/pokes.h"
#include "scene/detector.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/system.h"
#include "test_util.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

std::string Scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("nlcs-hw-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove(p);
  return p.string();
}

Scene SmallScene() {
  Scene s = LoadScene(std::string(NLCS_SOURCE_DIR) + "/tests/scenes/acquire-small.toml");
  s.turbulence.enabled = false;
  return s;
}

PokeHeader HeaderFor(const Scene& scene, const hw::Camera& camera, const hw::DmDevice& dm,
                     const hw::AcquisitionPlan& plan, int frames) {
  PokeHeader h;
  h.scene_name = scene.name;
  h.scene_toml = SceneToToml(scene);
  h.channels = ChannelRecords(DeriveLayout(scene), scene.detector.pixel_pitch);
  h.detector_nx = camera.sensor_nx();
  h.detector_ny = camera.sensor_ny();
  h.pixel_pitch = camera.pixel_pitch();
  h.bias = camera.bias_adu();
  h.gain = camera.settings().gain;
  h.pattern = plan.pattern;
  h.amplitude = plan.amplitude;
  h.frames_per_poke = frames;
  h.num_actuators = dm.num_actuators();
  h.commands = plan.commands;
  h.patterns = plan.patterns;
  h.provenance = {"test", "none", "hw_test", "2026-01-01T00:00:00Z", {{"simulation.noise_seed", 1}}};
  return h;
}

// A simulated system with its plan, acquiring into `path`.
struct Bench {
  Scene scene = SmallScene();
  SystemSimulator sim{scene, 1};
  hw::SimulatedBench devices;
  hw::AcquisitionPlan plan;
  explicit Bench(std::vector<hw::FaultSpec> faults = {}, hw::PatternKind pattern = hw::PatternKind::kPushPull) {
    hw::SimulatedBenchOptions o;
    o.noise_seed = 3;
    o.faults = std::move(faults);
    devices = hw::MakeSimulatedBench(sim, o);
    hw::PlanOptions p;
    p.pattern = pattern;
    plan = hw::MakePlan(*sim.dm(), sim.BaseCommand(), p);
  }
  PokeHeader Header(int frames) const { return HeaderFor(scene, *devices.camera, *devices.dm, plan, frames); }
};

hw::SequencerOptions Fast(int frames = 2) {
  hw::SequencerOptions o;
  o.frames_per_poke = frames;
  o.settle_time = 0;
  return o;
}

// Every completed poke's frames and applied commands, for exact comparisons.
struct Contents {
  std::vector<std::vector<float>> frames;
  std::vector<Eigen::VectorXd> applied;
};
Contents Read(const std::string& path) {
  const PokeReader r(path);
  Contents c;
  for (int p = 0; p < r.num_completed(); ++p) {
    c.frames.push_back(r.MeanFrame(p));
    c.applied.push_back(r.AppliedCommand(p));
  }
  return c;
}

// A camera that reads whole frames only, as the Aravis camera does: it
// forwards everything to `inner` but AcquireRegions, which stays the base's
// (read the whole frame, cut the regions).
class WholeFrameCamera : public hw::Camera {
 public:
  explicit WholeFrameCamera(hw::Camera& inner) : inner_(inner) {}
  std::string Describe() const override { return inner_.Describe(); }
  int sensor_nx() const override { return inner_.sensor_nx(); }
  int sensor_ny() const override { return inner_.sensor_ny(); }
  double pixel_pitch() const override { return inner_.pixel_pitch(); }
  double bias_adu() const override { return inner_.bias_adu(); }
  double max_adu() const override { return inner_.max_adu(); }
  hw::CameraSettings settings() const override { return inner_.settings(); }
  void Configure(const hw::CameraSettings& settings) override { inner_.Configure(settings); }
  void SetTag(const hw::AcquisitionTag& tag) override { inner_.SetTag(tag); }
  hw::Frame Acquire(double timeout) override { return inner_.Acquire(timeout); }

 private:
  hw::Camera& inner_;
};

// A whole-frame camera whose frames number `bad` (counted from 0 over all
// calls) arrive incomplete, as a lossy GigE link delivers them: the frame is
// read (its counter advances) and reported as a "dropped" fault carrying its
// counter, as the Aravis camera does.
class IncompleteFramesCamera : public WholeFrameCamera {
 public:
  IncompleteFramesCamera(hw::Camera& inner, std::vector<int> bad)
      : WholeFrameCamera(inner), bad_(std::move(bad)) {}
  hw::Frame Acquire(double timeout) override {
    hw::Frame f = WholeFrameCamera::Acquire(timeout);
    if (std::find(bad_.begin(), bad_.end(), calls_++) != bad_.end()) {
      throw hw::DeviceFault("dropped", Concat("frame ", f.sequence, " arrived incomplete"), f.sequence);
    }
    return f;
  }

 private:
  std::vector<int> bad_;
  int calls_ = 0;
};

// Every channel's stored ROI of every completed poke, as the file holds it.
std::vector<std::vector<double>> StoredRois(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group channels = f.OpenGroup("entry").OpenGroup("channels");
  std::vector<std::vector<double>> out;
  for (const std::string& name : channels.StringsAttribute("order")) {
    out.push_back(channels.OpenGroup(name).OpenDataset("data").Read<double>());
  }
  return out;
}

}  // namespace

TEST_CASE("push-pull plan: the flat then each actuator pushed and pulled") {
  const Bench b;
  const int k = b.sim.dm()->num_actuators();
  REQUIRE(b.plan.commands.rows() == 2 * k + 1);
  CHECK(b.plan.patterns.row(0).isZero());
  CHECK(b.plan.patterns(1, 0) == 1.0);
  CHECK(b.plan.patterns(2, 0) == -1.0);
  CHECK(b.plan.patterns.row(1).cwiseAbs().sum() == 1.0);
  // Commands are base + amplitude x pattern exactly as planned (one rounding of a product).
  const Eigen::MatrixXd base = b.plan.commands.row(0).replicate(b.plan.commands.rows(), 1);
  CHECK((b.plan.commands - base - b.plan.amplitude * b.plan.patterns).cwiseAbs().maxCoeff() < 1e-20);
}

TEST_CASE("Hadamard plan: orthogonal +-1 patterns in push-pull pairs") {
  const Bench b({}, hw::PatternKind::kHadamard);
  const int k = b.sim.dm()->num_actuators();  // 32: a power of 2, so the rows are orthogonal
  REQUIRE(b.plan.commands.rows() == 2 * 32 + 1);
  Eigen::MatrixXd pushes(32, k);
  for (int i = 0; i < 32; ++i) pushes.row(i) = b.plan.patterns.row(1 + 2 * i);
  CHECK(pushes.cwiseAbs().minCoeff() == 1.0);
  // Sums of +-1 integers: exact.
  CHECK((pushes * pushes.transpose() - 32.0 * Eigen::MatrixXd::Identity(32, 32)).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("Zernike plan: each mode's DM surface has about the amplitude RMS") {
  Scene scene = SmallScene();
  const SystemSimulator sim(scene, 1);
  hw::PlanOptions o;
  o.pattern = hw::PatternKind::kZernike;
  o.num_modes = 5;
  o.amplitude = 40e-9;
  const hw::AcquisitionPlan plan = hw::MakePlan(*sim.dm(), sim.BaseCommand(), o);
  REQUIRE(plan.commands.rows() == 11);
  const RealArray<double>& mask = sim.dm()->pupil_mask();
  for (int m = 0; m < 5; ++m) {
    const RealArray<double> s = sim.dm()->SurfaceOf(plan.patterns.row(1 + 2 * m).transpose() * o.amplitude);
    const double rms = std::sqrt((s * s * mask).sum() / mask.sum());
    // A 6x6 DM fits tip/tilt/focus/astigmatism to a few per cent; 15 % allows
    // for the edge actuators' fit residual and the regularisation.
    CHECK(rms == doctest::Approx(o.amplitude).epsilon(0.15));
  }
}

TEST_CASE("fault specs parse KIND at POKE with an optional count") {
  const hw::FaultSpec a = hw::ParseFaultSpec("timeout@5");
  CHECK(a.kind == "timeout");
  CHECK(a.poke == 5);
  CHECK(a.count == 1);
  const hw::FaultSpec b = hw::ParseFaultSpec("stuck-actuator@12x4");
  CHECK(b.kind == "stuck-actuator");
  CHECK(b.poke == 12);
  CHECK(b.count == 4);
}

TEST_CASE("frame checks catch NaN all-zero and wrong-size frames") {
  hw::Frame f;
  f.width = 3;
  f.height = 2;
  f.adu = {1, 2, 3, 4, 5, 6};
  CHECK_NOTHROW(hw::CheckFrame(f, 3, 2, 10));
  hw::Frame nan = f;
  nan.adu[4] = std::nanf("");
  CHECK_THROWS_AS(hw::CheckFrame(nan, 3, 2, 10), hw::DeviceFault);
  hw::Frame zero = f;
  std::fill(zero.adu.begin(), zero.adu.end(), 0.0f);
  CHECK_THROWS_WITH_AS(hw::CheckFrame(zero, 3, 2, 10), doctest::Contains("all zero"), hw::DeviceFault);
  CHECK_THROWS_WITH_AS(hw::CheckFrame(f, 2, 3, 10), doctest::Contains("expected 2x3"), hw::DeviceFault);
  hw::Frame big = f;
  big.adu[0] = 11;
  CHECK_THROWS_AS(hw::CheckFrame(big, 3, 2, 10), hw::DeviceFault);
}

TEST_CASE("simulated noise depends on seed poke and frame only") {
  Bench b;
  b.devices.dm->Apply(b.plan.commands.row(1).transpose());
  hw::Camera& cam = *b.devices.camera;
  cam.SetTag({1, 0, 1});
  const hw::Frame f0 = cam.Acquire(1.0);
  cam.SetTag({1, 1, 1});
  const hw::Frame f1 = cam.Acquire(1.0);
  cam.SetTag({1, 0, 2});  // a retry of the same frame
  const hw::Frame f0_again = cam.Acquire(1.0);
  CHECK(f0.adu == f0_again.adu);
  CHECK(f0.adu != f1.adu);
  CHECK(f1.sequence == f0.sequence + 1);
}

// What a camera's ROI readout does: a window reads exactly those pixels of
// the whole frame (same seed, poke and frame), noisy or noiseless.
TEST_CASE("a camera window holds exactly the whole frame's pixels there") {
  for (bool noiseless : {false, true}) {
    const Scene scene = SmallScene();
    const SystemSimulator sim(scene, 1);
    hw::SimulatedBenchOptions o;
    o.noise_seed = 5;
    o.noiseless = noiseless;
    hw::SimulatedBench bench = hw::MakeSimulatedBench(sim, o);
    const hw::AcquisitionPlan plan = hw::MakePlan(*sim.dm(), sim.BaseCommand(), {});
    bench.dm->Apply(plan.commands.row(3).transpose());
    hw::Camera& cam = *bench.camera;
    cam.SetTag({3, 1, 1});
    const hw::Frame full = cam.Acquire(1.0);
    REQUIRE(full.width == cam.sensor_nx());
    std::vector<hw::Window> windows;
    for (const ChannelLayout& ch : sim.layout().channels) windows.push_back({ch.roi.x, ch.roi.y, ch.roi.size, ch.roi.size});
    windows.push_back({1, 2, cam.sensor_nx() - 3, 5});  // across every ROI's columns
    for (const hw::Window& w : windows) {
      hw::CameraSettings settings = cam.settings();
      settings.window = w;
      cam.Configure(settings);
      cam.SetTag({3, 1, 2});  // a retry: the same frame
      const hw::Frame part = cam.Acquire(1.0);
      REQUIRE(part.width == w.width);
      REQUIRE(part.height == w.height);
      int differ = 0;
      for (int i = 0; i < w.height; ++i)
        for (int j = 0; j < w.width; ++j)
          differ += part.adu[static_cast<size_t>(i) * w.width + j] !=
                    full.adu[static_cast<size_t>(w.y + i) * full.width + w.x + j];
      CHECK(differ == 0);
    }
    // The ROIs hold the light: each channel's window has signal above the bias.
    if (noiseless) CHECK(*std::max_element(full.adu.begin(), full.adu.end()) > cam.bias_adu() + 10);
  }
}

// A camera's several readout regions: the simulated camera makes only
// their pixels, the base cuts them from the whole frame; both are exactly
// those pixels of the whole frame (same seed, poke and frame).
TEST_CASE("camera regions hold exactly the whole frame's pixels, made or cut") {
  const Scene scene = SmallScene();
  const SystemSimulator sim(scene, 1);
  hw::SimulatedBenchOptions o;
  o.noise_seed = 5;
  hw::SimulatedBench bench = hw::MakeSimulatedBench(sim, o);
  const hw::AcquisitionPlan plan = hw::MakePlan(*sim.dm(), sim.BaseCommand(), {});
  bench.dm->Apply(plan.commands.row(3).transpose());
  hw::Camera& cam = *bench.camera;
  WholeFrameCamera whole_only(cam);
  cam.SetTag({3, 1, 1});
  const hw::Frame full = cam.Acquire(1.0);
  std::vector<Roi> regions;
  for (const ChannelLayout& ch : sim.layout().channels) regions.push_back(ch.roi);
  regions.push_back({0, 0, 7});  // a corner, off every ROI
  for (hw::Camera* reader : {static_cast<hw::Camera*>(&cam), static_cast<hw::Camera*>(&whole_only)}) {
    cam.SetTag({3, 1, 2});  // a retry: the same frame
    const std::vector<hw::Frame> parts = reader->AcquireRegions(regions, 1.0);
    CHECK_NOTHROW(hw::CheckRegions(parts, regions, full.width, full.height, cam.max_adu()));
    REQUIRE(parts.size() == regions.size());
    for (size_t r = 0; r < regions.size(); ++r) {
      std::vector<float> cut(static_cast<size_t>(regions[r].size) * regions[r].size);
      CutRoi(full.adu.data(), full.width, full.height, regions[r], cut.data());
      CHECK(parts[r].adu == cut);
      CHECK(parts[r].sequence == parts[0].sequence);
    }
  }
  // What CheckRegions refuses: a region short of rows, a missing region, an
  // uncut frame of the wrong size (the base's answer to one), a NaN.
  cam.SetTag({3, 1, 3});
  std::vector<hw::Frame> parts = cam.AcquireRegions(regions, 1.0);
  std::vector<hw::Frame> short_rows = parts;
  short_rows[1].height -= 1;
  short_rows[1].adu.resize(short_rows[1].adu.size() - static_cast<size_t>(regions[1].size));
  CHECK_THROWS_WITH_AS(hw::CheckRegions(short_rows, regions, full.width, full.height, cam.max_adu()),
                       doctest::Contains("expected"), hw::DeviceFault);
  std::vector<hw::Frame> missing(parts.begin(), parts.end() - 1);
  CHECK_THROWS_WITH_AS(hw::CheckRegions(missing, regions, full.width, full.height, cam.max_adu()),
                       doctest::Contains("region(s)"), hw::DeviceFault);
  hw::Frame half = full;
  half.height /= 2;
  half.adu.resize(static_cast<size_t>(half.height) * half.width);
  const std::string whole_size = Concat("expected ", full.width, "x", full.height);
  CHECK_THROWS_WITH_AS(hw::CheckRegions({half}, regions, full.width, full.height, cam.max_adu()),
                       doctest::Contains(whole_size.c_str()), hw::DeviceFault);
  parts[2].adu[5] = std::nanf("");
  CHECK_THROWS_AS(hw::CheckRegions(parts, regions, full.width, full.height, cam.max_adu()), hw::DeviceFault);
}

// Channels and pixel rows run in parallel; the numbers must not depend on how many threads.
TEST_CASE("channel images and camera frames are the same on 1, 2 and 3 threads") {
  const Scene scene = SmallScene();
  const SystemSimulator sim(scene, 1);
  const hw::AcquisitionPlan plan = hw::MakePlan(*sim.dm(), sim.BaseCommand(), {});
  const RealArray<double> phase = sim.DmPhaseOf(plan.commands.row(5).transpose());
  std::vector<std::vector<RealArray<double>>> images;
  std::vector<std::vector<float>> frames;
  const int threads_before = omp_get_max_threads();
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);
    images.push_back(sim.ChannelElectrons(phase));
    hw::SimulatedBenchOptions o;
    o.noise_seed = 9;
    hw::SimulatedBench bench = hw::MakeSimulatedBench(sim, o);
    bench.dm->Apply(plan.commands.row(5).transpose());
    bench.camera->SetTag({5, 0, 1});
    frames.push_back(bench.camera->Acquire(1.0).adu);
  }
  omp_set_num_threads(threads_before);
  for (size_t t = 1; t < images.size(); ++t) {
    for (size_t c = 0; c < images[0].size(); ++c) CHECK((images[t][c] == images[0][c]).all());
    CHECK(frames[t] == frames[0]);
  }
}

TEST_CASE("poke journal: append faults reopen resume and complete") {
  const std::string path = Scratch("journal.h5");
  Bench b;
  PokeHeader h = b.Header(1);
  h.commands = h.commands.topRows(4).eval();
  h.patterns = h.patterns.topRows(4).eval();
  const size_t pixels = static_cast<size_t>(h.detector_nx) * h.detector_ny;
  {
    PokeWriter w = PokeWriter::Create(path, h);
    CHECK(w.num_planned() == 4);
    CHECK(w.num_completed() == 0);
    w.Append(std::vector<double>(pixels, 100.0), 1, h.commands.row(0).transpose(), "t0");
    w.RecordFault({1, 1, "timeout", "no frame", false});
    w.Append(std::vector<double>(pixels, 101.0), 1, h.commands.row(1).transpose(), "t1");
    w.RecordFault({2, 1, "dm-refused", "refused", false});
  }
  {
    const PokeReader r(path);
    CHECK(r.num_completed() == 2);
    CHECK_FALSE(r.complete());
    CHECK(r.header().pattern == "pushpull");
    CHECK(r.header().provenance.seeds.size() == 1);
    CHECK(r.header().commands.isApprox(h.commands));
    // (101 - bias) x gain electrons, exact in float and double.
    CHECK(r.ChannelImage(0, 1)(0, 0) == (101.0 - h.bias) * h.gain);
    const std::vector<PokeFault> faults = r.Faults();
    REQUIRE(faults.size() == 2);
    CHECK(faults[0].recovered);       // poke 1 completed after it
    CHECK_FALSE(faults[1].recovered); // poke 2 not (yet)
    CHECK(faults[1].kind == "dm-refused");
    CHECK_THROWS_WITH_AS(LoadPokeSet(r), doctest::Contains("--resume"), IoError);
    CHECK(LoadPokeSet(r, true).images.size() == 2);
    CHECK_THROWS_AS(r.ChannelImage(0, 2), IoError);
  }
  CHECK_THROWS_WITH_AS(PokeWriter::Resume(path, b.plan.commands), doctest::Contains("plans 4 pokes"), IoError);
  Eigen::MatrixXd other = h.commands;
  other(3, 0) += 1e-9;
  CHECK_THROWS_WITH_AS(PokeWriter::Resume(path, other), doctest::Contains("differ"), IoError);
  {
    PokeWriter w = PokeWriter::Resume(path, h.commands);
    CHECK(w.num_completed() == 2);
    w.Append(std::vector<double>(pixels, 102.0), 1, h.commands.row(2).transpose(), "t2");
    w.Append(std::vector<double>(pixels, 103.0), 1, h.commands.row(3).transpose(), "t3");
  }
  const PokeReader r(path);
  CHECK(r.complete());
  CHECK(r.Faults()[1].recovered);
  const PokeSet set = LoadPokeSet(r);
  CHECK(set.images.size() == 4);
  CHECK(set.images[3].size() == h.channels.size());
  CHECK_THROWS_WITH_AS(PokeWriter::Resume(path, h.commands), doctest::Contains("already complete"), IoError);
  fs::remove(path);
}

TEST_CASE("injected timeouts dropped and corrupted frames are retried to the same data") {
  const std::string clean = Scratch("clean.h5"), faulty = Scratch("faulty.h5");
  {
    Bench b;
    PokeWriter w = PokeWriter::Create(clean, b.Header(2));
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast());
  }
  {
    Bench b({{"timeout", 3, 2}, {"dropped", 5, 1}, {"corrupted", 6, 2}, {"dm-refused", 8, 1},
             {"stuck-actuator", 9, 1}});
    PokeWriter w = PokeWriter::Create(faulty, b.Header(2));
    const hw::AcquisitionSummary s = hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast());
    CHECK(s.faults == 7);
    CHECK(s.completed == s.planned);
  }
  const Contents a = Read(clean), c = Read(faulty);
  CHECK(a.frames == c.frames);
  CHECK(a.applied == c.applied);
  const std::vector<PokeFault> faults = PokeReader(faulty).Faults();
  REQUIRE(faults.size() == 7);
  CHECK(faults[0].poke == 3);
  CHECK(faults[1].attempt == 2);
  CHECK(faults[2].kind == "dropped");
  CHECK(faults[6].kind == "stuck-actuator");
  for (const PokeFault& f : faults) CHECK(f.recovered);
  fs::remove(clean);
  fs::remove(faulty);
}

// A frame that arrived incomplete is one fault, not two: the sequencer
// counts it as seen, so the good frame after it is no "jump" (the bug that
// made every lost GigE frame cost two attempts and discard a good frame).
TEST_CASE("a frame reported incomplete costs one attempt and the next frame is kept") {
  const std::string clean = Scratch("clean.h5"), lossy = Scratch("lossy.h5");
  {
    Bench b;
    PokeWriter w = PokeWriter::Create(clean, b.Header(2));
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast());
  }
  {
    Bench b;
    IncompleteFramesCamera camera(*b.devices.camera, {3, 8, 9});
    PokeWriter w = PokeWriter::Create(lossy, b.Header(2));
    const hw::AcquisitionSummary s = hw::RunAcquisition(camera, *b.devices.dm, w, b.plan, Fast());
    CHECK(s.faults == 3);
    CHECK(s.completed == s.planned);
  }
  CHECK(Read(clean).frames == Read(lossy).frames);
  for (const PokeFault& f : PokeReader(lossy).Faults()) {
    CHECK(f.kind == "dropped");
    CHECK(f.message.find("jumped") == std::string::npos);
  }
  fs::remove(clean);
  fs::remove(lossy);
}

// A journal of ROIs read as regions is the journal of whole frames read and
// cut: the simulated camera's own regions and the base's cut of its whole
// frames (an Aravis camera's path) store the same bits, through the same
// injected faults and retries, and equal the ROIs of a full-frame journal.
TEST_CASE("ROIs read as regions store the bits of whole frames read and cut") {
  const std::vector<hw::FaultSpec> faults = {{"timeout", 2, 1}, {"dropped", 3, 1}, {"corrupted", 4, 3}};
  const std::string regions = Scratch("regions.h5"), cut = Scratch("cut.h5"), full = Scratch("full.h5");
  int faults_met = 0;
  for (const std::string& path : {regions, cut, full}) {
    Bench b(faults);
    PokeHeader h = b.Header(2);
    h.full_frames = path == full;
    PokeWriter w = PokeWriter::Create(path, h);
    WholeFrameCamera whole_only(*b.devices.camera);
    hw::Camera& camera = path == cut ? static_cast<hw::Camera&>(whole_only) : *b.devices.camera;
    hw::SequencerOptions options = Fast();
    options.max_attempts = 4;  // the third corruption (the wrong size) is retried too
    const hw::AcquisitionSummary s = hw::RunAcquisition(camera, *b.devices.dm, w, b.plan, options);
    CHECK(s.completed == s.planned);
    if (path == regions) faults_met = s.faults;
    CHECK(s.faults == faults_met);
  }
  CHECK(faults_met == 5);
  CHECK_FALSE(PokeReader(regions).has_full_frames());
  CHECK(PokeReader(full).has_full_frames());
  CHECK(StoredRois(regions) == StoredRois(cut));
  CHECK(StoredRois(regions) == StoredRois(full));
  const std::vector<PokeFault> met = PokeReader(regions).Faults();
  const std::vector<PokeFault> met_cut = PokeReader(cut).Faults();
  REQUIRE(met.size() == met_cut.size());
  for (size_t i = 0; i < met.size(); ++i) {
    CHECK(met[i].kind == met_cut[i].kind);
    CHECK(met[i].poke == met_cut[i].poke);
  }
  for (const std::string& path : {regions, cut, full}) fs::remove(path);
}

TEST_CASE("a fault beyond the retries is reported with the poke index and keeps earlier pokes") {
  const std::string path = Scratch("fatal.h5");
  Bench b({{"timeout", 4, 3}});
  {
    PokeWriter w = PokeWriter::Create(path, b.Header(1));
    CHECK_THROWS_WITH_AS(hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(1)),
                         doctest::Contains("poke 4 of 65 failed 3 time(s), last: timeout"), HardwareError);
  }
  const PokeReader r(path);
  CHECK(r.num_completed() == 4);
  CHECK(r.Faults().size() == 3);
  CHECK_FALSE(r.Faults()[2].recovered);
  fs::remove(path);
}

TEST_CASE("a stuck actuator that stays stuck names the actuator") {
  const std::string path = Scratch("stuck.h5");
  Bench b({{"stuck-actuator", 3, 10}});
  PokeWriter w = PokeWriter::Create(path, b.Header(1));
  CHECK_THROWS_WITH_AS(hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(1)),
                       doctest::Contains("poke 3 of 65 failed 3 time(s), last: stuck-actuator: actuator 0 reads back -50 nm, commanded 0 nm"),
                       HardwareError);
  fs::remove(path);
}

TEST_CASE("resume after a fatal fault equals an uninterrupted run") {
  const std::string whole = Scratch("whole.h5"), parts = Scratch("parts.h5");
  {
    Bench b;
    PokeWriter w = PokeWriter::Create(whole, b.Header(3));
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(3));
  }
  {
    Bench b({{"dm-refused", 20, 5}});
    PokeWriter w = PokeWriter::Create(parts, b.Header(3));
    CHECK_THROWS_AS(hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(3)), HardwareError);
  }
  CHECK(PokeReader(parts).num_completed() == 20);
  {
    Bench b;  // a new session: fresh devices, the same seed
    PokeWriter w = PokeWriter::Resume(parts, b.plan.commands);
    const hw::AcquisitionSummary s = hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(3));
    CHECK(s.already_done == 20);
    CHECK(s.completed == 65);
  }
  const Contents a = Read(whole), c = Read(parts);
  CHECK(a.frames == c.frames);
  CHECK(a.applied == c.applied);
  fs::remove(whole);
  fs::remove(parts);
}

TEST_CASE("replay of an HDF5 poke file reproduces its poke set") {
  const std::string original = Scratch("original.h5"), replayed = Scratch("replayed.h5");
  Bench b;
  {
    PokeWriter w = PokeWriter::Create(original, b.Header(2));
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(2));
  }
  auto recording = std::make_shared<hw::Recording>(hw::LoadPokeFileRecording(original));
  hw::ReplayCamera camera(recording);
  hw::ReplayDm dm(recording, b.scene.dm.stroke);
  hw::AcquisitionPlan plan{recording->pattern, recording->amplitude, recording->commands, recording->patterns};
  PokeHeader h = HeaderFor(b.scene, camera, dm, plan, recording->frames_per_poke);
  {
    PokeWriter w = PokeWriter::Create(replayed, h);
    hw::RunAcquisition(camera, dm, w, plan, Fast(1));
  }
  const PokeSet a = LoadPokeSet(PokeReader(original)), c = LoadPokeSet(PokeReader(replayed));
  CHECK(a.pattern == c.pattern);
  CHECK(a.amplitude == c.amplitude);
  CHECK(a.commands == c.commands);
  CHECK(a.patterns == c.patterns);
  REQUIRE(a.images.size() == c.images.size());
  for (size_t p = 0; p < a.images.size(); ++p)
    for (size_t ch = 0; ch < a.images[p].size(); ++ch) CHECK((a.images[p][ch] == c.images[p][ch]).all());
  CHECK(Read(original).applied == Read(replayed).applied);
  CHECK(PokeReader(replayed).header().frames_per_poke == 2);
  fs::remove(original);
  fs::remove(replayed);
}

TEST_CASE("replay of a FITS folder reproduces the poke set") {
  const std::string original = Scratch("fits-original.h5"), replayed = Scratch("fits-replayed.h5");
  const fs::path folder = Scratch("fits-folder");
  fs::remove_all(folder);
  fs::create_directories(folder);
  Bench b;
  {
    PokeWriter w = PokeWriter::Create(original, b.Header(1));  // one frame: whole ADU, exact in BITPIX 16
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast(1));
  }
  // The folder a lab would hand over: 16-bit FITS frames and manifest.csv (docs/hardware.md).
  const PokeReader reader(original);
  std::ofstream manifest(folder / "manifest.csv");
  manifest.precision(17);
  manifest << "# from the lab\n# pattern = pushpull\n# amplitude_m = " << b.plan.amplitude << "\nfile";
  for (int k = 0; k < b.plan.commands.cols(); ++k) manifest << ",a" << k;
  manifest << "\n";
  for (int p = 0; p < reader.num_completed(); ++p) {
    const std::vector<float> frame = reader.MeanFrame(p);
    RealArray<double> image(reader.header().detector_ny, reader.header().detector_nx);
    for (Eigen::Index i = 0; i < image.size(); ++i) image.data()[i] = frame[static_cast<size_t>(i)];
    const std::string name = "frame-" + std::to_string(p) + ".fits";
    WriteFitsImage(OutputTarget{(folder / name).string(), true}, image, 16, {{"EXPTIME", "0.001"}});
    manifest << name;
    for (int k = 0; k < b.plan.commands.cols(); ++k) manifest << "," << b.plan.commands(p, k);
    manifest << "\n";
  }
  manifest.close();
  auto recording = std::make_shared<hw::Recording>(hw::LoadFitsFolderRecording(folder.string(), b.scene.detector));
  CHECK(recording->num_pokes() == 65);
  CHECK(recording->bias == b.scene.detector.bias);
  hw::ReplayCamera camera(recording);
  hw::ReplayDm dm(recording, b.scene.dm.stroke);
  hw::AcquisitionPlan plan{recording->pattern, recording->amplitude, recording->commands, recording->patterns};
  {
    PokeWriter w = PokeWriter::Create(replayed, HeaderFor(b.scene, camera, dm, plan, 1));
    hw::RunAcquisition(camera, dm, w, plan, Fast(1));
  }
  const PokeSet a = LoadPokeSet(PokeReader(original)), c = LoadPokeSet(PokeReader(replayed));
  CHECK(c.pattern == "pushpull");
  CHECK(a.commands == c.commands);  // written with 17 digits: exact round trip
  // Patterns are derived as (command - flat) / amplitude: one subtraction and
  // one division, within a few ulps of the +-1 written.
  CHECK((a.patterns - c.patterns).cwiseAbs().maxCoeff() < 1e-14);
  REQUIRE(a.images.size() == c.images.size());
  for (size_t p = 0; p < a.images.size(); ++p)
    for (size_t ch = 0; ch < a.images[p].size(); ++ch) CHECK((a.images[p][ch] == c.images[p][ch]).all());
  fs::remove_all(folder);
  fs::remove(original);
  fs::remove(replayed);
}

TEST_CASE("SIGKILL at random moments while pokes are appended never damages the journal") {
  // A tiny journal (16x16 detector, one 8-pixel ROI) so a child process can
  // append hundreds of pokes a second while the parent kills it at random.
  const std::string path = Scratch("sigkill.h5");
  constexpr int kPlanned = 5000;  // more than 25 rounds of at most 100 ms of appends can reach
  PokeHeader h = test::TinyPokeHeader(kPlanned);
  h.full_frames = true;  // the whole frame and the ROI: both compressed datasets
  { PokeWriter::Create(path, h); }
  const auto file_size = fs::file_size(path);
  std::mt19937 rng(7);  // seeded: the same kill times on every run
  int previous = 0;
  // 25 kills. Each child tells the parent (a pipe) when its first poke is in,
  // and is killed a random 0-100 ms later, in the middle of later appends:
  // on a loaded machine the kills still land while pokes are written.
  for (int round = 0; round < 25; ++round) {
    int ready[2];
    REQUIRE(::pipe(ready) == 0);
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      ::close(ready[0]);
      try {
        PokeWriter w = PokeWriter::Resume(path, h.commands);  // every round resumes the file
        for (int p = w.num_completed(); p < kPlanned; ++p) {
          w.RecordFault({p, 1, "timeout", "no frame", false});
          w.Append(std::vector<double>(256, static_cast<double>(p)), 1, Eigen::Vector2d(p, -p), "t");
          if (ready[1] >= 0) {
            (void)!::write(ready[1], "1", 1);
            ::close(ready[1]);
            ready[1] = -1;
          }
        }
      } catch (const std::exception& e) {
        std::fprintf(stderr, "child: %s\n", e.what());  // the parent's REQUIRE below then fails
        ::_exit(3);
      }
      ::_exit(0);
    }
    ::close(ready[1]);
    char byte = 0;
    const bool started = ::read(ready[0], &byte, 1) == 1;  // false: the child ended before its first poke
    ::close(ready[0]);
    REQUIRE(started);
    std::this_thread::sleep_for(std::chrono::microseconds(rng() % 100000));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    REQUIRE(WIFSIGNALED(status));  // killed mid-run, not failed
    const PokeReader r(path);
    CHECK(r.num_completed() >= previous);
    previous = r.num_completed();
    for (int p : {0, previous / 2, previous - 1}) {
      if (p < 0 || p >= previous) continue;
      CHECK(r.MeanFrame(p) == std::vector<float>(256, static_cast<float>(p)));
      CHECK(r.AppliedCommand(p) == Eigen::Vector2d(p, -p));
      CHECK(r.ChannelImage(0, p)(3, 3) == (p - h.bias) * h.gain);
    }
    const std::vector<PokeFault> faults = r.Faults();
    CHECK(faults.size() >= static_cast<size_t>(std::min(previous, 64 + 4 * kPlanned)));
  }
  CAPTURE(previous);
  CHECK(previous >= 25);  // every child got at least its first poke in before its kill
  CHECK(fs::file_size(path) == file_size);  // everything was allocated at creation: no allocation after it
  fs::remove(path);
}

TEST_CASE("Acquire: journal rules, its size bound, and the lock that keeps a second writer off") {
  const std::string path = Scratch("acquire.h5");
  const Scene scene = SmallScene();
  hw::AcquireRequest request;
  request.output = path;
  request.settle_time = 0.0;
  hw::SimulatedBackEndOptions simulated;
  const hw::BackEndFactory simulate = [&](const Scene& s) { return hw::MakeSimulatedBackEnd(s, simulated); };

  // A plan that stops at poke 3 leaves an unfinished journal of the full preallocated size.
  simulated.faults = {{"timeout", 3, 3}};
  CHECK_THROWS_AS(hw::Acquire(scene, request, simulate), HardwareError);
  const PokeReader partial(path);
  CHECK(partial.num_completed() == 3);
  const double bytes = hw::PokeFileBytes(partial.header());
  const double size = static_cast<double>(fs::file_size(path));
  // Every planned poke's chunks are allocated at creation (so storing a poke
  // never changes the file's structure): the estimate (the ROIs of every
  // planned poke, and a 1 MB allowance for the header) bounds the file, and
  // the file is most of it whatever the number of pokes stored.
  CHECK(bytes >= size);
  CHECK(size > 0.5 * bytes);

  // A new journal never replaces it without --force.
  simulated.faults.clear();
  CHECK_THROWS_WITH_AS(hw::Acquire(scene, request, simulate), doctest::Contains("already exists"), IoError);
  // While another holder has it locked, a resume is refused with one line.
  {
    const FileLock other(path, "poke file");
    request.resume = true;
    CHECK_THROWS_WITH_AS(hw::Acquire(scene, request, simulate),
                         doctest::Contains("poke file is in use by another nlcs process"), IoError);
  }
  request.compress = false;
  const hw::AcquireOutcome done = hw::Acquire(scene, request, simulate);
  CHECK(done.summary.already_done == 3);
  CHECK(done.summary.completed == done.summary.planned);
  CHECK_FALSE(done.compression);
  CHECK_FALSE(PokeReader(path).header().compressed);
  // A resume of a complete journal not yet compressed (--no-compress, or a
  // run killed while compressing) only compresses it.
  request.compress = true;
  const hw::AcquireOutcome compressed = hw::Acquire(scene, request, simulate);
  REQUIRE(compressed.compression);
  CHECK(compressed.compression->compressed);
  CHECK(compressed.summary.already_done == compressed.summary.planned);
  CHECK(PokeReader(path).header().compressed);
  CHECK_THROWS_WITH_AS(hw::Acquire(scene, request, simulate), doctest::Contains("already complete"), IoError);
  // --force replaces the complete journal by a new one.
  request.resume = false;
  request.force = true;
  CHECK(hw::Acquire(scene, request, simulate).summary.already_done == 0);
  // An input is never the journal, --force or not.
  request.inputs = {path};
  CHECK_THROWS_WITH_AS(hw::Acquire(scene, request, simulate), doctest::Contains("is also an input"), IoError);
  fs::remove(path);
}

// Everything a poke file holds beside its pixels, for comparisons.
struct Record {
  std::vector<std::vector<double>> rois;
  std::vector<double> frames, applied;
  std::vector<std::int64_t> crc;
  std::vector<std::string> times;
  std::string scene;
  std::vector<PokeFault> faults;
};
Record Everything(const std::string& path) {
  Record r;
  r.rois = StoredRois(path);
  const h5::File f = h5::File::OpenReadOnly(path);
  const h5::Group entry = f.OpenGroup("entry");
  const h5::Group pokes = entry.OpenGroup("pokes");
  if (pokes.Has("data")) r.frames = pokes.OpenDataset("data").Read<double>();
  r.applied = pokes.OpenDataset("applied_command").Read<double>();
  r.crc = pokes.OpenDataset("crc32").Read<std::int64_t>();
  r.times = pokes.OpenDataset("utc_time").ReadFixedStrings();
  r.scene = entry.OpenDataset("scene").ReadString();
  r.faults = PokeReader(path).Faults();
  return r;
}

TEST_CASE("a complete journal is compressed to the same bits, checked, and left alone if anything fails") {
  const std::string path = Scratch("compress.h5");
  Bench b({{"timeout", 2, 1}, {"corrupted", 4, 1}});
  PokeHeader h = b.Header(2);
  h.full_frames = true;  // the frames too
  {
    PokeWriter w = PokeWriter::Create(path, h);
    // An incomplete journal is not compressed: it is still being written.
    CHECK_THROWS_WITH_AS(CompressPokeFile(path), doctest::Contains("only a complete poke file"), IoError);
    hw::RunAcquisition(*b.devices.camera, *b.devices.dm, w, b.plan, Fast());
  }
  const Record before = Everything(path);
  const PokeHeader journal = PokeReader(path).header();
  CHECK_FALSE(journal.compressed);
  const double journal_bytes = static_cast<double>(fs::file_size(path));

  std::vector<long> seen;
  const PokeCompression c = CompressPokeFile(path, [&](const Progress& p) {
    CHECK(p.stage == "acquire: compressing");
    seen.push_back(p.done);
  });
  CHECK(c.compressed);
  CHECK(c.bytes_before == journal_bytes);
  CHECK(c.bytes_after == static_cast<double>(fs::file_size(path)));
  // Shot-noise frames of a few hundred ADU in uint16: well under half.
  CHECK(c.bytes_after < 0.5 * c.bytes_before);
  CHECK(seen.size() == 2 * b.plan.commands.rows());
  const Record after = Everything(path);
  CHECK(after.rois == before.rois);
  CHECK(after.frames == before.frames);
  CHECK(after.applied == before.applied);
  CHECK(after.crc == before.crc);
  CHECK(after.times == before.times);
  CHECK(after.scene == before.scene);
  REQUIRE(after.faults.size() == 2);
  CHECK(after.faults[1].kind == "corrupted");
  CHECK(after.faults[1].recovered);
  const PokeReader r(path);
  CHECK(r.complete());
  CHECK(r.header().compressed);
  CHECK(r.header().provenance.seeds == journal.provenance.seeds);
  CHECK(r.header().provenance.utc_time == journal.provenance.utc_time);
  CHECK(LoadPokeSet(r).images.size() == static_cast<size_t>(b.plan.commands.rows()));
  {
    const h5::File f = h5::File::OpenReadOnly(path);
    const h5::Group entry = f.OpenGroup("entry");
    CHECK(entry.IntAttribute("compressed") == 1);
    // Compressed chunks carry HDF5's checksum; the journal's did not.
    CHECK(entry.OpenGroup("pokes").OpenDataset("data").HasChecksum());
    CHECK(entry.OpenGroup("channels").OpenGroup(h.channels[0].name).OpenDataset("data").HasChecksum());
  }
  // Once is enough.
  CHECK_FALSE(CompressPokeFile(path).compressed);

  // A journal whose data no longer matches its CRC-32 is refused and kept as it was.
  const std::string damaged = Scratch("compress-damaged.h5");
  {
    PokeWriter w = PokeWriter::Create(damaged, h);
    Bench fresh;
    hw::RunAcquisition(*fresh.devices.camera, *fresh.devices.dm, w, fresh.plan, Fast());
  }
  {
    h5::File f = h5::File::OpenReadWrite(damaged);
    h5::Dataset crc = f.OpenGroup("entry").OpenGroup("pokes").OpenDataset("crc32");
    std::vector<std::int64_t> row = crc.ReadSlice<std::int64_t>(3);
    row[1] ^= 1;
    crc.WriteSlice(3, row.data());
    f.Close();
  }
  const Record kept = Everything(damaged);
  const double kept_bytes = static_cast<double>(fs::file_size(damaged));
  CHECK_THROWS_WITH_AS(CompressPokeFile(damaged), doctest::Contains("poke 3 does not match its CRC-32"), IoError);
  CHECK(static_cast<double>(fs::file_size(damaged)) == kept_bytes);
  CHECK(Everything(damaged).rois == kept.rois);
  CHECK_FALSE(PokeReader(damaged).header().compressed);
  for (const auto& entry : fs::directory_iterator(fs::path(damaged).parent_path())) {
    CHECK_MESSAGE(entry.path().string().rfind(damaged + ".tmp", 0) != 0, "left behind: ", entry.path());
  }
  fs::remove(path);
  fs::remove(damaged);
}

TEST_CASE("poke file v2: camera counts round-trip exactly as integer sums in the narrowest type") {
  // A tiny journal: 16x16 detector, one 8-pixel ROI, 2 pokes.
  const auto header = [](int frames, double max_adu) {
    PokeHeader h = test::TinyPokeHeader(2);
    h.bias = 100;
    h.gain = 2.5;
    h.max_adu = max_adu;
    h.frames_per_poke = frames;
    return h;
  };
  std::mt19937 rng(11);  // seeded: the same counts on every run
  struct Case {
    int frames;
    double max_adu;
    h5::Type stored;
  };
  // 12-bit: one frame or the sum of 16 fit uint16; 16-bit: a sum of 2 needs uint32.
  for (const Case k : {Case{1, 4095, h5::Type::kUint16}, Case{16, 4095, h5::Type::kUint16},
                       Case{2, 65535, h5::Type::kUint32}}) {
    CAPTURE(k.frames);
    CAPTURE(k.max_adu);
    const std::string path = Scratch("counts.h5");
    fs::remove(path);
    std::vector<std::vector<double>> sums;
    {
      PokeWriter w = PokeWriter::Create(path, header(k.frames, k.max_adu));
      for (int p = 0; p < 2; ++p) {
        std::vector<double> sum(256, 0.0);
        for (double& v : sum)
          for (int f = 0; f < k.frames; ++f) v += static_cast<double>(rng() % static_cast<unsigned>(k.max_adu + 1));
        sums.push_back(sum);
        w.Append(sum, k.frames, Eigen::Vector2d::Zero(), "t");
      }
    }
    const PokeReader r(path);
    CHECK(r.header().integer_counts);
    CHECK_FALSE(r.has_full_frames());
    for (int p = 0; p < 2; ++p) {
      const RealArray<double> image = r.ChannelImage(0, p);
      for (int i = 0; i < 8; ++i)
        for (int j = 0; j < 8; ++j) {
          // The reader's own arithmetic on the exact sum: bit for bit.
          const double mean = sums[p][static_cast<size_t>(4 + i) * 16 + 4 + j] * (1.0 / k.frames);
          CHECK(image(i, j) == AduToElectrons(mean, 100, 2.5));
        }
    }
    const h5::File f = h5::File::OpenReadOnly(path);
    const h5::Dataset d =
        f.OpenGroup("entry").OpenGroup("channels").OpenGroup("c1").OpenDataset("data");
    CHECK(d.ElementType() == k.stored);
    CHECK(d.IntAttribute("frames_summed") == k.frames);
    const std::vector<double> stored = d.ReadSlice<double>(1);
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j)
        CHECK(stored[static_cast<size_t>(i) * 8 + j] == sums[1][static_cast<size_t>(4 + i) * 16 + 4 + j]);
  }
  // A frame that is not whole ADU is not a camera's count: refused, nothing stored.
  const std::string path = Scratch("fraction.h5");
  fs::remove(path);
  PokeWriter w = PokeWriter::Create(path, header(1, 4095));
  std::vector<double> frame(256, 200.0);
  frame[9] = 200.25;
  CHECK_THROWS_WITH_AS(w.Append(frame, 1, Eigen::Vector2d::Zero(), "t"),
                       doctest::Contains("pixel 9 holds 200.25 ADU"), InvalidArgument);
  CHECK(PokeReader(path).num_completed() == 0);
  fs::remove(path);
}

TEST_CASE("Acquire stores whole detector frames only with full_frames") {
  const std::string path = Scratch("frames.h5");
  fs::remove(path);
  const Scene scene = SmallScene();
  hw::AcquireRequest request;
  request.output = path;
  request.settle_time = 0.0;
  request.frames_per_poke = 2;
  hw::SimulatedBackEndOptions simulated;
  const hw::BackEndFactory simulate = [&](const Scene& s) { return hw::MakeSimulatedBackEnd(s, simulated); };
  hw::Acquire(scene, request, simulate);
  const PokeSet rois_only = LoadPokeSet(PokeReader(path));
  {
    const PokeReader r(path);
    CHECK_FALSE(r.has_full_frames());
    const h5::File f = h5::File::OpenReadOnly(path);
    CHECK_FALSE(f.OpenGroup("entry").OpenGroup("pokes").Has("data"));
  }
  request.force = true;
  request.full_frames = true;
  hw::Acquire(scene, request, simulate);
  const PokeReader r(path);
  CHECK(r.has_full_frames());
  const PokeSet with_frames = LoadPokeSet(r);
  // The same seeded noise: the same ROIs either way, and the frame holds them.
  REQUIRE(with_frames.images.size() == rois_only.images.size());
  for (size_t p = 0; p < with_frames.images.size(); ++p)
    for (size_t c = 0; c < with_frames.images[p].size(); ++c)
      CHECK((with_frames.images[p][c] == rois_only.images[p][c]).all());
  const std::vector<float> frame = r.MeanFrame(3);
  const Roi roi = r.header().channels[0].roi;
  const RealArray<double> image = r.ChannelImage(0, 3);
  CHECK(AduToElectrons(frame[static_cast<size_t>(roi.y + 2) * r.header().detector_nx + roi.x + 5],
                       r.header().bias, r.header().gain) == image(2, 5));
  fs::remove(path);
}

TEST_CASE("MakePlan: a DM without a model cannot plan Zernike patterns") {
  hw::PlanDm dm;
  dm.num_actuators = 4;
  dm.stroke = 1e-6;
  hw::PlanOptions o;
  o.pattern = hw::PatternKind::kZernike;
  CHECK_THROWS_WITH_AS(hw::MakePlan(dm, Eigen::VectorXd::Zero(4), o), doctest::Contains("needs a model"),
                       InvalidArgument);
  o.pattern = hw::PatternKind::kHadamard;
  CHECK(hw::MakePlan(dm, Eigen::VectorXd::Zero(4), o).commands.rows() == 9);  // flat + 4 rows x 2
}
