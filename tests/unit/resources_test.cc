// Resource checks (core/resources.h) and the estimates next to the code they
// describe: the refusal names the estimate, the machine and the drivers;
// the estimates bound what the work really takes (the simulator's peak
// memory measured in a child process, a run file's size on disk).
#include "core/resources.h"

#include <doctest/doctest.h>
#include <malloc.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "core/error.h"
#include "core/files.h"
#include "pipeline/retrieve.h"
#include "pipeline/simulate.h"
#include "retrieval/estimate.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/estimate.h"
#include "sim/system.h"
#include "test_util.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

using Folder = test::ScratchFolder;
std::string MessageOf(auto&& call) { return test::MessageOf<InputError>(call); }
// Peak resident memory (bytes) of a child process that runs `work`.
double ChildPeakBytes(auto&& work) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    try {
      work();
    } catch (...) {
      ::_exit(1);
    }
    ::_exit(0);
  }
  int status = 0;
  struct rusage usage {};
  REQUIRE(::wait4(pid, &status, 0, &usage) == pid);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  return static_cast<double>(usage.ru_maxrss) * 1024.0;  // Linux reports kB
}

Scene LabScene(const std::vector<std::string>& overrides) {
  return LoadScene(std::string(NLCS_SOURCE_DIR) + "/scenes/lab-f500.toml", overrides);
}

}  // namespace

TEST_CASE("FormatBytes: SI prefixes, three significant digits") {
  CHECK(FormatBytes(512) == "512 bytes");
  CHECK(FormatBytes(1.5e3) == "1.5 kB");
  CHECK(FormatBytes(21.44e9) == "21.4 GB");
  CHECK(FormatBytes(3.2e16) == "32 PB");
}

TEST_CASE("ResourceEstimate: Then takes the larger memory, With the sum, and disks add") {
  ResourceEstimate a{100.0, 10.0, {"a"}, {}};
  a.Then({50.0, 5.0, {"b"}, {"disk"}});
  CHECK(a.memory_bytes == 100.0);
  CHECK(a.disk_bytes == 15.0);
  a.With({50.0, 5.0, {"c"}, {}});
  CHECK(a.memory_bytes == 150.0);
  CHECK(a.disk_bytes == 20.0);
  CHECK(a.drivers == std::vector<std::string>{"a", "b", "c"});
  CHECK(a.disk_drivers == std::vector<std::string>{"disk"});
}

TEST_CASE("The machine's memory and disk are known and positive on Linux") {
  const std::optional<double> memory = AvailableMemoryBytes();
  REQUIRE(memory.has_value());
  CHECK(*memory > 1e6);
  Folder f("resources-disk");
  const std::optional<double> disk = FreeDiskBytes(f / "not/yet/made.h5");  // climbs to the folder
  REQUIRE(disk.has_value());
  CHECK(*disk == doctest::Approx(*FreeDiskBytes(f.path.string())).epsilon(0.01));
}

TEST_CASE("CheckResources: one line naming the estimate, the machine, the drivers and --force") {
  Folder f("resources-check");
  ResourceEstimate huge;
  huge.memory_bytes = 1e18;  // an exabyte: more than any machine this runs on
  huge.drivers = {"simulation.pupil_samples = 4096", "detector.size = [32768, 32768]"};
  const std::string memory =
      MessageOf([&] { CheckResources(huge, "the simulation", f / "x.h5", false); });
  CHECK(memory.find("the simulation needs about 1 EB of memory (simulation.pupil_samples = 4096, "
                    "detector.size = [32768, 32768]), this machine has ") == 0);
  CHECK(memory.find("--force") != std::string::npos);
  CHECK(memory.find('\n') == std::string::npos);
  CHECK_NOTHROW(CheckResources(huge, "the simulation", f / "x.h5", true));

  ResourceEstimate disk;
  disk.disk_bytes = 1e18;
  disk.drivers = {"memory drivers are not named for the disk"};
  disk.disk_drivers = {"--frames 1000000"};
  const std::string written =
      MessageOf([&] { CheckResources(disk, "the run file", f / "x.h5", false); });
  CHECK(written.find("the run file writes about 1 EB (--frames 1000000), the file system of ") ==
        0);
  CHECK(written.find("x.h5 has ") != std::string::npos);
  CHECK_NOTHROW(CheckResources(disk, "the run file", f / "x.h5", true));

  CHECK_NOTHROW(
      CheckResources(ResourceEstimate{1e3, 1e3, {}, {}}, "a small job", f / "x.h5", false));
}

TEST_CASE("CheckOutputs: two outputs naming one file are refused, whatever the spelling") {
  Folder f("resources-outputs");
  const OutputTarget a{f / "same.txt", true, {}, "report"};
  const OutputTarget b{f.path.string() + "/./same.txt", true, {}, "calibrated scene"};
  const std::string message = MessageOf([&] { CheckOutputs({a, b}); });
  CHECK(message.find("given as both the report and the calibrated scene; give each its own name") !=
        std::string::npos);
  CHECK_NOTHROW(CheckOutputs({a, OutputTarget{f / "other.txt", true, {}, "scene"}}));
}

TEST_CASE("Output folders: a file in the way is named in one line, and missing ones are made") {
  Folder f("resources-folders");
  { std::ofstream(f / "file") << "x"; }
  const std::string message = MessageOf([&] { CreateOutputFolder(f / "file", "picture folder"); });
  CHECK(
      message.find("file: is a file, not a folder; give the picture folder the name of a folder") !=
      std::string::npos);
  const std::string below = MessageOf([&] { CheckOutputFolder(f / "file/sub", "picture folder"); });
  CHECK(below.find(f / "file") != std::string::npos);
  CHECK_FALSE(CheckOutputFolder(f / "a/b/c", "picture folder"));
  CreateOutputFolder(f / "a/b/c", "picture folder");
  CHECK(fs::is_directory(f / "a/b/c"));
  CHECK(CheckOutputFolder(f / "a/b/c", "picture folder"));
}

#ifndef NLCS_SANITIZED  // the sanitizers' shadow memory and quarantine are not the product's peak
TEST_CASE("EstimateSimulation bounds the simulator's measured peak memory, within 2x") {
  // Sizes where the kernels, the fine image and the frame dominate the
  // process's own ~20-60 MB (the pupil, oversampling and detector drive it).
  const Scene scene = LabScene({"simulation.pupil_samples=384", "simulation.pixel_oversample=3"});
  const ResourceEstimate e = EstimateSimulation(scene, DeriveLayout(scene));
  const double baseline = ChildPeakBytes([] {});
  const double peak = ChildPeakBytes([&] {
    const SystemSimulator sim(scene, 1);
    std::mt19937_64 rng(1);
    const SimulatedFrame frame = sim.Frame(0, false, rng);
    if (frame.adu.empty()) throw InternalError("no frame");
  });
  MESSAGE("estimate ", e.memory_bytes / 1e6, " MB, measured peak ", peak / 1e6, " MB (baseline ",
          baseline / 1e6, " MB)");
  // An upper bound, so a refusal never turns away work that fits; within
  // 2x, so work that fits is not refused for a loose estimate.
  CHECK(e.memory_bytes >= peak);
  CHECK(e.memory_bytes <= 2.0 * peak);
}
#endif

TEST_CASE("EstimateSimulation: the sizes the issue names need GB to tens of GB") {
  const Scene big = LabScene({"simulation.pupil_samples=4096", "simulation.pixel_oversample=8"});
  const SensorLayout layout = DeriveLayout(big);
  const ResourceEstimate e = EstimateSimulation(big, layout);
  // The matrix-Collins kernels alone: four per channel of (8 x ROI) x 4096
  // complex floats (the lab's 870-pixel ROIs: 3.65 GB in all).
  double kernels = 0.0;
  for (const ChannelLayout& ch : layout.channels) kernels += 4.0 * 8.0 * ch.roi.size * 4096.0 * 8.0;
  CHECK(kernels > 3.6e9);
  CHECK(e.memory_bytes > kernels);
  CHECK(e.drivers.front() == "simulation.pupil_samples = 4096");
  const Scene chip = LabScene({"detector.size=[32768, 32768]"});
  // Two double frames and a 4-byte one of 2^30 pixels: 21 GB.
  CHECK(EstimateSimulation(chip, DeriveLayout(chip)).memory_bytes > 21e9);
  // 8192^2 samples, over 300 bytes each for L-BFGS in double (its history alone is 192).
  CHECK(EstimateRetrieval(8192, 4, "lbfgs", "double").memory_bytes > 8192.0 * 8192 * 300);
  CHECK(EstimateRetrieval(8192, 4, "gs", "float").memory_bytes <
        EstimateRetrieval(8192, 4, "lbfgs", "double").memory_bytes);
}

TEST_CASE("EstimateSimulateToFile bounds the run file on disk") {
  Folder f("resources-run");
  const Scene scene = LabScene({"simulation.pupil_samples=96", "simulation.pixel_oversample=1"});
  const int frames = 3;
  for (const bool noiseless : {false, true}) {
    const std::string path = f / (noiseless ? "quiet.h5" : "noisy.h5");
    SimulateToFile(scene, OutputTarget{path, false, {}, "dataset"}, frames, noiseless,
                   Provenance{});
    const double size = static_cast<double>(fs::file_size(path));
    const double estimate = EstimateSimulateToFile(scene, frames, noiseless).disk_bytes;
    MESSAGE(path, ": ", size / 1e6, " MB, estimate ", estimate / 1e6, " MB");
    // The estimate is the uncompressed size: frames are stored with deflate,
    // which shrinks the mostly dark detector frame several times, so only
    // the bound is checked.
    CHECK(estimate >= size);
  }
  // Each frame adds the detector frame (uint16), the ROIs (float) and the truth (double).
  const SensorLayout layout = DeriveLayout(scene);
  double per_frame = 2448.0 * 2048.0 * 2.0 + 96.0 * 96.0 * 8.0;
  for (const ChannelLayout& ch : layout.channels) per_frame += ch.roi.size * ch.roi.size * 4.0;
  CHECK(EstimateSimulateToFile(scene, 11, false).disk_bytes -
            EstimateSimulateToFile(scene, 1, false).disk_bytes ==
        doctest::Approx(10.0 * per_frame));
}

#ifndef NLCS_SANITIZED  // the sanitizers' shadow memory and quarantine are not the product's peak
TEST_CASE("EstimateRetrieval bounds a retrieve's measured peak memory, within 2x") {
  Folder f("resources-retrieve");
  const Scene scene = LabScene({"simulation.pupil_samples=96", "simulation.pixel_oversample=1"});
  const std::string path = f / "run.h5";
  SimulateToFile(scene, OutputTarget{path, false, {}, "dataset"}, 1, false, Provenance{});
  RetrieveRequest request;
  request.dataset_path = path;
  request.iterations = 3;  // memory, not accuracy: the buffers are the same after 3 evaluations
  for (const int grid : {384, 768}) {
    request.overrides = {Concat("retrieval.grid=", grid)};
    const double estimate = EstimateRetrieval(grid, 4, "lbfgs", "double").memory_bytes;
    const double peak = ChildPeakBytes([&] { (void)RetrieveFromDataset(request, Provenance{}); });
    MESSAGE("grid ", grid, ": estimate ", estimate / 1e6, " MB, measured peak ", peak / 1e6, " MB");
    CHECK(estimate >= peak);
    CHECK(estimate <= 2.0 * peak);
  }
}
#endif

#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
TEST_CASE("KeepLargeArraysOnHugePages: a few-MB array comes from the heap, advised for huge pages") {
  // In a child process: the setting is process-wide.
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    KeepLargeArraysOnHugePages(std::size_t{64} << 20);
    // 8 MB (a 1024^2 double grid): above glibc's default 128 KiB mmap
    // threshold, so without the setting it would be an mmap of its own.
    const struct mallinfo2 before = mallinfo2();
    void* p = std::malloc(std::size_t{8} << 20);
    const struct mallinfo2 after = mallinfo2();
    const bool from_heap = p != nullptr && after.hblkhd == before.hblkhd;
    std::free(p);
    // The heap's mapping carries the advice ("hg" in VmFlags) where the
    // kernel has transparent huge pages.
    std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string modes;
    std::getline(thp, modes);
    bool advised = modes.empty() || modes.find("[never]") != std::string::npos;
    std::ifstream smaps("/proc/self/smaps");
    bool in_heap = false;
    for (std::string line; std::getline(smaps, line);) {
      if (line.find(" [heap]") != std::string::npos) in_heap = true;
      else if (in_heap && line.rfind("VmFlags:", 0) == 0) {
        advised = advised || line.find(" hg") != std::string::npos;
        in_heap = false;
      }
    }
    _exit(from_heap && advised ? 0 : 1);
  }
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
}
#endif
