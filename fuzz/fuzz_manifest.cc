// The replay manifest of a lab's FITS poke folder (hw/replay.h
// LoadFitsFolderRecording, format in docs/hardware.md): the fuzz bytes are
// manifest.csv; the folder also holds three valid 24 x 12 frames
// (f0.fits .. f2.fits), a 3-D cube (cube.fits) and a text file
// (notes.fits), and every poke the manifest lists is loaded as a replay does.
#include <algorithm>
#include <filesystem>

#include "fuzz/fuzz_util.h"
#include "hw/replay.h"
#include "io/fits.h"

using namespace nlcs;

namespace {

constexpr int kNx = 24, kNy = 12;

std::string Folder() { return fuzz::ScratchDir("manifest"); }

DetectorConfig Detector() {
  DetectorConfig d;
  d.nx = kNx;
  d.ny = kNy;
  d.pixel_pitch = 3.45e-6;
  return d;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  for (int k = 0; k < 3; ++k) {
    RealArray<double> frame(kNy, kNx);
    for (Eigen::Index i = 0; i < frame.size(); ++i) frame.data()[i] = 100 + (i * (k + 3)) % 200;
    WriteFitsImage(OutputTarget(Folder() + "/f" + std::to_string(k) + ".fits"), frame, 16,
                   {{"EXPTIME", "0.001"}, {"DETECTOR", "fuzz"}});
  }
  fuzz::WriteBytes(Folder() + "/notes.fits", "not a FITS file\n");
  // A 3-D cube (NAXIS = 3), written by hand: 2880-byte header, 2 x 2 x 2 bytes of data.
  std::string header;
  for (const char* card :
       {"SIMPLE  =                    T", "BITPIX  =                    8",
        "NAXIS   =                    3", "NAXIS1  =                    2",
        "NAXIS2  =                    2", "NAXIS3  =                    2", "END"}) {
    std::string c = card;
    c.resize(80, ' ');
    header += c;
  }
  header.resize(2880, ' ');
  fuzz::WriteBytes(Folder() + "/cube.fits", header + std::string(2880, '\0'));
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::WriteBytes(Folder() + "/manifest.csv",
                   std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::Guard([] {
    const hw::Recording r = hw::LoadFitsFolderRecording(Folder(), Detector());
    if (r.num_pokes() < 1) fuzz::Finding("a recording without pokes");
    fuzz::RequireFinite(r.commands, "LoadFitsFolderRecording commands");
    fuzz::RequireFinite(r.patterns, "LoadFitsFolderRecording patterns");
    if (!std::isfinite(r.amplitude) || !std::isfinite(r.bias) || !std::isfinite(r.gain) ||
        !std::isfinite(r.settle_time)) {
      fuzz::Finding("LoadFitsFolderRecording passed on a non-finite header value");
    }
    for (int p = 0; p < std::min(r.num_pokes(), 8); ++p) {
      fuzz::Guard([&] { fuzz::RequireFinite(r.load_frame(p), "replay frame"); });
    }
  });
  return 0;
}
