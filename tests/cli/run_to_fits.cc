// Test helper for tests/cli/retrieve.sh: writes frame 0 of an nlcs dataset as
// FITS lab frames through io/fits.h, the way a lab camera would deliver them:
//   run_to_fits RUN.h5 OUT_DIR
// OUT_DIR/frame.fits: the whole detector frame (ADU; unsigned 16-bit, or
// 32-bit float for a noiseless dataset); OUT_DIR/<channel>.fits: each
// channel's ROI cut (ADU, float); OUT_DIR/dark.fits: a dark frame (the
// detector bias everywhere, unsigned 16-bit).
#include <cstdio>
#include <exception>
#include <string>

#include "io/dataset.h"
#include "io/fits.h"
#include "io/h5.h"

int main(int argc, char** argv) {
  using namespace nlcs;
  if (argc != 3) {
    std::fprintf(stderr, "usage: run_to_fits RUN.h5 OUT_DIR\n");
    return 2;
  }
  try {
    const std::string run_path = argv[1], out = argv[2];
    const RunReader run(run_path);
    const RunHeader& header = run.header();
    const h5::File file = h5::File::OpenReadOnly(run_path);
    const std::vector<double> adu =
        file.OpenGroup("entry").OpenGroup("frames").OpenDataset("data").ReadSlice<double>(0);
    RealArray<double> frame(header.detector_ny, header.detector_nx);
    std::copy(adu.begin(), adu.end(), frame.data());
    WriteFitsImage(OutputTarget{out + "/frame.fits", true}, frame, header.noiseless ? -32 : 16,
                   {{"ORIGIN", "nlcs tests/cli/run_to_fits"}, {"BUNIT", "ADU"}});
    WriteFitsImage(OutputTarget{out + "/dark.fits", true},
                   RealArray<double>::Constant(header.detector_ny, header.detector_nx, header.bias), 16,
                   {{"BUNIT", "ADU"}});
    for (const ChannelRecord& c : header.channels) {
      const std::vector<double> roi = file.OpenGroup("entry").OpenGroup("channels").OpenGroup(c.name)
                                          .OpenDataset("data").ReadSlice<double>(0);
      RealArray<double> image(c.roi.size, c.roi.size);
      std::copy(roi.begin(), roi.end(), image.data());
      WriteFitsImage(OutputTarget{out + "/" + c.name + ".fits", true}, image, -32, {{"CHANNEL", c.name}});
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "run_to_fits: %s\n", e.what());
    return 1;
  }
  return 0;
}
