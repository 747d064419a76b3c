// nlcs.pokes journals (io/pokes.h PokeReader, LoadPokeSet, and the replay
// recording hw/replay.h LoadPokeFileRecording): a valid HDF5 file whose
// structure and contents the fuzz bytes edit (fuzz/h5_tree.h), read as
// `nlcs calibrate`, `nlcs imat` and `nlcs acquire --replay` read it.
#include <algorithm>
#include <filesystem>

#include "fuzz/h5_tree.h"
#include "hw/replay.h"
#include "io/pokes.h"

using namespace nlcs;

namespace {

void Read(const std::string& path) {
  const PokeReader reader(path);
  const PokeSet set = LoadPokeSet(reader, /*allow_incomplete=*/true);
  for (const auto& poke : set.images) {
    for (const RealArray<double>& image : poke) fuzz::RequireFinite(image, "LoadPokeSet image");
  }
  // Each call below opens the file again (as the journal reader does):
  // the first and the last completed poke stand for the rest.
  for (const int p : {0, reader.num_completed() - 1}) {
    if (p < 0) continue;
    fuzz::RequireFinite(reader.AppliedCommand(p), "PokeReader::AppliedCommand");
    reader.MeanFrame(p);
  }
  reader.Faults();
  if (reader.complete()) {
    const hw::Recording r = hw::LoadPokeFileRecording(path);
    r.load_frame(r.num_pokes() - 1);
  }
}

std::string Path() { return fuzz::ScratchDir("pokes") + "/pokes.h5"; }

}  // namespace

// Inputs edit the version-2 baseline; those starting with "v1:" edit the
// version-1 one (files older nlcs wrote, still read) with the bytes after it.
constexpr char kV1[] = "v1:";

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  fuzz::InitializeStructuredTarget(fuzz::PokeFileTreeV1, Path(), Read, "PokeReader (v1)");
  return fuzz::InitializeStructuredTarget(fuzz::PokeFileTree, Path(), Read, "PokeReader");
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size >= 3 && std::equal(kV1, kV1 + 3, data)) {
    return fuzz::RunStructuredInput(data + 3, size - 3, fuzz::PokeFileTreeV1, Path(), Read);
  }
  return fuzz::RunStructuredInput(data, size, fuzz::PokeFileTree, Path(), Read);
}
