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
  if (!fuzz::RunFileTree().Write(Path())) fuzz::Finding("the baseline run file cannot be written");
  try {
    Read(Path());
  } catch (const InputError& e) {
    fuzz::Finding(std::string("RunReader refuses the baseline (update fuzz/h5_baselines.cc): ") +
                  e.what());
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::Tree tree = fuzz::RunFileTree();
  fuzz::Bytes bytes(data, size);
  tree.Mutate(bytes);
  std::filesystem::remove(Path());
  if (!tree.Write(Path())) return -1;  // HDF5 cannot hold it: tests nothing, kept out of the corpus
  fuzz::Guard([] { Read(Path()); });
  return 0;
}
