// Bad input to the hardware layer and the poke journal: one clear error that
// says what, where and what to do; nothing already on disk is lost.
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "hw/aravis_camera.h"
#include "hw/replay.h"
#include "hw/sequencer.h"
#include "hw/simulated.h"
#include "io/h5.h"
#include "io/pokes.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "sim/system.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

std::string Scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("nlcs-hw-bad-" + std::to_string(::getpid()) + "-" + name);
  fs::remove(p);
  return p.string();
}

Scene SmallScene() {
  return LoadScene(std::string(NLCS_SOURCE_DIR) + "/tests/scenes/acquire-small.toml");
}

PokeHeader SmallHeader(const Scene& scene, int pokes) {
  PokeHeader h;
  h.scene_name = scene.name;
  h.channels = ChannelRecords(DeriveLayout(scene), scene.detector.pixel_pitch);
  h.detector_nx = scene.detector.nx;
  h.detector_ny = scene.detector.ny;
  h.pixel_pitch = scene.detector.pixel_pitch;
  h.pattern = "pushpull";
  h.amplitude = 5e-8;
  h.num_actuators = 3;
  h.commands = Eigen::MatrixXd::Zero(pokes, 3);
  h.patterns = Eigen::MatrixXd::Zero(pokes, 3);
  return h;
}

}  // namespace

TEST_CASE("malformed fault specs are refused with the expected form") {
  for (const char* bad : {"timeout", "timeout@", "timeout@x2", "fire@3", "timeout@3x0", "timeout@-1",
                          "timeout@3x", "dropped@1e3"}) {
    CAPTURE(bad);
    CHECK_THROWS_WITH_AS(hw::ParseFaultSpec(bad), doctest::Contains("expected KIND@POKE"), InvalidArgument);
  }
}

TEST_CASE("option validators name the field its value and the rule") {
  hw::SequencerOptions s;
  s.frames_per_poke = 0;
  CHECK_THROWS_WITH_AS(s.Validate(), "acquire.frames_per_poke = 0: must be 1..100000", InvalidArgument);
  s = {};
  s.max_attempts = 0;
  CHECK_THROWS_WITH_AS(s.Validate(), "acquire.max_attempts = 0: must be 1..100", InvalidArgument);
  s = {};
  s.settle_time = -1;
  CHECK_THROWS_AS(s.Validate(), InvalidArgument);
  hw::PlanOptions p;
  p.amplitude = 0;
  CHECK_THROWS_WITH_AS(p.Validate(), doctest::Contains("plan.amplitude = 0"), InvalidArgument);
  CHECK_THROWS_WITH_AS(hw::ParsePattern("zigzag"), doctest::Contains("pushpull, hadamard or zernike"),
                       InvalidArgument);
  hw::CameraSettings c;
  c.window = {300, 0, 40, 40};
  CHECK_THROWS_WITH_AS(c.Validate(320, 80), doctest::Contains("must lie on the 320x80 sensor"), InvalidArgument);
}

TEST_CASE("an amplitude beyond the DM stroke is refused before anything moves") {
  const Scene scene = SmallScene();
  const SystemSimulator sim(scene, 1);
  hw::PlanOptions p;
  p.amplitude = 5e-6;  // the stroke is 3.5 um
  CHECK_THROWS_WITH_AS(hw::MakePlan(*sim.dm(), sim.BaseCommand(), p),
                       doctest::Contains("poke 1 asks actuator 0 for 5000 nm, beyond the DM's stroke"),
                       InvalidArgument);
  hw::SimulatedBench bench = hw::MakeSimulatedBench(sim, {});
  Eigen::VectorXd command = Eigen::VectorXd::Zero(bench.dm->num_actuators());
  command[2] = 4e-6;
  CHECK_THROWS_WITH_AS(bench.dm->Apply(command), doctest::Contains("actuator 2 asked for 4000 nm"),
                       InvalidArgument);
  command[2] = std::nan("");
  CHECK_THROWS_AS(bench.dm->Apply(command), InvalidArgument);
  CHECK_THROWS_AS(bench.dm->Apply(Eigen::VectorXd::Zero(3)), InvalidArgument);
  CHECK(bench.dm->ReadBack().isZero());  // nothing was applied
}

TEST_CASE("a scene without a DM cannot be acquired") {
  Scene scene = SmallScene();
  scene.dm.enabled = false;
  const SystemSimulator sim(scene, 1);
  CHECK_THROWS_WITH_AS(hw::MakeSimulatedBench(sim, {}), doctest::Contains("has no [dm]"), InvalidArgument);
}

TEST_CASE("an existing file is never overwritten by a new poke file") {
  const std::string path = Scratch("precious.h5");
  std::ofstream(path) << "precious";
  CHECK_THROWS_WITH_AS(PokeWriter::Create(path, SmallHeader(SmallScene(), 3)),
                       doctest::Contains("already exists"), IoError);
  std::ifstream in(path);
  std::string text;
  in >> text;
  CHECK(text == "precious");
  fs::remove(path);
}

TEST_CASE("a bad poke header is refused naming the field") {
  PokeHeader h = SmallHeader(SmallScene(), 3);
  h.patterns = Eigen::MatrixXd::Zero(2, 3);
  CHECK_THROWS_WITH_AS(PokeWriter::Create(Scratch("h.h5"), h), doctest::Contains("patterns and commands differ"),
                       InvalidArgument);
  h = SmallHeader(SmallScene(), 3);
  h.channels[0].roi.x = 400;
  CHECK_THROWS_WITH_AS(PokeWriter::Create(Scratch("h.h5"), h), doctest::Contains("is not on the 320x80 detector"),
                       InvalidArgument);
}

TEST_CASE("a NaN frame is never stored in the journal") {
  const std::string path = Scratch("nan.h5");
  const PokeHeader h = SmallHeader(SmallScene(), 2);
  PokeWriter w = PokeWriter::Create(path, h);
  std::vector<double> frame(static_cast<size_t>(h.detector_nx) * h.detector_ny, 100.0);
  frame[7] = std::nan("");
  CHECK_THROWS_WITH_AS(w.Append(frame, 1, Eigen::VectorXd::Zero(3), "t"), doctest::Contains("poke 0"), InvalidArgument);
  CHECK(PokeReader(path).num_completed() == 0);
  fs::remove(path);
}

TEST_CASE("files that are not poke files or are damaged are refused with their path") {
  const std::string text = Scratch("notes.txt");
  std::ofstream(text) << "not hdf5";
  CHECK_THROWS_WITH_AS(PokeReader{text}, doctest::Contains("not an HDF5 file"), IoError);
  const std::string other = Scratch("other.h5");
  h5::File::Create(other).SetAttribute("nlcs_schema", "nlcs.run");
  CHECK_THROWS_WITH_AS(PokeReader{other}, doctest::Contains("not an nlcs poke file"), IoError);

  const std::string path = Scratch("damaged.h5");
  { PokeWriter::Create(path, SmallHeader(SmallScene(), 2)); }
  h5::File::OpenReadWrite(path).OpenGroup("entry").UpdateAttribute("completed", 5);
  CHECK_THROWS_WITH_AS(PokeReader{path}, doctest::Contains((path + ":/entry: completed = 5 of num_planned = 2").c_str()),
                       IoError);
  CHECK_THROWS_WITH_AS(hw::LoadPokeFileRecording(other), doctest::Contains("not an nlcs poke file"), IoError);
  h5::File::OpenReadWrite(path).OpenGroup("entry").UpdateAttribute("completed", 1);
  CHECK_THROWS_WITH_AS(hw::LoadPokeFileRecording(path), doctest::Contains("replay needs a complete acquisition"),
                       IoError);
  CHECK_THROWS_WITH_AS(PokeWriter::Resume(Scratch("absent.h5"), Eigen::MatrixXd::Zero(2, 3)),
                       doctest::Contains("absent.h5: the HDF5 file does not exist"), IoError);
  for (const std::string& p : {text, other, path}) fs::remove(p);
}

TEST_CASE("a FITS folder without a usable manifest is refused naming the file and line") {
  const Scene scene = SmallScene();
  const fs::path folder = Scratch("fits-bad");
  fs::remove_all(folder);
  fs::create_directories(folder);
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("manifest.csv: cannot read it"), IoError);
  const auto write = [&](const std::string& text) { std::ofstream(folder / "manifest.csv") << text; };
  write("file,a0\nflat.fits,0\n");
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("needs '# amplitude_m = ...'"), IoError);
  write("# amplitude_m = 5e-8\nflat.fits,0\n");
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("manifest.csv:2: expected the column header"), IoError);
  write("# amplitude_m = 5e-8\nfile,a0,a1\nflat.fits,0\n");
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("manifest.csv:3: 2 columns, the header has 3"), IoError);
  write("# amplitude_m = 5e-8\nfile,a0\nflat.fits,nan\n");
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("'nan' is not a finite number"), IoError);
  write("# amplitude_m = 5e-8\nfile,a0\nflat.fits,0\n");
  CHECK_THROWS_WITH_AS(hw::LoadFitsFolderRecording(folder.string(), scene.detector),
                       doctest::Contains("flat.fits: listed in"), IoError);
  fs::remove_all(folder);
}

TEST_CASE("an Aravis camera it cannot use is refused in one line before anything is opened") {
  Scene scene = SmallScene();
  scene.camera.driver = "aravis";
  scene.camera.device = "nlcs-test-no-such-camera";
  if (!hw::AravisAvailable()) {
    // Built without Aravis: the one line says how to get it.
    CHECK_THROWS_WITH_AS(hw::MakeAravisCamera(scene), doctest::Contains("install libaravis-dev"),
                         InvalidArgument);
    return;
  }
  // Too few bits for the detector: refused before any camera is looked for.
  scene.camera.pixel_format = "Mono8";
  CHECK_THROWS_WITH_AS(hw::MakeAravisCamera(scene),
                       "camera.pixel_format = \"Mono8\" holds 8 bits, detector.bit_depth = 16: "
                       "choose a wider format or lower detector.bit_depth",
                       InvalidArgument);
  // A device no interface finds: the line names it and what Aravis sees.
  scene.camera.pixel_format = "Mono16";
  try {
    hw::MakeAravisCamera(scene);
    FAIL("a camera that does not exist was opened");
  } catch (const HardwareError& e) {
    const std::string what = e.what();
    CHECK(what.find("camera.device = \"nlcs-test-no-such-camera\": not found") == 0);
    CHECK(what.find("arv-tool-0.8 lists them") != std::string::npos);
    CHECK(what.find('\n') == std::string::npos);
  }
}
