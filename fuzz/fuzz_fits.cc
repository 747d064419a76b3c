// FITS images (io/fits.h ReadFitsImage): the fuzz bytes are the file, as a
// lab's camera software might write it (cfitsio parses it; nlcs finds the
// 2-D image, reads it and its header cards, and refuses NaN / BLANK pixels).
#include <filesystem>

#include "fuzz/fuzz_util.h"
#include "io/fits.h"

using namespace nlcs;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::ScratchDir("fits") + "/frame.fits";
  if (!fuzz::WriteBytes(path, std::string_view(reinterpret_cast<const char*>(data), size))) {
    fuzz::Finding("cannot write the input file");
  }
  fuzz::Guard([&] {
    const FitsImage image = ReadFitsImage(path);
    if (image.data.size() == 0) fuzz::Finding("ReadFitsImage returned an empty image");
    fuzz::RequireFinite(image.data, "ReadFitsImage");
  });
  return 0;
}
