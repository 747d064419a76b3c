#include "core/error.h"

namespace nlcs::internal {

void ThrowCheckFailure(const char* file, int line, const char* condition,
                       const std::string& detail) {
  std::string message = Concat("internal error at ", file, ":", line, ": check '", condition,
                               "' failed");
  if (!detail.empty()) message += ": " + detail;
  message += " (this is a bug in nlcs; please report it with the command that caused it)";
  throw InternalError(OneLine(message));
}

}  // namespace nlcs::internal
