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

// Reads the first HDU holding a 2-D image (an empty primary HDU before an
// image extension is skipped; tile-compressed images work). `path` is a file
// name taken as written (cfitsio's "[ext]" / "[section]" syntax is refused,
// a FIFO or device is never opened). Throws IoError "path: <cfitsio message
// or what is wrong>; <what to do>" for a missing, non-regular or non-FITS
// file, no 2-D image (e.g. a 3-D cube), an empty image, a header declaring
// more pixels than the file holds (truncated) or than a frame can be
// (beyond 65536 a side or 2^28 in all: checked before any allocation), an
// image other than expected_nx x expected_ny (when both are > 0), or NaN /
// BLANK pixels.
FitsImage ReadFitsImage(const std::string& path, int expected_nx = 0, int expected_ny = 0);

// Writes `data` (ny x nx) as the primary image of a new FITS file, built in
// memory and written through WriteFileAtomically (core/files.h: a temporary
// renamed into place, so no partial file is ever left at `path`, and a full
// disk is one IoError). bitpix 16: unsigned 16-bit (BITPIX = 16, BZERO = 32768), values
// must be finite and in [0, 65535] and are rounded to the nearest integer;
// bitpix -32: IEEE float. `keywords` become header cards (integers, reals,
// T/F as such, anything else a string; COMMENT / HISTORY as comment cards);
// structural keys (SIMPLE, BITPIX, NAXISn, EXTEND, BZERO, BSCALE, ...) are
// skipped because the data define them, so ReadFitsImage's keywords can be
// written back. Throws InvalidArgument for a bad bitpix, shape or value,
// IoError if the file cannot be written.
void WriteFitsImage(const OutputTarget& target, const RealArray<double>& data, int bitpix,
                    const std::vector<std::pair<std::string, std::string>>& keywords);

}  // namespace nlcs
