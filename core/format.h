// Formatting shared by every layer: messages are built with Concat and
// printed as one line (OneLine).
#pragma once

#include <sstream>
#include <string>
#include <string_view>

namespace nlcs {

// Formats its arguments with operator<< into one string (10 significant digits).
template <typename... Args>
std::string Concat(const Args&... args) {
  std::ostringstream out;
  out.precision(10);
  (out << ... << args);
  return out.str();
}

// `text` on one line: each run of line breaks, tabs and other control
// characters becomes one space, and leading and trailing space is dropped.
// Every error nlcs prints is one line, whatever a library's message held
// (HDF5's carry a ctime string with its newline).
std::string OneLine(std::string_view text);

// `value` to `digits` significant digits, as printf's %g gives it ("0.0121",
// "1.23e+04"): for figures people read, where Concat's 10 digits are noise.
std::string SignificantDigits(double value, int digits);

}  // namespace nlcs
