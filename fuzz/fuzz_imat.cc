// nlcs.imat interaction-matrix files (io/imat.h ReadImat): a valid HDF5 file
// whose structure and contents the fuzz bytes edit (fuzz/h5_tree.h), read as
// `nlcs loop` reads it.
#include <filesystem>

#include "fuzz/h5_tree.h"
#include "io/imat.h"

using namespace nlcs;

namespace {

void CheckSpace(const InteractionMatrix& m) {
  fuzz::RequireFinite(m.matrix, "ReadImat: " + m.space + " matrix");
  fuzz::RequireFinite(m.reference, "ReadImat: " + m.space + " reference");
  fuzz::RequireFinite(m.singular_values, "ReadImat: " + m.space + " singular values");
  fuzz::RequireFinite(m.modes, "ReadImat: " + m.space + " modes");
  fuzz::RequireFinite(m.mode_gains, "ReadImat: " + m.space + " mode gains");
  fuzz::RequireFinite(m.control, "ReadImat: " + m.space + " control matrix");
}

void Read(const std::string& path) {
  const ImatRecord r = ReadImat(path);
  fuzz::RequireFinite(r.pupil_mask, "ReadImat: pupil mask");
  for (const RealArray<double>& s : r.plane_support)
    fuzz::RequireFinite(s, "ReadImat: plane support");
  if (r.phase) CheckSpace(*r.phase);
  if (r.intensity) CheckSpace(*r.intensity);
}

std::string Path() { return fuzz::ScratchDir("imat") + "/imat.h5"; }

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  return fuzz::InitializeStructuredTarget(fuzz::ImatFileTree, Path(), Read, "ReadImat");
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return fuzz::RunStructuredInput(data, size, fuzz::ImatFileTree, Path(), Read);
}
