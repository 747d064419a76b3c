// nlcs.run datasets (io/dataset.h RunReader): a valid HDF5 file whose
// structure and contents the fuzz bytes edit (fuzz/h5_tree.h), read the way
// `nlcs retrieve` reads it: header, every channel image of every frame, the
// truth.
#include <algorithm>
#include <filesystem>

#include "fuzz/h5_tree.h"
#include "io/dataset.h"

using namespace nlcs;

namespace {

void Read(const std::string& path) {
  const RunReader reader(path);
  const int channels = std::min<int>(static_cast<int>(reader.header().channels.size()), 4);
  const int frames = std::min(reader.num_frames(), 4);
  for (int c = 0; c < channels; ++c) {
    for (int f = 0; f < frames; ++f)
      fuzz::RequireFinite(reader.ChannelImage(c, f), "RunReader::ChannelImage");
  }
  if (reader.has_truth()) {
    for (int f = 0; f < frames; ++f)
      fuzz::RequireFinite(reader.TruthPhase(f), "RunReader::TruthPhase");
    fuzz::RequireFinite(reader.PupilAmplitude(), "RunReader::PupilAmplitude");
  }
}

std::string Path() { return fuzz::ScratchDir("run") + "/run.h5"; }

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  return fuzz::InitializeStructuredTarget(fuzz::RunFileTree, Path(), Read, "RunReader");
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fuzz::RunStructuredInput(data, size, fuzz::RunFileTree, Path(), Read);
}
