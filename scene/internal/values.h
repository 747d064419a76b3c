// Reading TOML values for the scene parser: where a value came from
// (file:line:column or the --set argument), typed readers that reject a
// value with a one-line message at its position, and nearest-key
// suggestions. Internal to scene/.
#pragma once

#include <toml++/toml.h>

#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "scene/schema.h"
#include "scene/units.h"

namespace nlcs::scene_internal {

// Where a value came from: file:line:column, or the --set argument.
struct Origin {
  std::string file;
  int line = 0, column = 0;
  bool from_override = false;

  std::string Describe() const;
};

Origin OriginOf(const toml::node& node, const std::string& fallback);
// The position of `key` itself (unknown-key messages point there), else of `node`.
Origin KeyOrigin(const toml::key& key, const toml::node& node, const std::string& fallback);

// Throws SceneError("<where>: <message>"), on one line.
[[noreturn]] void Fail(const Origin& where, const std::string& message);

// The value as a user would write it, on one line, at most 60 characters.
std::string Show(const toml::node& node);

// A value in a document, with its full key for messages ("detector.size[1]").
struct Located {
  const toml::node* node = nullptr;
  Origin origin;  // of the value
  std::string key;
  Origin key_origin = {};  // of the key, where known

  // Throws "<origin>: <key> = <value>: <rule>".
  [[noreturn]] void Reject(const std::string& rule) const;
};

// " (did you mean focal_length?)" or "" when nothing is close.
std::string Suggest(const std::string& unknown, const std::set<std::string>& known);

// Typed readers: each rejects a value of the wrong type or out of range.
double AsQuantity(const Located& v, Dimension dimension, const Range& range);
long long AsInteger(const Located& v, const IntRange& range);
bool AsBool(const Located& v);
std::string AsString(const Located& v);
std::string AsChoice(const Located& v, const std::vector<std::string_view>& allowed);
const toml::array& AsArray(const Located& v, size_t min_size, size_t max_size);
Located Element(const Located& array_value, const toml::array& array, size_t i);
std::vector<double> AsQuantityList(const Located& v, Dimension dimension, const Range& range,
                                   size_t min_size, size_t max_size);

// The reading of one key of the schema, by its row: type, range, and (for
// lists) `count` entries when the row's size says so.
double ReadQuantity(const Located& v, const KeySpec& spec);
long long ReadInteger(const Located& v, const KeySpec& spec);
std::vector<double> ReadQuantityList(const Located& v, const KeySpec& spec, size_t count);

// Reads one inline table (an entry of an array: {air = "10 mm"}), checking
// its keys against the rows of the schema whose key starts with `prefix`
// ("dm.shape[]", "path[]").
class TableReader {
 public:
  TableReader(const Located& v, std::string_view prefix);
  std::optional<Located> Get(std::string_view name);
  // Get, or a "missing required key" error naming the row's meaning.
  Located Require(std::string_view name);
  // Unknown keys: every key nobody asked for, with a suggestion.
  void Finish() const;
  const Located& self() const { return v_; }
  const KeySpec& Spec(std::string_view name) const;

 private:
  Located v_;
  std::string prefix_;
  const toml::table* table_ = nullptr;
  std::set<std::string> known_;
  std::set<std::string> used_;
};

}  // namespace nlcs::scene_internal
