#include "io/fits.h"

#include <fitsio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <new>
#include <optional>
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

namespace {

// One axis of an image section: 1-based inclusive pixels, or the whole axis.
struct AxisRange {
  bool whole = true;
  LONGLONG first = 0, last = 0;
};

// "file.fits[2][1:100,*]" split into the file, the HDU and the section.
struct FitsName {
  std::string file;
  std::optional<int> hdu;         // cfitsio's number: 0 = primary, 1 = first extension
  std::string extname;            // or its EXTNAME (EXTVER extver, 0 = any)
  int extver = 0;
  std::optional<std::vector<AxisRange>> section;
};

constexpr const char* kSyntaxHelp =
    "give file.fits, file.fits[N] (HDU N, 0 = primary) or file.fits[EXTNAME], optionally followed by a section "
    "[x1:x2,y1:y2] in 1-based inclusive pixels (* for a whole axis, a plane number as third axis of a cube: "
    "file.fits[*,*,2])";

bool AllDigits(std::string_view t) {
  return !t.empty() && std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; });
}

LONGLONG Pixel(std::string_view t, const std::string& path, std::string_view group) {
  if (!AllDigits(t) || t.size() > 9 || std::stoll(std::string(t)) < 1) {
    throw IoError(Concat(path, ": bad image section [", group, "]: '", t,
                         "' is not a pixel number >= 1; ", kSyntaxHelp));
  }
  return std::stoll(std::string(t));
}

// The path as written if such a file exists; else the file and its
// bracketed HDU / section, refused with one line when malformed.
FitsName ParseFitsName(const std::string& path) {
  FitsName name;
  name.file = path;
  std::error_code ec;
  const size_t slash = path.rfind('/');
  size_t open = path.find('[', slash == std::string::npos ? 0 : slash + 1);
  if (open == std::string::npos || std::filesystem::exists(path, ec)) return name;
  // The file is the first prefix that exists ("a[1].fits[2]" is HDU 2 of
  // "a[1].fits"); with none, the name before the first bracket.
  for (size_t k = open; k != std::string::npos; k = path.find('[', k + 1)) {
    if (std::filesystem::exists(path.substr(0, k), ec)) {
      open = k;
      break;
    }
  }
  name.file = path.substr(0, open);
  std::vector<std::string> groups;
  for (size_t k = open; k < path.size();) {
    const size_t close = path.find(']', k);
    if (path[k] != '[' || close == std::string::npos) {
      throw IoError(Concat(path, ": cannot read '", path.substr(k), "' after the file name; ", kSyntaxHelp));
    }
    groups.push_back(path.substr(k + 1, close - k - 1));
    k = close + 1;
  }
  for (size_t g = 0; g < groups.size(); ++g) {
    const std::string& t = groups[g];
    const bool is_section = t.find_first_of(":*") != std::string::npos ||
                            (t.find(',') != std::string::npos && AllDigits(t.substr(0, t.find(','))));
    if (!is_section) {
      if (g > 0 || groups.size() > 2) {
        throw IoError(Concat(path, ": '[", t, "]' is not an image section; ", kSyntaxHelp));
      }
      if (AllDigits(t)) {
        if (t.size() > 4) throw IoError(Concat(path, ": HDU [", t, "] does not exist; ", kSyntaxHelp));
        name.hdu = std::stoi(t);
        continue;
      }
      const size_t comma = t.find(',');
      name.extname = t.substr(0, comma);
      if (comma != std::string::npos) {
        const std::string ver = t.substr(comma + 1);
        if (!AllDigits(ver) || ver.size() > 6) {
          throw IoError(Concat(path, ": [", t, "]: EXTVER '", ver, "' is not a number; ", kSyntaxHelp));
        }
        name.extver = std::stoi(ver);
      }
      if (name.extname.empty() || !std::isalpha(static_cast<unsigned char>(name.extname[0]))) {
        throw IoError(Concat(path, ": '[", t, "]' is neither an HDU number, an EXTNAME nor a section; ", kSyntaxHelp));
      }
      continue;
    }
    if (g + 1 != groups.size()) {
      throw IoError(Concat(path, ": the section [", t, "] must come last; ", kSyntaxHelp));
    }
    std::vector<AxisRange> axes;
    size_t from = 0;
    while (true) {
      const size_t comma = t.find(',', from);
      const std::string_view a = std::string_view(t).substr(from, comma == std::string::npos ? std::string::npos
                                                                                                : comma - from);
      AxisRange r;
      if (a != "*") {
        r.whole = false;
        const size_t colon = a.find(':');
        if (a.find(':', colon == std::string_view::npos ? a.size() : colon + 1) != std::string_view::npos) {
          throw IoError(Concat(path, ": bad image section [", t, "]: '", a,
                               "': steps are not supported; ", kSyntaxHelp));
        }
        r.first = Pixel(a.substr(0, colon), path, t);
        r.last = colon == std::string_view::npos ? r.first : Pixel(a.substr(colon + 1), path, t);
        if (r.last < r.first) {
          throw IoError(Concat(path, ": bad image section [", t, "]: '", a,
                               "' runs backwards (flipping is not supported); give first:last with first <= last"));
        }
      }
      axes.push_back(r);
      if (comma == std::string::npos) break;
      from = comma + 1;
    }
    name.section = std::move(axes);
  }
  return name;
}

}  // namespace

FitsImage ReadFitsImage(const std::string& written, int expected_nx, int expected_ny) {
  const FitsName name = ParseFitsName(written);
  const std::string& path = name.file;
  std::uintmax_t file_size = 0;
  try {
    file_size = RequireRegularFile(path, "the FITS file");
  } catch (const IoError& e) {
    throw IoError(Concat(e.what(), "; check that the file exists and is a FITS image",
                         path != written ? Concat(" (read as ", path, " with ", written.substr(path.size()), ")")
                                         : std::string()));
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
  // The disk-file entry point takes the name literally: the HDU and section
  // are chosen here, not by cfitsio's filename syntax (which also reaches
  // pipes, URLs and filters).
  if (fits_open_diskfile(&f.file, path.c_str(), READONLY, &status)) {
    f.file = nullptr;
    throw IoError(Concat(path, ": ", Message(status),
                         "; check that the file exists and is a FITS image"));
  }
  int num_hdus = 0;
  fits_get_num_hdus(f.file, &num_hdus, &status);
  std::string seen;  // what the HDUs held, for the message if none is an image
  LONGLONG naxes[3] = {0, 0, 1};
  int naxis = 0, hdu = 0;
  const auto dims = [&](int h) {
    int type = 0;
    if (fits_movabs_hdu(f.file, h, &type, &status)) return false;
    if (type != IMAGE_HDU) {
      seen = Concat(seen, seen.empty() ? "" : ", ", "HDU ", h - 1, " is a table");
      return false;
    }
    fits_get_img_dim(f.file, &naxis, &status);
    if (status != 0 || naxis == 0) return false;  // an empty primary HDU before the extensions
    if (naxis == 1 || naxis > 3) {
      seen = Concat(seen, seen.empty() ? "" : ", ", "HDU ", h - 1, " is a ", naxis, "-D image");
      return false;
    }
    fits_get_img_sizell(f.file, naxis, naxes, &status);
    return status == 0;
  };
  if (name.hdu || !name.extname.empty()) {
    if (name.hdu) {
      if (*name.hdu >= num_hdus) {
        throw IoError(Concat(written, ": HDU ", *name.hdu, " does not exist (the file has HDUs 0..", num_hdus - 1,
                             "); give an HDU that holds the image"));
      }
      hdu = *name.hdu + 1;
    } else {
      if (fits_movnam_hdu(f.file, IMAGE_HDU, const_cast<char*>(name.extname.c_str()), name.extver, &status)) {
        throw IoError(Concat(written, ": no image extension named ", name.extname,
                             name.extver ? Concat(" version ", name.extver) : std::string(), " (", Message(status),
                             "); give an EXTNAME the file holds, or the HDU number"));
      }
      fits_get_hdu_num(f.file, &hdu);
    }
    if (!dims(hdu) && status == 0) {
      throw IoError(Concat(written, ": HDU ", hdu - 1, " holds no image",
                           seen.empty() ? "" : Concat(" (", seen, ")"), "; give an HDU that holds the image"));
    }
  } else {
    for (int h = 1; h <= num_hdus && status == 0 && hdu == 0; ++h) {
      if (dims(h)) hdu = h;
    }
  }
  if (status != 0) {
    throw IoError(Concat(path, ": ", Message(status), "; check that the file is a complete FITS file"));
  }
  if (hdu == 0) {
    throw IoError(Concat(path, ": no HDU holds a 2-D image or a cube", seen.empty() ? "" : " (", seen,
                         seen.empty() ? "" : ")", "; save one detector frame as a 2-D image"));
  }
  if (naxes[0] < 1 || naxes[1] < 1 || naxes[2] < 1) {
    throw IoError(Concat(path, ": the image is empty (", naxes[0], " x ", naxes[1],
                         naxis == 3 ? Concat(" x ", naxes[2]) : std::string(), " pixels); give a frame with pixels"));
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
  // The pixels to read: the section, or the whole image (a cube's one plane).
  LONGLONG first[3] = {1, 1, 1}, last[3] = {naxes[0], naxes[1], naxes[2]};
  if (name.section) {
    const std::vector<AxisRange>& s = *name.section;
    if (static_cast<int>(s.size()) != naxis) {
      throw IoError(Concat(written, ": the section gives ", s.size(), " axes but HDU ", hdu - 1, " has ", naxis,
                           " (", naxes[0], " x ", naxes[1], naxis == 3 ? Concat(" x ", naxes[2]) : std::string(),
                           naxis == 3 ? "); give [x1:x2,y1:y2,plane] or [*,*,plane]" : "); give [x1:x2,y1:y2]"));
    }
    for (int a = 0; a < naxis; ++a) {
      if (s[a].whole) continue;
      if (s[a].last > naxes[a]) {
        throw IoError(Concat(written, ": the section's ", "xyz"[a], " range ", s[a].first, ":", s[a].last,
                             " is outside the image's 1..", naxes[a], "; give pixels inside it"));
      }
      first[a] = s[a].first;
      last[a] = s[a].last;
    }
    if (naxis == 3 && first[2] != last[2]) {
      throw IoError(Concat(written, ": the section takes planes ", first[2], "..", last[2], " of the cube; give one plane, "
                           "e.g. [*,*,", first[2], "]"));
    }
  } else if (naxis == 3 && naxes[2] > 1) {
    throw IoError(Concat(written, ": HDU ", hdu - 1, " is a cube of ", naxes[2], " planes of ", naxes[0], " x ",
                         naxes[1], "; pick one plane: ", written, "[*,*,N] (N from 1)"));
  }
  const LONGLONG nx = last[0] - first[0] + 1, ny = last[1] - first[1] + 1;
  if (expected_nx > 0 && expected_ny > 0 && (nx != expected_nx || ny != expected_ny)) {
    throw IoError(Concat(written, ": the image is ", nx, " x ", ny,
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
                                    static_cast<std::uintmax_t>(naxes[1]) * static_cast<std::uintmax_t>(naxes[2]);
  if (!compressed && static_cast<std::uintmax_t>(data_start) + data_bytes > file_size) {
    throw IoError(Concat(path, ": truncated or damaged (", file_size, " bytes, the header's ",
                         naxes[0], " x ", naxes[1], naxis == 3 ? Concat(" x ", naxes[2]) : std::string(),
                         " image of BITPIX ", bitpix, " needs ",
                         data_start + data_bytes, "); copy the file again"));
  }
  FitsImage image;
  image.data.resize(static_cast<Eigen::Index>(ny), static_cast<Eigen::Index>(nx));
  double null_value = std::numeric_limits<double>::quiet_NaN();  // BLANK pixels become NaN
  int any_null = 0;
  long increment[3] = {1, 1, 1};
  long fpixel[3], lpixel[3];
  for (int a = 0; a < 3; ++a) {
    fpixel[a] = static_cast<long>(first[a]);
    lpixel[a] = static_cast<long>(last[a]);
  }
  if (fits_read_subset(f.file, TDOUBLE, fpixel, lpixel, increment, &null_value, image.data.data(), &any_null,
                       &status)) {
    throw IoError(Concat(path, ": ", Message(status), "; check that the file is a complete FITS file"));
  }
  Eigen::Index bad = 0, first_bad = -1;
  for (Eigen::Index k = 0; k < image.data.size(); ++k) {
    if (!std::isfinite(image.data.data()[k])) {
      if (first_bad < 0) first_bad = k;
      ++bad;
    }
  }
  if (bad > 0) {
    throw IoError(Concat(written, ": ", bad, " pixel(s) are NaN, infinite or BLANK (first at x = ",
                         first_bad % nx + first[0], ", y = ", first_bad / nx + first[1],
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
  WriteFitsCube(target, {data}, bitpix, keywords);
}

void WriteFitsCube(const OutputTarget& target, const std::vector<RealArray<double>>& planes, int bitpix,
                   const std::vector<std::pair<std::string, std::string>>& keywords) {
  const std::string& path = target.path;
  if (bitpix != 16 && bitpix != -32 && bitpix != -64) {
    throw InvalidArgument(Concat(path, ": FITS bitpix = ", bitpix, ": must be 16 (unsigned), -32 or -64"));
  }
  if (planes.empty() || planes[0].size() == 0) throw InvalidArgument(Concat(path, ": cannot write an empty FITS image"));
  for (const RealArray<double>& data : planes) {
    if (data.rows() != planes[0].rows() || data.cols() != planes[0].cols()) {
      throw InvalidArgument(Concat(path, ": the planes of a FITS cube must share one shape (",
                                   planes[0].cols(), " x ", planes[0].rows(), ", not ", data.cols(), " x ",
                                   data.rows(), ")"));
    }
    if (!data.allFinite()) throw InvalidArgument(Concat(path, ": FITS image values must be finite"));
    if (bitpix == 16 && (data.minCoeff() < -0.5 || data.maxCoeff() >= 65535.5)) {
      throw InvalidArgument(Concat(path, ": values ", data.minCoeff(), " .. ", data.maxCoeff(),
                                   " do not fit unsigned 16-bit FITS (0 .. 65535); use bitpix -32"));
    }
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
    const bool cube = planes.size() > 1;
    long naxes[3] = {static_cast<long>(planes[0].cols()), static_cast<long>(planes[0].rows()),
                     static_cast<long>(planes.size())};
    fits_create_img(f.file, bitpix == 16 ? USHORT_IMG : bitpix == -32 ? FLOAT_IMG : DOUBLE_IMG, cube ? 3 : 2,
                    naxes, &status);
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
        // The fewest significant digits (15 to 17) that read back as the same double.
        int digits = 15;
        for (; digits < 17; ++digits) {
          char text[40];
          std::snprintf(text, sizeof text, "%.*G", digits, real);
          if (std::strtod(text, nullptr) == real) break;
        }
        fits_update_key_dbl(f.file, key.c_str(), real, -digits, nullptr, &status);
        continue;
      }
      if (value == "T" || value == "F") {
        int v = value == "T";
        fits_update_key(f.file, TLOGICAL, key.c_str(), &v, nullptr, &status);
        continue;
      }
      if (value.size() > 68) {
        // The CONTINUE long-string convention (astropy and ds9 read it).
        fits_write_key_longwarn(f.file, &status);
        fits_update_key_longstr(f.file, key.c_str(), value.c_str(), nullptr, &status);
        continue;
      }
      fits_update_key(f.file, TSTRING, key.c_str(), const_cast<char*>(value.c_str()), nullptr,
                      &status);
    }
    for (size_t p = 0; p < planes.size() && status == 0; ++p) {
      // cfitsio rounds to the nearest integer for BITPIX 16 (after removing BZERO).
      const RealArray<double>& data = planes[p];
      fits_write_img(f.file, TDOUBLE, 1 + static_cast<LONGLONG>(p * data.size()), static_cast<LONGLONG>(data.size()),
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
