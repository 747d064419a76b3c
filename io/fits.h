// FITS images (lab camera frames, dark frames) through cfitsio; io/fits.cc is
// the only file that includes <fitsio.h>.
//
// Orientation: data(i, j) is FITS pixel (x = j + 1, y = i + 1), i.e. row i of
// the row-major array is FITS image row i + 1 (NAXIS1 = nx runs fastest), so
// row 0 is the bottom row of a FITS viewer and the detector row y of a scene's
// ROI (`roi = [x, y, size]`, lower-left pixel).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/files.h"
#include "optics/grid.h"

namespace nlcs {

struct FitsImage {
  RealArray<double> data;  // ny x nx, BSCALE/BZERO applied
  // Header cards of the image's HDU in file order, key -> value string:
  // strings without their quotes, numbers and T/F as written, COMMENT and
  // HISTORY with their text.
  std::vector<std::pair<std::string, std::string>> keywords;
};

// Reads one 2-D image: the first HDU holding an image (an empty primary HDU
// before an image extension is skipped; tile-compressed images work), or
// the one chosen with a subset of cfitsio's filename syntax, parsed here
// (the file itself is opened by name, so no pipe, URL, filter or
// decompression is ever reached, and a FIFO or device is never opened):
//   file.fits[N]             HDU N (cfitsio's numbering: 0 = primary)
//   file.fits[EXTNAME(,VER)] the image extension of that EXTNAME (EXTVER)
//   ...[x1:x2,y1:y2]         a section, 1-based inclusive pixels, * = whole axis
//   ...[*,*,K] / [x1:x2,y1:y2,K]  plane K (from 1) of a cube (NAXIS = 3)
// A cube must be given its plane (a cube of one plane needs none); a name
// that exists as a file is taken as written. Throws IoError "path: <cfitsio
// message or what is wrong>; <what to do>" for a missing, non-regular or
// non-FITS file, a malformed or out-of-range HDU or section, no image of 2
// or 3 axes, an empty image, a header declaring
// more pixels than the file holds (truncated) or than a frame can be
// (beyond 65536 a side or 2^28 in all: checked before any allocation), an
// image (after the section) other than expected_nx x expected_ny (when both
// are > 0), or NaN / BLANK pixels.
FitsImage ReadFitsImage(const std::string& path, int expected_nx = 0, int expected_ny = 0);

// Writes `data` (ny x nx) as the primary image of a new FITS file, built in
// memory and written through WriteFileAtomically (core/files.h: a temporary
// renamed into place, so no partial file is ever left at `path`, and a full
// disk is one IoError). bitpix 16: unsigned 16-bit (BITPIX = 16, BZERO = 32768), values
// must be finite and in [0, 65535] and are rounded to the nearest integer;
// bitpix -32: IEEE float; bitpix -64: IEEE double (exact). `keywords` become header cards (integers, reals,
// T/F as such, anything else a string; COMMENT / HISTORY as comment cards);
// structural keys (SIMPLE, BITPIX, NAXISn, EXTEND, BZERO, BSCALE, ...) are
// skipped because the data define them, so ReadFitsImage's keywords can be
// written back; a string longer than a card holds uses the CONTINUE
// long-string convention. Throws InvalidArgument for a bad bitpix, shape or value,
// IoError if the file cannot be written.
void WriteFitsImage(const OutputTarget& target, const RealArray<double>& data, int bitpix,
                    const std::vector<std::pair<std::string, std::string>>& keywords);

// The same for a cube: `planes` (each ny x nx, one shape) as NAXIS3 =
// planes.size() (a 2-D image when there is one plane); plane k is FITS
// plane k + 1, read back with "file.fits[*,*,k+1]".
void WriteFitsCube(const OutputTarget& target, const std::vector<RealArray<double>>& planes, int bitpix,
                   const std::vector<std::pair<std::string, std::string>>& keywords);

}  // namespace nlcs
