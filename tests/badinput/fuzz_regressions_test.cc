// What the fuzz targets (fuzz/, docs/fuzzing.md) found, each pinned as bad
// input that must be refused with an InputError; the reproducers are also
// seeds in fuzz/corpus/<target>/regression-*.
#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "core/error.h"
#include "fuzz/h5_tree.h"
#include "hw/replay.h"
#include "io/dataset.h"
#include "io/fits.h"
#include "io/imat.h"
#include "io/pokes.h"
#include "scene/parse.h"
#include "scene/units.h"
#include "test_util.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

using Scratch = test::ScratchFolder;
}  // namespace

TEST_CASE("fuzz_units: a quantity finite as written but not in SI is refused") {
  // 1e308 km = 1e311 m overflowed to inf and was returned as a length.
  CHECK_THROWS_WITH_AS(ParseQuantity("1e308 km", Dimension::kLength),
                       doctest::Contains("not finite in m"), InvalidArgument);
  CHECK_THROWS_AS(ParseQuantity("2e305 MHz", Dimension::kFrequency), InvalidArgument);
  CHECK(ParseQuantity("1e305 km", Dimension::kLength) == doctest::Approx(1e308));
}

TEST_CASE("fuzz_fits: a compressed or non-FITS file is refused before cfitsio opens it") {
  const Scratch scratch("fuzz-regression-fits");
  // fuzz/corpus/fuzz_fits/regression-gzip-size-claim: 155 bytes of gzip whose
  // trailer claims 3.4 GB; cfitsio allocated that much to decompress it.
  const std::string gzip =
      scratch.Write("frame.fits", std::string("\x1f\x8b\x08\0\0\0\0\0\x02\x03", 10) +
                                      std::string(141, 'x') + "\x38\xa0\xe3\xcd");
  CHECK_THROWS_WITH_AS(ReadFitsImage(gzip), doctest::Contains("not a FITS file"), IoError);
  CHECK_THROWS_WITH_AS(ReadFitsImage(gzip), doctest::Contains("decompress it first"), IoError);
  const std::string text = scratch.Write("notes.fits", "not a FITS file\n");
  CHECK_THROWS_WITH_AS(ReadFitsImage(text), doctest::Contains("does not start with SIMPLE ="),
                       IoError);
  CHECK_THROWS_WITH_AS(ReadFitsImage(scratch.path.string()), doctest::Contains("not a regular file"),
                       IoError);
}

TEST_CASE(
    "fuzz_fits: a header claiming more pixels than the file holds is refused before allocating") {
  // fuzz/corpus/fuzz_fits/regression-naxis-beyond-file: 6 KB claiming
  // 2147483647 x 6 16-bit pixels; the reader allocated 100 GB of doubles.
  const Scratch scratch("fuzz-regression-fits-size");
  const auto fits = [](long nx, long ny, std::size_t data_bytes) {
    std::string header;
    for (const std::string& card :
         {std::string("SIMPLE  =                    T"),
          std::string("BITPIX  =                   16"),
          std::string("NAXIS   =                    2"), "NAXIS1  = " + std::to_string(nx),
          "NAXIS2  = " + std::to_string(ny), std::string("END")}) {
      header += card + std::string(80 - card.size(), ' ');
    }
    header.resize(2880, ' ');
    return header + std::string(data_bytes, '\0');
  };
  CHECK(ReadFitsImage(scratch.Write("ok.fits", fits(4, 3, 2880))).data.size() == 12);
  CHECK_THROWS_WITH_AS(ReadFitsImage(scratch.Write("claim.fits", fits(2147483647, 6, 2880))),
                       doctest::Contains("beyond what nlcs reads as one detector frame"), IoError);
  CHECK_THROWS_WITH_AS(ReadFitsImage(scratch.Write("short.fits", fits(40, 40, 100))),
                       doctest::Contains("truncated or damaged (2980 bytes"),
                       IoError);
}

TEST_CASE(
    "fuzz_manifest: out-of-range metadata and unusable names are refused with the manifest named") {
  const Scratch scratch("fuzz-regression-manifest");
  RealArray<double> frame = RealArray<double>::Constant(12, 24, 100.0);
  WriteFitsImage(OutputTarget((scratch.path / "f0.fits").string()), frame, 16, {});
  WriteFitsImage(OutputTarget((scratch.path / "f1.fits").string()), frame, 16, {});
  DetectorConfig detector;
  detector.nx = 24;
  detector.ny = 12;
  detector.pixel_pitch = 3.45e-6;
  const auto load = [&](const std::string& manifest) {
    scratch.Write("manifest.csv", manifest);
    return hw::LoadFitsFolderRecording(scratch.path.string(), detector);
  };
  CHECK(load("# amplitude_m = 5e-8\n# frames_per_poke = 4\nfile,a0\nf0.fits,0\nf1.fits,5e-8\n")
            .frames_per_poke == 4);
  // 1e10 frames was cast to int (undefined behaviour; UBSan stopped the fuzzer).
  for (const char* frames : {"1e10", "0", "2.5", "-3"}) {
    CAPTURE(frames);
    CHECK_THROWS_WITH_AS(load(std::string("# amplitude_m = 5e-8\n# frames_per_poke = ") + frames +
                              "\nfile,a0\nf0.fits,0\n"),
                         doctest::Contains("frames_per_poke = "), IoError);
  }
  // A file name longer than the file system takes threw std::filesystem::filesystem_error.
  CHECK_THROWS_WITH_AS(
      load("# amplitude_m = 5e-8\nfile,a0\n" + std::string(300, 'x') + ".fits,0\n"),
      doctest::Contains("but missing (File name too long)"), IoError);
  // (1e10 - 0) / 1e-300 overflowed: the patterns were infinite.
  CHECK_THROWS_WITH_AS(load("# amplitude_m = 1e-300\nfile,a0\nf0.fits,0\nf1.fits,1e10\n"),
                       doctest::Contains("amplitude_m = 1e-300 is too small"), IoError);
}

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The fuzz targets' baseline file (fuzz/h5_baselines.cc) with one change.
std::string Written(fuzz::Tree tree, const Scratch& scratch, const std::string& name) {
  const std::string path = (scratch.path / name).string();
  REQUIRE(tree.Write(path));
  return path;
}
}  // namespace

TEST_CASE("fuzz_run: a run file's NaN or infinite values are refused, never handed on") {
  const Scratch scratch("fuzz-regression-run");
  CHECK_NOTHROW(RunReader(Written(fuzz::RunFileTree(), scratch, "baseline.h5")));
  {
    // fuzz/corpus/fuzz_run/regression-nan-truth-phase: TruthPhase returned NaN.
    fuzz::Tree t = fuzz::RunFileTree();
    t.Find("/entry/truth/pupil_phase")->values = {0.1, kNaN};
    const RunReader reader(Written(t, scratch, "nan-truth.h5"));
    CHECK_THROWS_WITH_AS(reader.TruthPhase(1),
                         doctest::Contains("pupil_phase: frame 1: the value at (x 1, y 0) is nan"),
                         IoError);
  }
  {
    fuzz::Tree t = fuzz::RunFileTree();
    t.Find("/entry/truth/pupil_amplitude")->values = {1.0, std::numeric_limits<double>::infinity()};
    CHECK_THROWS_WITH_AS(
        RunReader(Written(t, scratch, "inf-amplitude.h5")).PupilAmplitude(),
        doctest::Contains("pupil_amplitude: the amplitude: the value at (x 1, y 0) is inf"), IoError);
  }
  {
    fuzz::Tree t = fuzz::RunFileTree();
    t.Find("/entry/channels/ch2/data")->values = {100.0, kNaN};
    const RunReader reader(Written(t, scratch, "nan-channel.h5"));
    CHECK_NOTHROW(reader.ChannelImage(0, 0));
    CHECK_THROWS_WITH_AS(reader.ChannelImage(1, 0),
                         doctest::Contains("ch2/data: frame 0: pixel (x 1, y 0) is nan"),
                         IoError);
  }
  for (const double gain : {kNaN, 0.0, -1.0}) {
    CAPTURE(gain);
    fuzz::Tree t = fuzz::RunFileTree();
    for (fuzz::Attr& a : t.Find("/entry/detector")->attrs) {
      if (a.name == "gain_e_per_adu") a.numbers = {gain};
    }
    CHECK_THROWS_WITH_AS(RunReader(Written(t, scratch, "gain.h5")),
                         doctest::Contains("gain_e_per_adu = "), IoError);
  }
}

TEST_CASE("fuzz_pokes: a poke file's NaN or infinite values are refused, never handed on") {
  const Scratch scratch("fuzz-regression-pokes");
  CHECK(PokeReader(Written(fuzz::PokeFileTree(), scratch, "baseline.h5")).complete());
  {
    fuzz::Tree t = fuzz::PokeFileTree();
    for (fuzz::Attr& a : t.Find("/entry/detector")->attrs) {
      if (a.name == "bias_adu") a.numbers = {kNaN};
    }
    CHECK_THROWS_WITH_AS(PokeReader(Written(t, scratch, "bias.h5")),
                         doctest::Contains("bias_adu = nan"), IoError);
  }
  {
    fuzz::Tree t = fuzz::PokeFileTree();
    t.Find("/entry/pokes/applied_command")->values = {0.0, 0.0, 0.0, kNaN};
    const PokeReader reader(Written(t, scratch, "applied.h5"));
    CHECK_NOTHROW(reader.AppliedCommand(0));
    CHECK_THROWS_WITH_AS(reader.AppliedCommand(1),
                         doctest::Contains("poke 1 holds a non-finite command"), IoError);
  }
  {
    // 3e38 ADU times a gain of 1e300 electrons per ADU would overflow; the
    // ADC range refuses the value first.
    fuzz::Tree t = fuzz::PokeFileTree();
    t.Find("/entry/channels/ch1/data")->values = {3e38};
    for (fuzz::Attr& a : t.Find("/entry/detector")->attrs) {
      if (a.name == "gain_e_per_adu") a.numbers = {1e300};
    }
    const PokeReader reader(Written(t, scratch, "overflow.h5"));
    CHECK_THROWS_WITH_AS(reader.ChannelImage(0, 0), doctest::Contains("is outside the detector's range [0, 4095]"),
                         IoError);
  }
}

TEST_CASE("fuzz_pokes: fault tables of different lengths are refused, not read past their end") {
  // fuzz/corpus/fuzz_pokes/regression-fault-tables-differ: Faults() indexed
  // attempt[] by poke[]'s length (UBSan: reference binding to null pointer).
  const Scratch scratch("fuzz-regression-faults");
  CHECK(PokeReader(Written(fuzz::PokeFileTree(), scratch, "baseline.h5")).Faults().size() == 1);
  for (const char* table :
       {"/entry/faults/attempt", "/entry/faults/kind", "/entry/faults/recovered"}) {
    CAPTURE(table);
    fuzz::Tree t = fuzz::PokeFileTree();
    t.Find(table)->shape = {0};
    CHECK_THROWS_WITH_AS(PokeReader(Written(t, scratch, "faults.h5")).Faults(),
                         doctest::Contains("differ in length"), IoError);
  }
}

TEST_CASE("fuzz_imat: an interaction-matrix file's NaN or infinite values are refused") {
  const Scratch scratch("fuzz-regression-imat");
  CHECK(ReadImat(Written(fuzz::ImatFileTree(), scratch, "baseline.h5")).phase.has_value());
  for (const char* path : {"/entry/phase/control", "/entry/intensity/singular_values",
                           "/entry/pupil/mask", "/entry/planes/support"}) {
    CAPTURE(path);
    fuzz::Tree t = fuzz::ImatFileTree();
    t.Find(path)->values = {1.0, kNaN};
    CHECK_THROWS_WITH_AS(ReadImat(Written(t, scratch, "nan.h5")), doctest::Contains("non-finite"),
                         IoError);
  }
}

TEST_CASE("fuzz_scene: an include that is not a regular file is refused, not read without end") {
  // fuzz/corpus/fuzz_scene/regression-include-device: include = ["/dev/zero"]
  // read until the fuzzer's memory limit. A FIFO made here stands for it.
  const Scratch scratch("fuzz-regression-scene");
  const std::string minimal = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/minimal.toml";
  REQUIRE(::mkfifo((scratch.path / "pipe.toml").c_str(), 0600) == 0);
  const std::string main =
      scratch.Write("main.toml", "include = [\"" + minimal + "\", \"pipe.toml\"]\n");
  CHECK_THROWS_WITH_AS(LoadScene(main), doctest::Contains("main.toml:1:"), SceneError);
  CHECK_THROWS_WITH_AS(LoadScene(main), doctest::Contains("include 'pipe.toml': "), SceneError);
  CHECK_THROWS_WITH_AS(LoadScene(main), doctest::Contains("FIFO"), SceneError);
  fs::create_directories(scratch.path / "folder.toml");
  const std::string folder = scratch.Write("folder-main.toml", "include = [\"folder.toml\"]\n");
  CHECK_THROWS_WITH_AS(LoadScene(folder), doctest::Contains("not a regular file"), SceneError);
}

TEST_CASE("run and poke readers refuse an ROI that is not whole pixel counts") {
  // Cast to int as read: NaN or 1e30 was undefined behaviour (UBSan in the
  // sanitizer build). Seen reading the readers beside fuzz_run's findings.
  const Scratch scratch("fuzz-regression-roi");
  for (const double bad : {kNaN, 1e30, 2.5, -std::numeric_limits<double>::infinity()}) {
    CAPTURE(bad);
    for (const bool pokes : {false, true}) {
      fuzz::Tree t = pokes ? fuzz::PokeFileTree() : fuzz::RunFileTree();
      for (fuzz::Attr& a : t.Find("/entry/channels/ch1/data")->attrs) {
        if (a.name == "roi") {
          a.kind = fuzz::AttrKind::kDoubles;
          a.numbers = {2.0, bad, 8.0};
        }
      }
      const std::string path = Written(t, scratch, "roi.h5");
      if (pokes) {
        CHECK_THROWS_WITH_AS(PokeReader{path}, doctest::Contains("whole pixel counts"), IoError);
      } else {
        CHECK_THROWS_WITH_AS(RunReader{path}, doctest::Contains("whole pixel counts"), IoError);
      }
    }
  }
}
