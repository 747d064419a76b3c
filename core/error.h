// Error types shared by every nlcs layer.
//
// Two tiers (STYLE.md habit 10):
//  * A broken invariant is a bug in nlcs: NLCS_CHECK reports file:line and
//    the failed condition and throws InternalError. No code catches it to
//    mean anything else; only the CLI's main() prints it (exit 1).
//  * Bad input from a user (a command line, a scene, a file, a value handed
//    to the library, a hardware reply) throws a subclass of InputError whose
//    message says what is wrong, where, and what to do. The CLI prints it as
//    one line and exits 2 for a bad command line (UsageError), 1 otherwise.
#pragma once

#include <stdexcept>
#include <string>

#include "core/format.h"

namespace nlcs {

// Base of every error nlcs throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An nlcs invariant failed: a bug, never a user's fault.
class InternalError : public Error {
 public:
  using Error::Error;
};

// The user's input is wrong; the message says what, where and what to do.
class InputError : public Error {
 public:
  using Error::Error;
};

// The command line itself is wrong (an unknown option, a missing argument, a
// value a flag does not take). The only error the CLI maps to exit code 2.
class UsageError : public InputError {
 public:
  using InputError::InputError;
};

// A value breaks the contract of the function it reached (an option out of
// range, images of the wrong size, a plane at focus handed to a Fresnel
// propagator), named in the message: it came from the user's input.
class InvalidArgument : public InputError {
 public:
  using InputError::InputError;
};

// A scene file (or a --set override) is malformed; the message names file:line:column.
class SceneError : public InputError {
 public:
  using InputError::InputError;
};

// A file could not be read or written, or lacks what nlcs needs; names the
// path (and the HDF5 path inside it).
class IoError : public InputError {
 public:
  using InputError::InputError;
};

// A camera or deformable mirror gave a bad reply or none.
class HardwareError : public InputError {
 public:
  using InputError::InputError;
};

namespace internal {
[[noreturn]] void ThrowCheckFailure(const char* file, int line, const char* condition,
                                    const std::string& detail);
}  // namespace internal

}  // namespace nlcs

// Invariant check (a bug if it fails). Extra arguments are streamed into the message.
#define NLCS_CHECK(condition, ...)                                                       \
  do {                                                                                   \
    if (!(condition)) {                                                                  \
      ::nlcs::internal::ThrowCheckFailure(__FILE__, __LINE__, #condition,                \
                                          ::nlcs::Concat("" __VA_OPT__(, ) __VA_ARGS__)); \
    }                                                                                    \
  } while (false)
