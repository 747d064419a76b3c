// JSON documents nlcs prints (`--json`), built with nlohmann::json and
// written by it, so strings are escaped as RFC 8259 requires. JSON has no
// NaN or infinity: DumpJson writes every non-finite number as null and names
// each one in the document's "warnings" array (created if absent), e.g.
// "/final_cost: NaN written as null", so that the document stays valid and
// the reader learns what was lost.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace nlcs {

// `document` (an object) as one line of JSON followed by a newline; every
// non-finite number replaced by null and listed in document["warnings"] by
// its JSON pointer (RFC 6901). Throws InvalidArgument if `document` is not an
// object or its "warnings" is not an array.
std::string DumpJson(nlohmann::json document);

}  // namespace nlcs
