// What every nlcs fuzz target shares: the verdict on an input (which
// outcomes are normal), a scratch folder of the process's own, and a reader
// that turns the fuzz bytes into decisions.
//
// Verdict. A reader handed bad input must throw an nlcs::InputError
// (SceneError, IoError, InvalidArgument, ...): that is a normal outcome. A
// finding is anything else: a crash or a sanitizer report (libFuzzer sees
// those itself), an InternalError (a broken invariant reached from input:
// the reader let something through that it should have refused), or any
// other exception (std::bad_alloc, std::out_of_range, filesystem_error, ...).
// Guard() aborts on a finding with a one-line reason, which libFuzzer
// records as a crash and saves the input.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <string_view>
#include <typeinfo>

#include "core/error.h"

namespace nlcs::fuzz {

[[noreturn]] void Finding(const std::string& what);

// Runs `body`; returns true if it finished, false if it threw an InputError.
template <typename F>
bool Guard(F&& body) {
  try {
    body();
    return true;
  } catch (const InternalError& e) {
    Finding(std::string("InternalError (an invariant broken by input): ") + e.what());
  } catch (const InputError&) {
    return false;
  } catch (const Error& e) {
    Finding(std::string("nlcs::Error outside the InputError tier: ") + e.what());
  } catch (const std::exception& e) {
    Finding(std::string("non-nlcs exception ") + typeid(e).name() + ": " + e.what());
  } catch (...) {
    Finding("an exception of unknown type");
  }
}

// A folder of this process's own ("nlcs-fuzz-<name>-<pid>" in
// $NLCS_FUZZ_SCRATCH, else in /dev/shm when it is writable, else in the
// system temporary folder), removed at exit. The
// targets write their inputs there and nowhere else.
const std::string& ScratchDir(std::string_view name);
// Removes everything inside `dir` (the folder stays).
void ClearDir(const std::string& dir);
// Writes `bytes` to `path`, creating its parent folders; false if it cannot.
bool WriteBytes(const std::string& path, std::string_view bytes);

// A reader must never hand on a NaN or an infinity (it refuses the file
// instead): a finding otherwise, naming `what`.
// `values`: anything with data() and size() (std::vector, Eigen arrays).
template <typename Array>
void RequireFinite(const Array& values, const std::string& what) {
  for (std::ptrdiff_t k = 0; k < static_cast<std::ptrdiff_t>(values.size()); ++k) {
    if (!std::isfinite(static_cast<double>(values.data()[k])))
      Finding(what + " holds a non-finite value");
  }
}

// Reads the fuzz input front to back; past its end every read returns 0 or
// empty, so any input is a complete sequence of decisions and the empty
// input means "all defaults". Seeds can therefore be written by hand.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  bool empty() const { return pos_ >= size_; }
  std::size_t remaining() const { return empty() ? 0 : size_ - pos_; }
  std::uint8_t U8() { return empty() ? 0 : data_[pos_++]; }
  std::uint16_t U16() { return static_cast<std::uint16_t>(U8() | (U8() << 8)); }
  std::uint32_t U32() { return U16() | (static_cast<std::uint32_t>(U16()) << 16); }
  std::uint64_t U64() { return U32() | (static_cast<std::uint64_t>(U32()) << 32); }
  // The next `n` bytes (fewer at the end) as text.
  std::string Text(std::size_t n);

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace nlcs::fuzz
