#include "io/fits.h"

#include <fitsio.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <new>
#include <string_view>

#include "core/error.h"

namespace nlcs {
namespace {

// The largest frame ReadFitsImage accepts: 65536 pixels a side (above any
// sensor made), 2^28 pixels in all (2 GiB as doubles).
constexpr LONGLONG kMaxFitsAxis = 65536;
constexpr LONGLONG kMaxFitsPixels = LONGLONG{1} << 28;

// cfitsio's text for a status code, e.g. "could not open the named file".
std::string Message(int status) {
  char text[FLEN_STATUS] = {};
  fits_get_errstatus(status, text);
  fits_clear_errmsg();  // cfitsio keeps a message stack; nlcs reports through exceptions
  return text;
}

// Closes a file on every path out of a function.
struct Closer {
  fitsfile* file = nullptr;
  ~Closer() {
    if (file != nullptr) {
      int status = 0;
      fits_close_file(file, &status);
    }
  }
};

std::string Unquote(const std::string& value) {
  if (value.size() < 2 || value.front() != '\'') return value;
  std::string out;
  for (size_t k = 1; k + 1 < value.size(); ++k) {
    out += value[k];
    if (value[k] == '\'' && value[k + 1] == '\'') ++k;  // '' is a quote inside a string
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

bool Structural(const std::string& key) {
  static const char* const kKeys[] = {"SIMPLE", "BITPIX", "EXTEND", "BZERO", "BSCALE",
                                      "XTENSION", "PCOUNT", "GCOUNT", "END", "BLANK"};
  for (const char* k : kKeys) {
    if (key == k) return true;
  }
  return key.rfind("NAXIS", 0) == 0;
}

}  // namespace

FitsImage ReadFitsImage(const std::string& path, int expected_nx, int expected_ny) {
  std::uintmax_t file_size = 0;
  try {
    file_size = RequireRegularFile(path, "the FITS file");
  } catch (const IoError& e) {
    // cfitsio's "file.fits[1]" / "[1:100,1:100]" syntax is not read: nlcs
    // opens the name as written, always the whole file.
    if (path.find('[') != std::string::npos) {
      throw IoError(Concat(e.what(),
                           " (nlcs reads whole FITS files: an extension or section in "
                           "brackets is not supported; give the file name alone)"));
    }
    throw IoError(Concat(e.what(), "; check that the file exists and is a FITS image"));
  }
  {
    // A FITS file starts with the card SIMPLE = T. Anything else is refused
    // before cfitsio sees it: it would also open gzip / compress / zip files,
    // decompressing them into memory sized by the archive's own claim (a
    // 155-byte file asked for 3.4 GB; docs/fuzzing.md).
    char start[10] = {};
    std::ifstream in(path, std::ios::binary);
    in.read(start, 9);
    if (std::string_view(start, 9) != "SIMPLE  =") {
      throw IoError(Concat(path, ": not a FITS file (it does not start with SIMPLE =)",
                           start[0] == '\x1f' ? "; decompress it first" : "",
                           "; check that the file exists and is a FITS image"));
    }
  }
  int status = 0;
  Closer f;
  // The disk-file entry point takes the name literally (no cfitsio filename syntax).
  if (fits_open_diskfile(&f.file, path.c_str(), READONLY, &status)) {
    f.file = nullptr;
    throw IoError(Concat(path, ": ", Message(status),
                         "; check that the file exists and is a FITS image"));
  }
  int num_hdus = 0;
  fits_get_num_hdus(f.file, &num_hdus, &status);
  std::string seen;  // what the HDUs held, for the message if none is a 2-D image
  LONGLONG naxes[2] = {0, 0};
  bool found = false;
  for (int h = 1; h <= num_hdus && status == 0 && !found; ++h) {
    int type = 0, naxis = 0;
    if (fits_movabs_hdu(f.file, h, &type, &status)) break;
    if (type != IMAGE_HDU) continue;
    fits_get_img_dim(f.file, &naxis, &status);
    if (naxis == 0) continue;  // an empty primary HDU before the extensions
    if (naxis != 2) {
      seen = Concat(seen, seen.empty() ? "" : ", ", "HDU ", h, " is a ", naxis, "-D image");
      continue;
    }
    fits_get_img_sizell(f.file, 2, naxes, &status);
    found = true;
  }
  if (status != 0) {
    throw IoError(Concat(path, ": ", Message(status), "; check that the file is a complete FITS file"));
  }
  if (!found) {
    throw IoError(Concat(path, ": no HDU holds a 2-D image", seen.empty() ? "" : " (", seen,
                         seen.empty() ? "" : ")", "; save one detector frame as a 2-D image"));
  }
  if (naxes[0] < 1 || naxes[1] < 1) {
    throw IoError(Concat(path, ": the image is empty (", naxes[0], " x ", naxes[1],
                         " pixels); give a frame with pixels"));
  }
  // Checked before anything is allocated: a damaged header may claim any size.
  if (naxes[0] > kMaxFitsAxis || naxes[1] > kMaxFitsAxis || naxes[0] * naxes[1] > kMaxFitsPixels) {
    throw IoError(Concat(path, ": the header declares a ", naxes[0], " x ", naxes[1],
                         " image, beyond "
                         "what nlcs reads as one detector frame (at most ",
                         kMaxFitsAxis,
                         " pixels a "
                         "side and ",
                         kMaxFitsPixels, " in all); the file is damaged or not a frame"));
  }
  if (expected_nx > 0 && expected_ny > 0 && (naxes[0] != expected_nx || naxes[1] != expected_ny)) {
    throw IoError(Concat(path, ": the image is ", naxes[0], " x ", naxes[1],
                         " pixels, the detector ", expected_nx, " x ", expected_ny,
                         "; give frames of the whole detector (or fix "
                         "the scene's detector.size)"));
  }
  int bitpix = 0;
  fits_get_img_type(f.file, &bitpix, &status);
  LONGLONG head_start = 0, data_start = 0, data_end = 0;
  fits_get_hduaddrll(f.file, &head_start, &data_start, &data_end, &status);
  const bool compressed = fits_is_compressed_image(f.file, &status) != 0;
  if (status != 0) {
    throw IoError(
        Concat(path, ": ", Message(status), "; check that the file is a complete FITS file"));
  }
  // An uncompressed image's pixels lie in the file: a header claiming more is damaged or cut short.
  const std::uintmax_t data_bytes = static_cast<std::uintmax_t>(std::abs(bitpix) / 8) *
                                    static_cast<std::uintmax_t>(naxes[0]) *
                                    static_cast<std::uintmax_t>(naxes[1]);
  if (!compressed && static_cast<std::uintmax_t>(data_start) + data_bytes > file_size) {
    throw IoError(Concat(path, ": truncated or damaged (", file_size, " bytes, the header's ",
                         naxes[0], " x ", naxes[1], " image of BITPIX ", bitpix, " needs ",
                         data_start + data_bytes, "); copy the file again"));
  }
  FitsImage image;
  image.data.resize(static_cast<Eigen::Index>(naxes[1]), static_cast<Eigen::Index>(naxes[0]));
  double null_value = std::numeric_limits<double>::quiet_NaN();  // BLANK pixels become NaN
  int any_null = 0;
  if (fits_read_img(f.file, TDOUBLE, 1, static_cast<LONGLONG>(image.data.size()), &null_value,
                    image.data.data(), &any_null, &status)) {
    throw IoError(Concat(path, ": ", Message(status), "; check that the file is a complete FITS file"));
  }
  Eigen::Index bad = 0, first = -1;
  for (Eigen::Index k = 0; k < image.data.size(); ++k) {
    if (!std::isfinite(image.data.data()[k])) {
      if (first < 0) first = k;
      ++bad;
    }
  }
  if (bad > 0) {
    throw IoError(Concat(path, ": ", bad, " pixel(s) are NaN, infinite or BLANK (first at x = ",
                         first % naxes[0] + 1, ", y = ", first / naxes[0] + 1,
                         ", FITS 1-based); replace them before retrieving"));
  }
  int num_keys = 0;
  fits_get_hdrspace(f.file, &num_keys, nullptr, &status);
  for (int k = 1; k <= num_keys && status == 0; ++k) {
    char key[FLEN_KEYWORD] = {}, value[FLEN_VALUE] = {}, comment[FLEN_COMMENT] = {};
    if (fits_read_keyn(f.file, k, key, value, comment, &status)) break;
    const std::string name = key;
    if (name.empty()) continue;
    if (name == "COMMENT" || name == "HISTORY") {
      image.keywords.emplace_back(name, comment);
    } else {
      image.keywords.emplace_back(name, Unquote(value));
    }
  }
  if (status != 0) {
    throw IoError(Concat(path, ": ", Message(status), "; the header is damaged"));
  }
  return image;
}

void WriteFitsImage(const OutputTarget& target, const RealArray<double>& data, int bitpix,
                    const std::vector<std::pair<std::string, std::string>>& keywords) {
  const std::string& path = target.path;
  if (bitpix != 16 && bitpix != -32) {
    throw InvalidArgument(Concat(path, ": FITS bitpix = ", bitpix, ": must be 16 (unsigned) or -32"));
  }
  if (data.size() == 0) throw InvalidArgument(Concat(path, ": cannot write an empty FITS image"));
  if (!data.allFinite()) throw InvalidArgument(Concat(path, ": FITS image values must be finite"));
  if (bitpix == 16 && (data.minCoeff() < -0.5 || data.maxCoeff() >= 65535.5)) {
    throw InvalidArgument(Concat(path, ": values ", data.minCoeff(), " .. ", data.maxCoeff(),
                                 " do not fit unsigned 16-bit FITS (0 .. 65535); use bitpix -32"));
  }
  // Built in memory and written through WriteFileAtomically, so a failed
  // write (a full disk) is one line and never a partial file, and cfitsio
  // never replaces the locked temporary file.
  struct Buffer {
    void* data = nullptr;
    size_t size = 0;
    ~Buffer() { std::free(data); }
  } memory;
  memory.size = 2880 * 4;
  memory.data = std::malloc(memory.size);
  if (memory.data == nullptr) throw std::bad_alloc();
  int status = 0;
  LONGLONG head_start = 0, data_start = 0, data_end = 0;
  {
    Closer f;
    void* (*grow)(void*, size_t) = [](void* p, size_t n) { return std::realloc(p, n); };
    if (fits_create_memfile(&f.file, &memory.data, &memory.size, 2880 * 64, grow, &status)) {
      f.file = nullptr;
      throw IoError(Concat(path, ": ", Message(status), " (building the FITS file in memory)"));
    }
    long naxes[2] = {static_cast<long>(data.cols()), static_cast<long>(data.rows())};
    fits_create_img(f.file, bitpix == 16 ? USHORT_IMG : FLOAT_IMG, 2, naxes, &status);
    for (const auto& [key, value] : keywords) {
      if (status != 0) break;
      if (key.empty() || Structural(key)) continue;
      if (key == "COMMENT") {
        fits_write_comment(f.file, value.c_str(), &status);
        continue;
      }
      if (key == "HISTORY") {
        fits_write_history(f.file, value.c_str(), &status);
        continue;
      }
      char* end = nullptr;
      const long long integer = std::strtoll(value.c_str(), &end, 10);
      if (!value.empty() && *end == '\0') {
        LONGLONG v = integer;
        fits_update_key(f.file, TLONGLONG, key.c_str(), &v, nullptr, &status);
        continue;
      }
      const double real = std::strtod(value.c_str(), &end);
      if (!value.empty() && *end == '\0' && std::isfinite(real)) {
        double v = real;
        fits_update_key(f.file, TDOUBLE, key.c_str(), &v, nullptr, &status);
        continue;
      }
      if (value == "T" || value == "F") {
        int v = value == "T";
        fits_update_key(f.file, TLOGICAL, key.c_str(), &v, nullptr, &status);
        continue;
      }
      fits_update_key(f.file, TSTRING, key.c_str(), const_cast<char*>(value.c_str()), nullptr,
                      &status);
    }
    if (status == 0) {
      // cfitsio rounds to the nearest integer for BITPIX 16 (after removing BZERO).
      fits_write_img(f.file, TDOUBLE, 1, static_cast<LONGLONG>(data.size()),
                     const_cast<double*>(data.data()), &status);
    }
    // The file ends where the (2880-byte padded) data unit ends.
    if (status == 0) fits_get_hduaddrll(f.file, &head_start, &data_start, &data_end, &status);
    if (status == 0) {
      fits_close_file(f.file, &status);
      f.file = nullptr;
    }
  }
  if (status != 0) {
    throw IoError(Concat(path, ": ", Message(status), "; check the keywords"));
  }
  NLCS_CHECK(data_end > 0 && static_cast<size_t>(data_end) <= memory.size && data_end % 2880 == 0,
             "FITS memory file of ", memory.size, " bytes ends at ", data_end);
  WriteFileAtomically(target, std::string_view(static_cast<const char*>(memory.data),
                                               static_cast<size_t>(data_end)));
}

}  // namespace nlcs
