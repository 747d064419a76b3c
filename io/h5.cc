#include "io/h5.h"

#include <fcntl.h>
#include <hdf5.h>
#include <hdf5_hl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>

#include "core/error.h"

namespace nlcs::h5 {

namespace internal {
struct Id {
  hid_t id = H5I_INVALID_HID;
  explicit Id(hid_t i) : id(i) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  // Errors on the way out are ignored here: writers that must know call
  // File::Close() first (see the closing note in h5.h).
  ~Id() {
    if (id < 0) return;
    switch (H5Iget_type(id)) {
      case H5I_FILE: H5Fclose(id); break;
      case H5I_GROUP: H5Gclose(id); break;
      case H5I_DATASET: H5Dclose(id); break;
      case H5I_ATTR: H5Aclose(id); break;
      case H5I_DATASPACE: H5Sclose(id); break;
      case H5I_DATATYPE: H5Tclose(id); break;
      case H5I_GENPROP_LST: H5Pclose(id); break;
      default: break;
    }
    H5Eclear2(H5E_DEFAULT);
  }
};
}  // namespace internal

namespace {

using internal::Id;

// Before any other HDF5 call: no error stack printed to stderr (nlcs reports
// one line instead), and no close of open files at exit, where HDF5 1.10
// would touch a file whose earlier close failed (a full disk) and crash.
void PrepareHdf5() {
  static std::once_flag once;
  std::call_once(once, [] {
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  });
}

// What HDF5's error stack says, reduced to what a user can act on.
struct Cause {
  std::string text;       // one line
  int system_error = 0;   // errno of a failed read/write/open, if HDF5 names one
  bool checksum = false;  // a Fletcher-32 (or other filter) check failed: damaged bytes
  bool not_hdf5 = false;  // no HDF5 signature
  bool truncated = false;
  unsigned long long size = 0, expected_size = 0;  // when truncated
  bool locked = false;                             // HDF5's file lock is held by another process
};

// Takes (and clears) the current HDF5 error stack.
Cause TakeHdf5Error() {
  struct Walk {
    Cause cause;
    std::string innermost;
  } walk;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        Walk& w = *static_cast<Walk*>(data);
        Cause& c = w.cause;
        const std::string desc = e->desc != nullptr ? e->desc : "";
        if (n == 0) w.innermost = desc;
        if (e->min_num == H5E_NOTHDF5) c.not_hdf5 = true;
        if (e->min_num == H5E_CANTLOCKFILE) c.locked = true;
        if (e->min_num == H5E_TRUNCATED) {
          c.truncated = true;
          std::sscanf(desc.c_str(),
                      "truncated file: eof = %llu, sblock->base_addr = %*u, stored_eof = %llu",
                      &c.size, &c.expected_size);
        }
        // The Fletcher-32 filter's own words; a filter failing on read is damage too.
        if (desc.find("Fletcher32") != std::string::npos ||
            (e->maj_num == H5E_PLINE && e->min_num == H5E_READERROR)) {
          c.checksum = true;
        }
        // A failed system call: "..., errno = 28, error message = 'No space left on device', ...".
        const size_t at = desc.find("errno = ");
        if (at != std::string::npos && c.system_error == 0)
          c.system_error = std::atoi(desc.c_str() + at + 8);
        return 0;
      },
      &walk);
  H5Eclear2(H5E_DEFAULT);
  Cause& cause = walk.cause;
  if (cause.system_error != 0) {
    cause.text = std::strerror(cause.system_error);
  } else if (cause.checksum) {
    cause.text = "checksum mismatch: the stored bytes are damaged";
  } else {
    // HDF5's descriptions may hold a ctime string and its newline.
    cause.text = walk.innermost.empty() ? "HDF5 error" : OneLine(walk.innermost);
  }
  return cause;
}

// "<where>: <what> (<cause>)", and what to do when the cause says.
[[noreturn]] void Throw(const std::string& where, const std::string& what) {
  const Cause cause = TakeHdf5Error();
  std::string advice;
  if (cause.system_error == ENOSPC || cause.system_error == EDQUOT) {
    advice = "; the disk is full: free space or write elsewhere";
  } else if (cause.system_error == EFBIG) {
    advice = "; the file is larger than this file system or process allows";
  } else if (cause.checksum) {
    advice = "; the file is damaged: restore it from a copy or make it again";
  }
  throw IoError(Concat(where, ": ", what, " (", cause.text, ")", advice));
}

std::shared_ptr<Id> Check(hid_t id, const std::string& where, const std::string& what) {
  if (id < 0) Throw(where, what);
  return std::make_shared<Id>(id);
}

void CheckStatus(herr_t status, const std::string& where, const std::string& what) {
  if (status < 0) Throw(where, what);
}

hid_t NativeType(Type t) {
  switch (t) {
    case Type::kUint16: return H5T_NATIVE_UINT16;
    case Type::kUint32: return H5T_NATIVE_UINT32;
    case Type::kInt64: return H5T_NATIVE_INT64;
    case Type::kFloat32: return H5T_NATIVE_FLOAT;
    case Type::kFloat64: return H5T_NATIVE_DOUBLE;
  }
  return H5T_NATIVE_DOUBLE;
}

}  // namespace

const char* TypeName(Type t) {
  switch (t) {
    case Type::kUint16: return "uint16";
    case Type::kUint32: return "uint32";
    case Type::kInt64: return "int64";
    case Type::kFloat32: return "float32";
    case Type::kFloat64: return "float64";
  }
  return "?";
}

namespace {

std::shared_ptr<Id> StringType() {
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return std::make_shared<Id>(t);
}

std::string Join(const std::string& parent, const std::string& name) {
  return parent == "/" ? "/" + name : parent + "/" + name;
}

std::shared_ptr<Id> Space(const Dims& dims, const Dims* max = nullptr) {
  std::vector<hsize_t> d(dims.begin(), dims.end());
  std::vector<hsize_t> m;
  if (max != nullptr) m.assign(max->begin(), max->end());
  return std::make_shared<Id>(
      H5Screate_simple(static_cast<int>(d.size()), d.data(), max ? m.data() : nullptr));
}

// Replaces an attribute of that name, then writes it.
std::shared_ptr<Id> NewAttribute(hid_t object, const std::string& name, hid_t type, hid_t space,
                                 const std::string& where) {
  if (H5Aexists(object, name.c_str()) > 0) H5Adelete(object, name.c_str());
  return Check(H5Acreate2(object, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), where,
               "cannot create attribute " + name);
}

}  // namespace

// ------------------------------------------------------------------ Object

Object::Object(std::shared_ptr<internal::Id> id, std::string file, std::string path)
    : id_(std::move(id)), file_(std::move(file)), path_(std::move(path)) {}

std::string Object::Where() const { return file_ + ":" + path_; }

void Object::SetAttribute(const std::string& name, const std::string& value) const {
  auto type = StringType();
  auto space = std::make_shared<Id>(H5Screate(H5S_SCALAR));
  auto attr = NewAttribute(id_->id, name, type->id, space->id, Where());
  const char* data = value.c_str();
  CheckStatus(H5Awrite(attr->id, type->id, &data), Where(), "cannot write attribute " + name);
}

void Object::SetAttribute(const std::string& name, double value) const {
  auto space = std::make_shared<Id>(H5Screate(H5S_SCALAR));
  auto attr = NewAttribute(id_->id, name, H5T_NATIVE_DOUBLE, space->id, Where());
  CheckStatus(H5Awrite(attr->id, H5T_NATIVE_DOUBLE, &value), Where(), "cannot write attribute " + name);
}

void Object::SetAttribute(const std::string& name, std::int64_t value) const {
  auto space = std::make_shared<Id>(H5Screate(H5S_SCALAR));
  auto attr = NewAttribute(id_->id, name, H5T_NATIVE_INT64, space->id, Where());
  CheckStatus(H5Awrite(attr->id, H5T_NATIVE_INT64, &value), Where(), "cannot write attribute " + name);
}

void Object::SetAttribute(const std::string& name, const std::vector<double>& values) const {
  auto space = Space({values.size()});
  auto attr = NewAttribute(id_->id, name, H5T_NATIVE_DOUBLE, space->id, Where());
  CheckStatus(H5Awrite(attr->id, H5T_NATIVE_DOUBLE, values.data()), Where(),
              "cannot write attribute " + name);
}

void Object::SetAttribute(const std::string& name, const std::vector<std::int64_t>& values) const {
  auto space = Space({values.size()});
  auto attr = NewAttribute(id_->id, name, H5T_NATIVE_INT64, space->id, Where());
  CheckStatus(H5Awrite(attr->id, H5T_NATIVE_INT64, values.data()), Where(),
              "cannot write attribute " + name);
}

void Object::SetAttribute(const std::string& name, const std::vector<std::string>& values) const {
  auto type = StringType();
  auto space = Space({values.size()});
  auto attr = NewAttribute(id_->id, name, type->id, space->id, Where());
  std::vector<const char*> data;
  for (const std::string& v : values) data.push_back(v.c_str());
  if (data.empty()) return;  // an empty list: the zero-size attribute needs no data
  CheckStatus(H5Awrite(attr->id, type->id, data.data()), Where(), "cannot write attribute " + name);
}

void Object::UpdateAttribute(const std::string& name, std::int64_t value) const {
  if (H5Aexists(id_->id, name.c_str()) <= 0) {
    throw IoError(Concat(Where(), ": attribute ", name, " is missing (the file was not written by "
                         "this nlcs schema, or is damaged)"));
  }
  auto attr = Check(H5Aopen(id_->id, name.c_str(), H5P_DEFAULT), Where(), "cannot open attribute " + name);
  CheckStatus(H5Awrite(attr->id, H5T_NATIVE_INT64, &value), Where(), "cannot write attribute " + name);
}

bool Object::HasAttribute(const std::string& name) const {
  return H5Aexists(id_->id, name.c_str()) > 0;
}

namespace {
std::shared_ptr<Id> OpenAttribute(hid_t object, const std::string& name, const std::string& where) {
  if (H5Aexists(object, name.c_str()) <= 0) {
    throw IoError(Concat(where, ": attribute ", name, " is missing (the file was not written by "
                         "this nlcs schema, or is damaged)"));
  }
  return Check(H5Aopen(object, name.c_str(), H5P_DEFAULT), where, "cannot open attribute " + name);
}

hssize_t AttributeSize(hid_t attr) {
  auto space = std::make_shared<Id>(H5Aget_space(attr));
  return H5Sget_simple_extent_npoints(space->id);
}
}  // namespace

std::string Object::StringAttribute(const std::string& name) const {
  auto attr = OpenAttribute(id_->id, name, Where());
  auto file_type = std::make_shared<Id>(H5Aget_type(attr->id));
  if (H5Tget_class(file_type->id) != H5T_STRING || AttributeSize(attr->id) != 1) {
    throw IoError(Concat(Where(), ": attribute ", name, " is not a string"));
  }
  if (H5Tis_variable_str(file_type->id) > 0) {
    auto type = StringType();
    char* data = nullptr;
    CheckStatus(H5Aread(attr->id, type->id, &data), Where(), "cannot read attribute " + name);
    std::string out = data ? data : "";
    H5free_memory(data);
    return out;
  }
  const size_t size = H5Tget_size(file_type->id);
  std::string out(size, '\0');
  auto type = std::make_shared<Id>(H5Tcopy(H5T_C_S1));
  H5Tset_size(type->id, size);
  CheckStatus(H5Aread(attr->id, type->id, out.data()), Where(), "cannot read attribute " + name);
  out.resize(out.find('\0') == std::string::npos ? out.size() : out.find('\0'));
  return out;
}

std::vector<double> Object::DoublesAttribute(const std::string& name) const {
  auto attr = OpenAttribute(id_->id, name, Where());
  auto file_type = std::make_shared<Id>(H5Aget_type(attr->id));
  const H5T_class_t cls = H5Tget_class(file_type->id);
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) {
    throw IoError(Concat(Where(), ": attribute ", name, " is not numeric"));
  }
  std::vector<double> out(AttributeSize(attr->id));
  CheckStatus(H5Aread(attr->id, H5T_NATIVE_DOUBLE, out.data()), Where(),
              "cannot read attribute " + name);
  return out;
}

std::vector<std::string> Object::StringsAttribute(const std::string& name) const {
  auto attr = OpenAttribute(id_->id, name, Where());
  auto file_type = std::make_shared<Id>(H5Aget_type(attr->id));
  if (H5Tget_class(file_type->id) != H5T_STRING || H5Tis_variable_str(file_type->id) <= 0) {
    throw IoError(Concat(Where(), ": attribute ", name, " is not an array of strings"));
  }
  std::vector<char*> data(AttributeSize(attr->id), nullptr);
  if (data.empty()) return {};  // an empty list (HDF5 refuses a read into no buffer)
  auto type = StringType();
  CheckStatus(H5Aread(attr->id, type->id, data.data()), Where(), "cannot read attribute " + name);
  std::vector<std::string> out;
  for (char* d : data) {
    out.push_back(d ? d : "");
    H5free_memory(d);
  }
  return out;
}

double Object::DoubleAttribute(const std::string& name) const {
  const std::vector<double> v = DoublesAttribute(name);
  if (v.size() != 1) throw IoError(Concat(Where(), ": attribute ", name, " is not a scalar"));
  return v[0];
}

std::int64_t Object::IntAttribute(const std::string& name) const {
  auto attr = OpenAttribute(id_->id, name, Where());
  auto file_type = std::make_shared<Id>(H5Aget_type(attr->id));
  if (H5Tget_class(file_type->id) != H5T_INTEGER || AttributeSize(attr->id) != 1) {
    throw IoError(Concat(Where(), ": attribute ", name, " is not an integer scalar"));
  }
  std::int64_t v = 0;
  CheckStatus(H5Aread(attr->id, H5T_NATIVE_INT64, &v), Where(), "cannot read attribute " + name);
  return v;
}

// ----------------------------------------------------------------- Dataset

void Dataset::AttachScale(const Dataset& scale, unsigned dim) const {
  const Dims shape = Shape(), scale_shape = scale.Shape();
  NLCS_CHECK(dim < shape.size() && scale_shape.size() == 1 && scale_shape[0] == shape[dim],
             "dimension scale ", scale.path(), " does not fit dimension ", dim, " of ", path());
  const htri_t is_scale = H5DSis_scale(scale.id_->id);
  if (is_scale < 0) Throw(scale.Where(), "cannot read whether it is a dimension scale");
  if (is_scale == 0) {
    const std::string name = scale.path().substr(scale.path().rfind('/') + 1);
    CheckStatus(H5DSset_scale(scale.id_->id, name.c_str()), scale.Where(),
                "cannot make it a dimension scale");
  }
  CheckStatus(H5DSattach_scale(id_->id, scale.id_->id, dim), Where(),
              Concat("cannot attach ", scale.path(), " to dimension ", dim));
}

std::vector<std::string> Dataset::AttachedScales(unsigned dim) const {
  std::vector<std::string> paths;
  const int n = H5DSget_num_scales(id_->id, dim);
  H5Eclear2(H5E_DEFAULT);  // no DIMENSION_LIST is an error to HDF5
  if (n <= 0) return paths;
  struct Visit {
    std::vector<std::string>* paths;
  } visit{&paths};
  H5DSiterate_scales(
      id_->id, dim, nullptr,
      [](hid_t, unsigned, hid_t scale, void* data) -> herr_t {
        const ssize_t size = H5Iget_name(scale, nullptr, 0);
        if (size <= 0) return 0;
        std::string name(static_cast<size_t>(size), '\0');
        H5Iget_name(scale, name.data(), name.size() + 1);
        static_cast<Visit*>(data)->paths->push_back(name);
        return 0;
      },
      &visit);
  H5Eclear2(H5E_DEFAULT);
  return paths;
}

Dims Dataset::Shape() const {
  auto space = Check(H5Dget_space(id_->id), Where(), "cannot read the shape");
  const int rank = H5Sget_simple_extent_ndims(space->id);
  std::vector<hsize_t> d(std::max(rank, 0));
  H5Sget_simple_extent_dims(space->id, d.data(), nullptr);
  return Dims(d.begin(), d.end());
}

Type Dataset::ElementType() const {
  auto t = Check(H5Dget_type(id_->id), Where(), "cannot read the element type");
  const H5T_class_t cls = H5Tget_class(t->id);
  const size_t size = H5Tget_size(t->id);
  if (cls == H5T_FLOAT) {
    if (size == 4) return Type::kFloat32;
    if (size == 8) return Type::kFloat64;
    throw IoError(Concat(Where(), ": holds ", 8 * size, "-bit floats, not a type nlcs stores"));
  }
  if (cls == H5T_INTEGER) {
    const bool is_signed = H5Tget_sign(t->id) == H5T_SGN_2;
    if (!is_signed && size == 2) return Type::kUint16;
    if (!is_signed && size == 4) return Type::kUint32;
    if (is_signed && size == 8) return Type::kInt64;
    throw IoError(Concat(Where(), ": holds ", is_signed ? "int" : "uint", 8 * size,
                         " integers, not a type nlcs stores"));
  }
  throw IoError(Concat(Where(), ": not a numeric dataset"));
}

bool Dataset::IsString() const {
  auto t = Check(H5Dget_type(id_->id), Where(), "cannot read the element type");
  return H5Tget_class(t->id) == H5T_STRING;
}

bool Dataset::HasChecksum() const {
  auto plist = Check(H5Dget_create_plist(id_->id), Where(), "cannot read the storage properties");
  unsigned flags = 0;
  size_t num_values = 0;
  const herr_t found = H5Pget_filter_by_id2(plist->id, H5Z_FILTER_FLETCHER32, &flags, &num_values,
                                            nullptr, 0, nullptr, nullptr);
  H5Eclear2(H5E_DEFAULT);  // "not found" is an error to HDF5
  return found >= 0;
}

template <typename T>
std::vector<T> Dataset::Read(const Dims* expect) const {
  const Dims shape = Shape();
  if (expect != nullptr && shape != *expect) {
    std::string got, want;
    for (auto d : shape) got += (got.empty() ? "" : "x") + std::to_string(d);
    for (auto d : *expect) want += (want.empty() ? "" : "x") + std::to_string(d);
    throw IoError(Concat(Where(), ": shape ", got, ", expected ", want));
  }
  std::uint64_t n = 1;
  for (auto d : shape) n *= d;
  std::vector<T> out(n);
  CheckStatus(H5Dread(id_->id, NativeType(TypeOf<T>()), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
              Where(), "cannot read");
  return out;
}

template <typename T>
std::vector<T> Dataset::ReadSlice(std::uint64_t index) const {
  const Dims shape = Shape();
  if (shape.empty() || index >= shape[0]) {
    throw IoError(Concat(Where(), ": frame ", index, " does not exist (", shape.empty() ? 0 : shape[0],
                         " frames)"));
  }
  std::vector<hsize_t> start(shape.size(), 0), count(shape.begin(), shape.end());
  start[0] = index;
  count[0] = 1;
  auto file_space = Check(H5Dget_space(id_->id), Where(), "cannot read the shape");
  H5Sselect_hyperslab(file_space->id, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  auto memory = std::make_shared<Id>(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
  std::uint64_t n = 1;
  for (size_t i = 1; i < shape.size(); ++i) n *= shape[i];
  std::vector<T> out(n);
  CheckStatus(H5Dread(id_->id, NativeType(TypeOf<T>()), memory->id, file_space->id, H5P_DEFAULT,
                      out.data()),
              Where(), Concat("cannot read entry ", index));
  return out;
}

std::string Dataset::ReadString() const {
  auto file_type = std::make_shared<Id>(H5Dget_type(id_->id));
  if (H5Tget_class(file_type->id) != H5T_STRING) throw IoError(Concat(Where(), ": not a string"));
  auto type = StringType();
  char* data = nullptr;
  CheckStatus(H5Dread(id_->id, type->id, H5S_ALL, H5S_ALL, H5P_DEFAULT, &data), Where(),
              "cannot read the string");
  std::string out = data ? data : "";
  H5free_memory(data);
  return out;
}

template <typename T>
void Dataset::Append(const T* frame) {
  Dims shape = Shape();
  std::vector<hsize_t> extent(shape.begin(), shape.end());
  const hsize_t index = extent[0];
  extent[0] += 1;
  CheckStatus(H5Dset_extent(id_->id, extent.data()), Where(), "cannot grow the dataset");
  auto file_space = Check(H5Dget_space(id_->id), Where(), "cannot read the shape");
  std::vector<hsize_t> start(extent.size(), 0), count(extent.begin(), extent.end());
  start[0] = index;
  count[0] = 1;
  H5Sselect_hyperslab(file_space->id, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  auto memory = std::make_shared<Id>(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
  CheckStatus(H5Dwrite(id_->id, NativeType(TypeOf<T>()), memory->id, file_space->id, H5P_DEFAULT,
                       frame),
              Where(), Concat("cannot write frame ", index));
}

namespace {
// The file space of entry `index` along axis 0 of `dataset`, and a memory space for it.
std::pair<std::shared_ptr<Id>, std::shared_ptr<Id>> SliceSpaces(hid_t dataset, const Dims& shape,
                                                                std::uint64_t index,
                                                                const std::string& where) {
  if (shape.empty() || index >= shape[0]) {
    throw IoError(Concat(where, ": entry ", index, " does not exist (", shape.empty() ? 0 : shape[0],
                         " entries)"));
  }
  std::vector<hsize_t> start(shape.size(), 0), count(shape.begin(), shape.end());
  start[0] = index;
  count[0] = 1;
  auto file_space = Check(H5Dget_space(dataset), where, "cannot read the shape");
  H5Sselect_hyperslab(file_space->id, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  auto memory = std::make_shared<Id>(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
  return {file_space, memory};
}

std::shared_ptr<Id> FixedStringType(std::uint64_t width) {
  hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, width);
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return std::make_shared<Id>(t);
}

// Chunked one entry of axis 0 per chunk (or contiguous), space allocated
// (and filled) at creation; filled chunks carry checksums.
std::shared_ptr<Id> PreallocatedPlist(const Dims& shape, hid_t type, const void* fill,
                                      bool write_fill, bool one_chunk_per_entry) {
  auto plist = std::make_shared<Id>(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(plist->id, 0);
  if (one_chunk_per_entry) {
    std::vector<hsize_t> chunk(shape.begin(), shape.end());
    for (hsize_t& c : chunk) c = std::max<hsize_t>(c, 1);
    chunk[0] = 1;
    H5Pset_chunk(plist->id, static_cast<int>(chunk.size()), chunk.data());
    // HDF5 writes every filtered chunk at allocation, whatever the fill time:
    // only a dataset filled anyway gets the filter (h5.h, "Checksums").
    if (write_fill) H5Pset_fletcher32(plist->id);
  } else {
    H5Pset_layout(plist->id, H5D_CONTIGUOUS);
  }
  H5Pset_alloc_time(plist->id, H5D_ALLOC_TIME_EARLY);
  H5Pset_fill_time(plist->id, write_fill ? H5D_FILL_TIME_ALLOC : H5D_FILL_TIME_NEVER);
  H5Pset_fill_value(plist->id, type, fill);
  return plist;
}
}  // namespace

template <typename T>
void Dataset::WriteSlice(std::uint64_t index, const T* frame) {
  auto [file_space, memory] = SliceSpaces(id_->id, Shape(), index, Where());
  CheckStatus(H5Dwrite(id_->id, NativeType(TypeOf<T>()), memory->id, file_space->id, H5P_DEFAULT,
                       frame),
              Where(), Concat("cannot write entry ", index));
}

void Dataset::WriteStringAt(std::uint64_t index, const std::string& text) {
  auto file_type = std::make_shared<Id>(H5Dget_type(id_->id));
  if (H5Tget_class(file_type->id) != H5T_STRING || H5Tis_variable_str(file_type->id) > 0) {
    throw IoError(Concat(Where(), ": not a fixed-width string array"));
  }
  const size_t width = H5Tget_size(file_type->id);
  std::string padded = text.substr(0, width);
  padded.resize(width, '\0');
  auto type = FixedStringType(width);
  auto [file_space, memory] = SliceSpaces(id_->id, Shape(), index, Where());
  CheckStatus(H5Dwrite(id_->id, type->id, memory->id, file_space->id, H5P_DEFAULT, padded.data()),
              Where(), Concat("cannot write entry ", index));
}

std::vector<std::string> Dataset::ReadFixedStrings() const {
  auto file_type = std::make_shared<Id>(H5Dget_type(id_->id));
  if (H5Tget_class(file_type->id) != H5T_STRING || H5Tis_variable_str(file_type->id) > 0) {
    throw IoError(Concat(Where(), ": not a fixed-width string array"));
  }
  const size_t width = H5Tget_size(file_type->id);
  const Dims shape = Shape();
  std::uint64_t n = 1;
  for (auto d : shape) n *= d;
  std::string buffer(n * width, '\0');
  auto type = FixedStringType(width);
  CheckStatus(H5Dread(id_->id, type->id, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()), Where(),
              "cannot read");
  std::vector<std::string> out;
  for (std::uint64_t i = 0; i < n; ++i) {
    std::string s = buffer.substr(i * width, width);
    s.resize(s.find('\0') == std::string::npos ? s.size() : s.find('\0'));
    out.push_back(std::move(s));
  }
  return out;
}

// ------------------------------------------------------------------- Group

Group Group::CreateGroup(const std::string& name, const std::string& nx_class) const {
  const std::string path = Join(path_, name);
  auto gcpl = std::make_shared<Id>(H5Pcreate(H5P_GROUP_CREATE));
  H5Pset_obj_track_times(gcpl->id, 0);
  auto id = Check(H5Gcreate2(id_->id, name.c_str(), H5P_DEFAULT, gcpl->id, H5P_DEFAULT),
                  file_ + ":" + path, "cannot create group");
  Group g(id, file_, path);
  if (!nx_class.empty()) g.SetAttribute("NX_class", nx_class);
  return g;
}

Group Group::OpenGroup(const std::string& name) const {
  const std::string path = Join(path_, name);
  if (!Has(name)) {
    throw IoError(Concat(file_, ":", path, ": group is missing (the file was not written by this "
                         "nlcs schema, or is damaged)"));
  }
  return Group(Check(H5Gopen2(id_->id, name.c_str(), H5P_DEFAULT), file_ + ":" + path,
                     "cannot open group"),
               file_, path);
}

bool Group::Has(const std::string& name) const {
  return H5Lexists(id_->id, name.c_str(), H5P_DEFAULT) > 0;
}

Group::Kind Group::ChildKind(const std::string& name) const {
  if (!Has(name)) return Kind::kOther;
  H5O_info_t info{};
  if (H5Oget_info_by_name2(id_->id, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
    H5Eclear2(H5E_DEFAULT);  // a dangling soft or external link
    return Kind::kOther;
  }
  if (info.type == H5O_TYPE_GROUP) return Kind::kGroup;
  if (info.type == H5O_TYPE_DATASET) return Kind::kDataset;
  return Kind::kOther;
}

std::vector<std::string> Group::Children() const {
  std::vector<std::string> names;
  H5Literate(
      id_->id, H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->push_back(name);
        return 0;
      },
      &names);
  return names;
}

namespace {
// Chunks of at most this many bytes: HDF5 refuses chunks of 4 GiB or more,
// and a chunk is read whole.
constexpr std::uint64_t kMaxChunkBytes = std::uint64_t{1} << 30;

// A fixed-size array's chunking: one 2-D plane per chunk when `planes`
// (compressed arrays), else the whole array, halved along axis 0 until it
// fits kMaxChunkBytes.
std::vector<hsize_t> WriteChunk(const Dims& shape, size_t element_size, bool planes) {
  std::vector<hsize_t> chunk(shape.begin(), shape.end());
  if (planes) {
    for (size_t i = 0; i + 2 < chunk.size(); ++i) chunk[i] = 1;
  }
  const auto bytes = [&] {
    std::uint64_t n = element_size;
    for (hsize_t c : chunk) n *= c;
    return n;
  };
  for (size_t axis = 0; axis < chunk.size() && bytes() > kMaxChunkBytes; ++axis) {
    while (chunk[axis] > 1 && bytes() > kMaxChunkBytes) chunk[axis] = (chunk[axis] + 1) / 2;
  }
  return chunk;
}
}  // namespace

template <typename T>
Dataset Group::Write(const std::string& name, const T* data, const Dims& shape, bool compress) const {
  const std::string where = file_ + ":" + Join(path_, name);
  auto space = Space(shape);
  auto plist = std::make_shared<Id>(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(plist->id, 0);  // same inputs, same bytes
  std::uint64_t count = 1;
  for (auto d : shape) count *= d;
  if (count > 0 &&
      !shape.empty()) {  // an empty array has nothing to check (and HDF5 no chunk for it)
    const bool planes = compress && shape.size() >= 2;
    const std::vector<hsize_t> chunk = WriteChunk(shape, sizeof(T), planes);
    H5Pset_chunk(plist->id, static_cast<int>(chunk.size()), chunk.data());
    // Byte shuffle, then the fastest deflate: on double images shuffle + level 1
    // stores about what level 4 alone does, in a fraction of the time (a
    // result file's writing was a fifth of a short `nlcs retrieve`).
    if (planes) {
      H5Pset_shuffle(plist->id);
      H5Pset_deflate(plist->id, 1);
    }
    H5Pset_fletcher32(plist->id);  // after deflate: the checksum covers the stored bytes
  }
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), NativeType(TypeOf<T>()), space->id, H5P_DEFAULT,
                             plist->id, H5P_DEFAULT),
                  where, "cannot create dataset");
  CheckStatus(H5Dwrite(id->id, NativeType(TypeOf<T>()), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), where,
              "cannot write dataset");
  return Dataset(id, file_, Join(path_, name));
}

Dataset Group::WriteString(const std::string& name, const std::string& text) const {
  const std::string where = file_ + ":" + Join(path_, name);
  auto type = StringType();
  auto space = std::make_shared<Id>(H5Screate(H5S_SCALAR));
  auto plist = std::make_shared<Id>(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(plist->id, 0);
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), type->id, space->id, H5P_DEFAULT, plist->id,
                             H5P_DEFAULT),
                  where, "cannot create dataset");
  const char* data = text.c_str();
  CheckStatus(H5Dwrite(id->id, type->id, H5S_ALL, H5S_ALL, H5P_DEFAULT, &data), where,
              "cannot write dataset");
  return Dataset(id, file_, Join(path_, name));
}

template <typename T>
Dataset Group::CreateFrames(const std::string& name, const Dims& frame_shape) const {
  const std::string where = file_ + ":" + Join(path_, name);
  Dims shape = {0};
  Dims max = {H5S_UNLIMITED};
  shape.insert(shape.end(), frame_shape.begin(), frame_shape.end());
  max.insert(max.end(), frame_shape.begin(), frame_shape.end());
  auto space = Space(shape, &max);
  auto plist = std::make_shared<Id>(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(plist->id, 0);
  std::vector<hsize_t> chunk(shape.begin(), shape.end());
  chunk[0] = 1;  // one frame per chunk: appending never rewrites earlier frames
  H5Pset_chunk(plist->id, static_cast<int>(chunk.size()), chunk.data());
  H5Pset_deflate(plist->id, 4);
  H5Pset_fletcher32(plist->id);
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), NativeType(TypeOf<T>()), space->id, H5P_DEFAULT,
                             plist->id, H5P_DEFAULT),
                  where, "cannot create dataset");
  return Dataset(id, file_, Join(path_, name));
}

template <typename T>
Dataset Group::CreatePreallocated(const std::string& name, const Dims& shape, T fill,
                                  bool write_fill, bool one_chunk_per_entry) const {
  const std::string where = file_ + ":" + Join(path_, name);
  NLCS_CHECK(!shape.empty(), where, ": a preallocated dataset needs an axis 0");
  auto space = Space(shape);
  auto plist = PreallocatedPlist(shape, NativeType(TypeOf<T>()), &fill, write_fill, one_chunk_per_entry);
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), NativeType(TypeOf<T>()), space->id, H5P_DEFAULT,
                             plist->id, H5P_DEFAULT),
                  where, "cannot create dataset");
  return Dataset(id, file_, Join(path_, name));
}

template <typename T>
Dataset Group::CreateCompressedEntries(const std::string& name, const Dims& shape,
                                       int deflate_level) const {
  const std::string where = file_ + ":" + Join(path_, name);
  NLCS_CHECK(!shape.empty(), where, ": a dataset of entries needs an axis 0");
  NLCS_CHECK(deflate_level >= 1 && deflate_level <= 9, where, ": deflate level ", deflate_level);
  auto space = Space(shape);
  auto plist = std::make_shared<Id>(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(plist->id, 0);
  std::vector<hsize_t> chunk(shape.begin(), shape.end());
  for (hsize_t& c : chunk) c = std::max<hsize_t>(c, 1);
  chunk[0] = 1;
  H5Pset_chunk(plist->id, static_cast<int>(chunk.size()), chunk.data());
  // Shuffle puts the bytes of equal significance together (the high bytes of
  // detector counts are nearly constant), then deflate; the checksum last,
  // so it covers the bytes on disk.
  H5Pset_shuffle(plist->id);
  H5Pset_deflate(plist->id, static_cast<unsigned>(deflate_level));
  H5Pset_fletcher32(plist->id);
  H5Pset_alloc_time(plist->id, H5D_ALLOC_TIME_INCR);
  H5Pset_fill_time(plist->id, H5D_FILL_TIME_NEVER);
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), NativeType(TypeOf<T>()), space->id, H5P_DEFAULT,
                             plist->id, H5P_DEFAULT),
                  where, "cannot create dataset");
  return Dataset(id, file_, Join(path_, name));
}

Dataset Group::CreateFixedStrings(const std::string& name, std::uint64_t count,
                                  std::uint64_t width) const {
  const std::string where = file_ + ":" + Join(path_, name);
  NLCS_CHECK(width > 0, where, ": string width 0");
  auto type = FixedStringType(width);
  auto space = Space({count});
  const std::string fill(width, '\0');
  auto plist = PreallocatedPlist({count}, type->id, fill.data(), true, false);
  auto id = Check(H5Dcreate2(id_->id, name.c_str(), type->id, space->id, H5P_DEFAULT, plist->id,
                             H5P_DEFAULT),
                  where, "cannot create dataset");
  return Dataset(id, file_, Join(path_, name));
}

Dataset Group::OpenDataset(const std::string& name) const {
  const std::string path = Join(path_, name);
  if (!Has(name)) {
    throw IoError(Concat(file_, ":", path, ": dataset is missing (the file was not written by this "
                         "nlcs schema, or is damaged)"));
  }
  // In a file open for writing (the poke journal, edits), no chunk cache: a
  // written chunk goes through the filters to the disk within H5Dwrite, so a
  // full disk is that call's error. A cached chunk would be written when the
  // dataset closes, where a failure cannot be reported. (H5Dflush would
  // write it too, but also the chunk index ahead of the superblock, which a
  // process killed in between leaves inconsistent.)
  auto dapl = std::make_shared<Id>(H5Pcreate(H5P_DATASET_ACCESS));
  const hid_t file = H5Iget_file_id(id_->id);
  unsigned intent = H5F_ACC_RDONLY;
  if (file >= 0) {
    H5Fget_intent(file, &intent);
    H5Fclose(file);  // the extra reference H5Iget_file_id took
  }
  if (intent & H5F_ACC_RDWR) H5Pset_chunk_cache(dapl->id, 0, 0, 1.0);
  return Dataset(Check(H5Dopen2(id_->id, name.c_str(), dapl->id), file_ + ":" + path,
                       "cannot open dataset"),
                 file_, path);
}

// -------------------------------------------------------------------- File

File File::Create(const std::string& path, const std::string& name) {
  PrepareHdf5();
  const std::string shown = name.empty() ? path : name;
  auto id = Check(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), shown,
                  "cannot create the HDF5 file; check the folder exists and is writable");
  return File(id, shown, path);
}

namespace {
// HDF5 file signature (format spec, superblock): at byte 0, 512, 1024, 2048, ...
constexpr char kSignature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};

// Whether `path` (a regular file of `size` bytes) holds the HDF5 signature
// where HDF5 looks for it. Opened without blocking, read with pread.
bool HasSignature(const std::string& path, std::uintmax_t size) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return false;
  bool found = false;
  for (std::uintmax_t offset = 0; offset + sizeof kSignature <= size && !found;
       offset = offset == 0 ? 512 : 2 * offset) {
    char bytes[sizeof kSignature];
    found = ::pread(fd, bytes, sizeof bytes, static_cast<off_t>(offset)) == sizeof bytes &&
            std::memcmp(bytes, kSignature, sizeof bytes) == 0;
  }
  ::close(fd);
  return found;
}

// Opens `path`: the handle, or H5I_INVALID_HID if another process holds
// HDF5's lock on it; throws IoError for anything else.
hid_t OpenHandle(const std::string& path, bool write) {
  PrepareHdf5();
  const std::uintmax_t size = RequireRegularFile(path, "the HDF5 file");
  if (!HasSignature(path, size)) {
    throw IoError(Concat(path, ": not an HDF5 file (", size,
                         " bytes without the HDF5 signature); "
                         "give a file nlcs wrote"));
  }
  const hid_t handle = H5Fopen(path.c_str(), write ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  if (handle >= 0) return handle;
  const Cause cause = TakeHdf5Error();
  if (cause.locked) return H5I_INVALID_HID;
  if (cause.truncated) {
    throw IoError(Concat(path, ": truncated or damaged (", cause.size, " bytes, HDF5 expects ",
                         cause.expected_size,
                         "); it was cut short (a full disk, an interrupted "
                         "copy): copy it again or make it again"));
  }
  if (cause.system_error == EACCES || cause.system_error == EPERM || cause.system_error == EROFS) {
    throw IoError(Concat(path, ": cannot be opened", write ? " for writing" : "", " (", cause.text,
                         "); check its permissions"));
  }
  throw IoError(Concat(path, ": HDF5 cannot open it (", cause.text,
                       "); if it is damaged, copy it "
                       "again or make it again"));
}

std::string LockedMessage(const std::string& path) {
  return Concat(path,
                ": is in use by another process (it holds HDF5's lock on the file: h5py, "
                "HDFView, another nlcs); close it there and retry");
}
}  // namespace

File File::OpenReadOnly(const std::string& path) {
  std::optional<File> f = TryOpen(path, false);
  if (!f) throw IoError(LockedMessage(path));
  return *f;
}

File File::OpenReadWrite(const std::string& path) {
  std::optional<File> f = TryOpen(path, true);
  if (!f) throw IoError(LockedMessage(path));
  return *f;
}

std::optional<File> File::TryOpen(const std::string& path, bool write) {
  const hid_t handle = OpenHandle(path, write);
  if (handle < 0) return std::nullopt;
  return File(std::make_shared<Id>(handle), path, path);
}

void File::Flush() const {
  CheckStatus(H5Fflush(id_->id, H5F_SCOPE_GLOBAL), file_, "cannot write the file to disk");
}

void File::Close() {
  NLCS_CHECK(id_ && id_->id >= 0, file_, ": closed twice");
  const hid_t handle = id_->id;
  // Flushed first, so that a failure is reported while nothing is closed yet.
  const herr_t flushed = H5Fflush(handle, H5F_SCOPE_GLOBAL);
  if (flushed < 0) {
    const std::string where = file_;
    // The close below would flush again: keep the first error's words.
    try {
      Throw(where, "cannot write the file to disk");
    } catch (...) {
      id_->id = H5I_INVALID_HID;  // never closed twice, whatever HDF5 does now
      H5Fclose(handle);
      H5Eclear2(H5E_DEFAULT);
      throw;
    }
  }
  id_->id = H5I_INVALID_HID;
  CheckStatus(H5Fclose(handle), file_, "cannot close the file");
}

void File::Discard() noexcept {
  if (!id_ || id_->id < 0) return;
  (void)::truncate(disk_path_.c_str(), 0);
  const hid_t handle = id_->id;
  id_->id = H5I_INVALID_HID;
  H5Fclose(handle);
  H5Eclear2(H5E_DEFAULT);
}

void WriteAtomically(const OutputTarget& target, const std::function<void(const File&)>& fill,
                     bool never_replace) {
  AtomicFile output(target);
  {
    File file = File::Create(output.temporary_path(), target.path);
    try {
      fill(file);
      file.Flush();  // a full disk shows here, while Discard can still make room for the close
    } catch (...) {
      file.Discard();
      throw;
    }
    file.Close();
  }
  if (never_replace) {
    output.CommitNew();
  } else {
    output.Commit();
  }
}

template std::vector<std::uint16_t> Dataset::Read(const Dims*) const;
template std::vector<float> Dataset::Read(const Dims*) const;
template std::vector<double> Dataset::Read(const Dims*) const;
template std::vector<std::int64_t> Dataset::Read(const Dims*) const;
template std::vector<std::uint32_t> Dataset::Read(const Dims*) const;
template std::vector<std::uint32_t> Dataset::ReadSlice(std::uint64_t) const;
template void Dataset::WriteSlice(std::uint64_t, const std::uint16_t*);
template void Dataset::WriteSlice(std::uint64_t, const std::uint32_t*);
template Dataset Group::CreateCompressedEntries<std::uint16_t>(const std::string&, const Dims&, int) const;
template Dataset Group::CreateCompressedEntries<std::uint32_t>(const std::string&, const Dims&, int) const;
template Dataset Group::CreateCompressedEntries<float>(const std::string&, const Dims&, int) const;
template std::vector<std::uint16_t> Dataset::ReadSlice(std::uint64_t) const;
template std::vector<std::int64_t> Dataset::ReadSlice(std::uint64_t) const;
template std::vector<float> Dataset::ReadSlice(std::uint64_t) const;
template std::vector<double> Dataset::ReadSlice(std::uint64_t) const;
template void Dataset::Append(const std::uint16_t*);
template void Dataset::Append(const float*);
template void Dataset::Append(const double*);
template void Dataset::WriteSlice(std::uint64_t, const float*);
template void Dataset::WriteSlice(std::uint64_t, const double*);
template void Dataset::WriteSlice(std::uint64_t, const std::int64_t*);
template Dataset Group::CreatePreallocated(const std::string&, const Dims&, float, bool, bool) const;
template Dataset Group::CreatePreallocated(const std::string&, const Dims&, std::uint16_t, bool, bool) const;
template Dataset Group::CreatePreallocated(const std::string&, const Dims&, std::uint32_t, bool, bool) const;
template Dataset Group::CreatePreallocated(const std::string&, const Dims&, double, bool, bool) const;
template Dataset Group::CreatePreallocated(const std::string&, const Dims&, std::int64_t, bool, bool) const;
template Dataset Group::Write(const std::string&, const std::uint16_t*, const Dims&, bool) const;
template Dataset Group::Write(const std::string&, const float*, const Dims&, bool) const;
template Dataset Group::Write(const std::string&, const double*, const Dims&, bool) const;
template Dataset Group::Write(const std::string&, const std::int64_t*, const Dims&, bool) const;
template Dataset Group::CreateFrames<std::uint16_t>(const std::string&, const Dims&) const;
template Dataset Group::CreateFrames<float>(const std::string&, const Dims&) const;
template Dataset Group::CreateFrames<double>(const std::string&, const Dims&) const;

}  // namespace nlcs::h5
