// Whole-file checks of nlcs HDF5 files (`nlcs info`): the schema, and then
// every number. Each dataset is read (HDF5 verifies its Fletcher-32 chunk
// checksums, nlcs the poke journal's CRC-32s), numbers must be finite, ADU
// within the detector's [0, max_adu], and the schema's own reader (RunReader,
// PokeReader, ReadImat) must accept the file, including its per-image checks
// (truth finite, read-back commands on the plan).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace nlcs {

struct DataCheck {
  std::string schema;        // the root's nlcs_schema: "nlcs.run", "nlcs.pokes", ...
  std::int64_t schema_version = 0;  // its nlcs_schema_version
  int datasets = 0;          // datasets read
  int checksummed = 0;       // of which verified by a checksum (Fletcher-32 or CRC-32)
  std::uint64_t values = 0;  // numbers read
  double max_adu = 0.0;      // the detector's range checked (0: the file has no ADU data)
  // One line each, "file:/hdf5/path: what is wrong; what to do"; empty when
  // the file is whole. At most kMaxProblems, the last one counting the rest.
  std::vector<std::string> problems;
  static constexpr int kMaxProblems = 20;
};

// Checks the nlcs file `path` as above. Throws IoError (one line) only when
// the file cannot be opened at all (missing, not HDF5, truncated), is no nlcs
// file (no attribute nlcs_schema: another program's HDF5), or is an nlcs file
// of a schema or version this nlcs does not read; everything found inside is
// listed in problems.
DataCheck CheckFileData(const std::string& path);

}  // namespace nlcs
