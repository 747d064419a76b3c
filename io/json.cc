#include "io/json.h"

#include <cmath>
#include <vector>

#include "core/error.h"

namespace nlcs {
namespace {

std::string PointerToken(std::string key) {
  // RFC 6901: "~" as "~0", "/" as "~1".
  std::string out;
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

void ReplaceNonFinite(nlohmann::json& value, const std::string& pointer,
                      std::vector<std::string>* lost) {
  if (value.is_number_float()) {
    const double v = value.get<double>();
    if (std::isfinite(v)) return;
    lost->push_back(Concat(pointer.empty() ? "/" : pointer, ": ",
                           std::isnan(v) ? "NaN" : (v > 0 ? "Infinity" : "-Infinity"),
                           " written as null"));
    value = nullptr;
  } else if (value.is_object()) {
    for (auto it = value.begin(); it != value.end(); ++it) {
      ReplaceNonFinite(it.value(), pointer + "/" + PointerToken(it.key()), lost);
    }
  } else if (value.is_array()) {
    for (size_t i = 0; i < value.size(); ++i) {
      ReplaceNonFinite(value[i], Concat(pointer, "/", i), lost);
    }
  }
}

}  // namespace

std::string DumpJson(nlohmann::json document) {
  if (!document.is_object()) throw InvalidArgument("DumpJson: the document must be a JSON object");
  if (document.contains("warnings") && !document["warnings"].is_array()) {
    throw InvalidArgument("DumpJson: the document's \"warnings\" must be an array");
  }
  std::vector<std::string> lost;
  ReplaceNonFinite(document, "", &lost);
  if (!lost.empty() || !document.contains("warnings")) {
    nlohmann::json& warnings = document["warnings"];
    if (warnings.is_null()) warnings = nlohmann::json::array();
    for (const std::string& w : lost) warnings.push_back(w);
  }
  // Invalid UTF-8 in a string (a scene name from a foreign file) is replaced, not thrown.
  return document.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace nlcs
