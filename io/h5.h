// A small RAII layer over the HDF5 C API; h5.cc is the only file that
// includes <hdf5.h>. Every failure throws IoError naming the file and the
// HDF5 path ("run.h5:/entry/frames: ...") on one line, HDF5's own words
// reduced to what the user can act on (a full disk, a damaged chunk, a
// truncated file). Arrays are row-major (C order), which is what h5py and
// h5dump show.
//
// Checksums. Every non-empty dataset nlcs writes is chunked with HDF5's
// Fletcher-32 filter (after deflate, so the checksum covers the bytes on
// disk), and HDF5 verifies it on every read: a damaged chunk reads as an
// IoError, never as numbers. The exception is CreatePreallocated(...,
// write_fill = false): HDF5 writes filtered chunks in full at allocation,
// which would cost a lab-sized poke journal its size in writes at creation,
// so such datasets are unfiltered: the poke journal checks each poke with a
// CRC-32 of its own (io/pokes.h), and is rewritten compressed once complete
// (CreateCompressedEntries).
//
// Closing. A file is written completely only if its last flush and close
// succeed: writers call File::Close() (or use WriteAtomically) and report its
// failure. HDF5 1.10 leaves a file whose close failed registered but freed,
// so nlcs tells HDF5 not to close files at process exit (H5dont_atexit):
// after such a failure the process reports one line and ends normally.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/files.h"

namespace nlcs::h5 {

using Dims = std::vector<std::uint64_t>;

// Element types nlcs stores.
enum class Type { kUint16, kUint32, kInt64, kFloat32, kFloat64 };
// "uint16", "uint32", "int64", "float32", "float64" (for messages).
const char* TypeName(Type t);
template <typename T>
constexpr Type TypeOf();
template <> constexpr Type TypeOf<std::uint16_t>() { return Type::kUint16; }
template <> constexpr Type TypeOf<std::uint32_t>() { return Type::kUint32; }
template <> constexpr Type TypeOf<std::int64_t>() { return Type::kInt64; }
template <> constexpr Type TypeOf<float>() { return Type::kFloat32; }
template <> constexpr Type TypeOf<double>() { return Type::kFloat64; }

namespace internal {
struct Id;  // an open hid_t, closed with the right H5?close
}

// Attributes live on groups and datasets alike.
class Object {
 public:
  const std::string& path() const { return path_; }  // "/entry/frames"
  std::string Where() const;                          // "run.h5:/entry/frames"

  void SetAttribute(const std::string& name, const std::string& value) const;
  void SetAttribute(const std::string& name, const char* value) const {
    SetAttribute(name, std::string(value));
  }
  void SetAttribute(const std::string& name, double value) const;
  void SetAttribute(const std::string& name, std::int64_t value) const;
  void SetAttribute(const std::string& name, int value) const {
    SetAttribute(name, static_cast<std::int64_t>(value));
  }
  void SetAttribute(const std::string& name, const std::vector<double>& values) const;
  void SetAttribute(const std::string& name, const std::vector<std::int64_t>& values) const;
  void SetAttribute(const std::string& name, const std::vector<std::string>& values) const;

  // Overwrites an existing scalar integer attribute in place (same type and
  // size, so only its bytes in the object header change): the journal's
  // counters. Throws IoError if it is missing.
  void UpdateAttribute(const std::string& name, std::int64_t value) const;

  bool HasAttribute(const std::string& name) const;
  // Each throws IoError "<where>: attribute <name> is missing" (or of the wrong type).
  std::string StringAttribute(const std::string& name) const;
  double DoubleAttribute(const std::string& name) const;
  std::int64_t IntAttribute(const std::string& name) const;
  std::vector<double> DoublesAttribute(const std::string& name) const;
  std::vector<std::string> StringsAttribute(const std::string& name) const;

 protected:
  Object(std::shared_ptr<internal::Id> id, std::string file, std::string path);
  std::shared_ptr<internal::Id> id_;
  std::string file_;
  std::string path_;
};

class Dataset : public Object {
 public:
  Dims Shape() const;
  // Throws IoError "<where>: holds <type>, not a type nlcs stores" for other
  // numeric types (int8, int32, float16, ...) and for non-numbers.
  Type ElementType() const;
  // A string dataset (scalar or fixed-width array), not numbers.
  bool IsString() const;
  // Chunked with the Fletcher-32 filter: HDF5 checks every chunk it reads.
  bool HasChecksum() const;
  // Reads all of it, converted to T by HDF5. Throws if the size differs from `expect` (when given).
  template <typename T>
  std::vector<T> Read(const Dims* expect = nullptr) const;
  // Reads frame `index` of a dataset whose first axis counts frames.
  template <typename T>
  std::vector<T> ReadSlice(std::uint64_t index) const;
  std::string ReadString() const;

  // Appends one frame (the shape of the remaining axes) to an extendible dataset.
  template <typename T>
  void Append(const T* frame);
  // Overwrites frame `index` (along axis 0) of a fixed-size dataset in place.
  template <typename T>
  void WriteSlice(std::uint64_t index, const T* frame);

  // Fixed-width string arrays (CreateFixedStrings): entry `index` set in place
  // (truncated to the width), and all entries read back.
  void WriteStringAt(std::uint64_t index, const std::string& text);
  std::vector<std::string> ReadFixedStrings() const;

  // Makes `scale` (a 1-D dataset whose length is this dataset's dimension
  // `dim`) an HDF5 dimension scale and attaches it to that dimension
  // (H5DSset_scale, H5DSattach_scale of HDF5's high-level library): h5py
  // (`data.dims[dim][0]`), silx and h5web then know the axis of each
  // dimension. Only attributes change (DIMENSION_LIST here, CLASS, NAME and
  // REFERENCE_LIST on the scale), so it is safe on a preallocated journal
  // at creation. The scale is named after its dataset ("x").
  void AttachScale(const Dataset& scale, unsigned dim) const;
  // The dimension scales attached to dimension `dim` (their HDF5 paths).
  std::vector<std::string> AttachedScales(unsigned dim) const;

 private:
  friend class Group;
  using Object::Object;
};

class Group : public Object {
 public:
  // Creates a child group; `nx_class` (if any) is written as the NeXus NX_class attribute.
  Group CreateGroup(const std::string& name, const std::string& nx_class = "") const;
  Group OpenGroup(const std::string& name) const;
  bool Has(const std::string& name) const;  // a direct child link
  std::vector<std::string> Children() const;
  // What the direct child `name` is (a dataset, a group, or anything else:
  // a named datatype, a dangling or external link).
  enum class Kind { kGroup, kDataset, kOther };
  Kind ChildKind(const std::string& name) const;

  // A fixed-size array, deflate-compressed in chunks of its trailing 2 axes
  // when `compress` (else one chunk), Fletcher-32 checksummed unless empty.
  template <typename T>
  Dataset Write(const std::string& name, const T* data, const Dims& shape, bool compress = true) const;
  // A scalar UTF-8 string dataset.
  Dataset WriteString(const std::string& name, const std::string& text) const;
  // An empty dataset of frames: shape (0, frame...) growing along axis 0, one
  // chunk per frame, deflate level 4, Fletcher-32.
  template <typename T>
  Dataset CreateFrames(const std::string& name, const Dims& frame_shape) const;
  // A fixed-size array stored one chunk per entry of axis 0, uncompressed,
  // with all its space allocated at creation (and filled with `fill` when
  // `write_fill`; otherwise unwritten entries read as whatever the disk holds,
  // zeros on a new file, and creating a large one costs nothing): writing an
  // entry later (Dataset::WriteSlice) changes only its raw bytes, never the
  // file's metadata, so a process killed mid-write cannot damage the file's
  // structure (the poke journal).
  // With `write_fill` the chunks carry Fletcher-32 checksums (HDF5 then
  // writes every chunk at creation, which a filled dataset costs anyway);
  // without, they are unfiltered (see the checksum note above).
  // `one_chunk_per_entry` false stores it contiguously instead, unchecksummed
  // (HDF5 filters need chunks).
  template <typename T>
  Dataset CreatePreallocated(const std::string& name, const Dims& shape, T fill,
                             bool write_fill = true, bool one_chunk_per_entry = true) const;
  // A fixed-size array stored one chunk per entry of axis 0, each chunk
  // shuffled, deflated (`deflate_level` 1..9) and Fletcher-32 checksummed,
  // allocated as it is written (Dataset::WriteSlice) and never filled. For
  // files written in one go under a temporary name (h5::WriteAtomically):
  // without SWMR, HDF5 does not order a chunk's allocation against the
  // file's other metadata, so a process killed while such a dataset grows
  // can leave the file unreadable (a journal uses CreatePreallocated).
  template <typename T>
  Dataset CreateCompressedEntries(const std::string& name, const Dims& shape,
                                  int deflate_level) const;
  // The same for `count` fixed-width (`width` bytes, UTF-8, NUL-padded)
  // strings, stored contiguously.
  Dataset CreateFixedStrings(const std::string& name, std::uint64_t count, std::uint64_t width) const;
  Dataset OpenDataset(const std::string& name) const;

 protected:
  friend class File;
  using Object::Object;
};

class File : public Group {
 public:
  // Creates (truncating) the file. Throws IoError with the path. Messages
  // name the file `name` when given (the final name of a file written under
  // a temporary one), else `path`.
  static File Create(const std::string& path, const std::string& name = "");
  // Open an existing file. Each refuses, with one line naming the path, a
  // missing or non-regular file (a FIFO or device is never opened, so it
  // cannot block), a file that is not HDF5 ("not an HDF5 file"), one cut
  // short ("truncated or damaged (N bytes, HDF5 expects M)"), and one that
  // another process holds open (HDF5's file lock).
  static File OpenReadOnly(const std::string& path);
  static File OpenReadWrite(const std::string& path);
  // The same, but returns nullopt, instead of throwing, when the only
  // problem is that another process holds the file locked (so a caller may
  // wait for it).
  static std::optional<File> TryOpen(const std::string& path, bool write);

  void Flush() const;
  // Flushes and closes the file; throws IoError (a full disk, a write error)
  // if any of it did not reach the disk. Every Group, Dataset and copy of
  // this File must be destroyed (or be copies of it) by then, else the
  // close would wait for them and not report. After Close, the object is
  // empty: any use is a bug.
  void Close();
  // For a file about to be deleted (an output that failed): truncates it
  // to 0 bytes, so that HDF5's final flush finds room even on a full disk,
  // and closes it, ignoring errors.
  void Discard() noexcept;

 private:
  File(std::shared_ptr<internal::Id> id, std::string name, std::string disk_path)
      : Group(std::move(id), std::move(name), "/"), disk_path_(std::move(disk_path)) {}
  std::string disk_path_;  // the file on disk (messages may name another)
};

// Writes an HDF5 output through an AtomicFile (core/files.h): creates the
// temporary file, lets `fill` write it (objects it opens must be closed when
// it returns), closes it (File::Close) and commits it (AtomicFile::CommitNew
// when `never_replace`). If anything fails the temporary is discarded and
// target.path is left as it was.
void WriteAtomically(const OutputTarget& target, const std::function<void(const File&)>& fill,
                     bool never_replace = false);

extern template std::vector<std::uint16_t> Dataset::Read(const Dims*) const;
extern template std::vector<float> Dataset::Read(const Dims*) const;
extern template std::vector<double> Dataset::Read(const Dims*) const;
extern template std::vector<std::int64_t> Dataset::Read(const Dims*) const;
extern template std::vector<std::uint32_t> Dataset::Read(const Dims*) const;
extern template std::vector<std::uint32_t> Dataset::ReadSlice(std::uint64_t) const;
extern template void Dataset::WriteSlice(std::uint64_t, const std::uint16_t*);
extern template void Dataset::WriteSlice(std::uint64_t, const std::uint32_t*);
extern template Dataset Group::CreateCompressedEntries<std::uint16_t>(const std::string&, const Dims&,
                                                                      int) const;
extern template Dataset Group::CreateCompressedEntries<std::uint32_t>(const std::string&, const Dims&,
                                                                      int) const;
extern template Dataset Group::CreateCompressedEntries<float>(const std::string&, const Dims&,
                                                              int) const;
extern template std::vector<std::uint16_t> Dataset::ReadSlice(std::uint64_t) const;
extern template std::vector<std::int64_t> Dataset::ReadSlice(std::uint64_t) const;
extern template std::vector<float> Dataset::ReadSlice(std::uint64_t) const;
extern template std::vector<double> Dataset::ReadSlice(std::uint64_t) const;
extern template void Dataset::Append(const std::uint16_t*);
extern template void Dataset::Append(const float*);
extern template void Dataset::Append(const double*);
extern template void Dataset::WriteSlice(std::uint64_t, const float*);
extern template void Dataset::WriteSlice(std::uint64_t, const double*);
extern template void Dataset::WriteSlice(std::uint64_t, const std::int64_t*);
extern template Dataset Group::CreatePreallocated(const std::string&, const Dims&, float, bool,
                                                   bool) const;
extern template Dataset Group::CreatePreallocated(const std::string&, const Dims&, double, bool,
                                                   bool) const;
extern template Dataset Group::CreatePreallocated(const std::string&, const Dims&, std::int64_t, bool,
                                                   bool) const;
extern template Dataset Group::Write(const std::string&, const std::uint16_t*, const Dims&, bool) const;
extern template Dataset Group::Write(const std::string&, const float*, const Dims&, bool) const;
extern template Dataset Group::Write(const std::string&, const double*, const Dims&, bool) const;
extern template Dataset Group::Write(const std::string&, const std::int64_t*, const Dims&, bool) const;
extern template Dataset Group::CreateFrames<std::uint16_t>(const std::string&, const Dims&) const;
extern template Dataset Group::CreateFrames<float>(const std::string&, const Dims&) const;
extern template Dataset Group::CreateFrames<double>(const std::string&, const Dims&) const;

}  // namespace nlcs::h5
