// Reading a composed scene document into a Scene, row by row of the schema;
// and writing a Scene back as TOML, row by row. Internal to scene/.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "scene/internal/document.h"
#include "scene/schema.h"

namespace nlcs::scene_internal {

// Reads the flattened document, recording every key it asks for: the keys
// nobody asked for are unknown (Finish).
class SceneReader {
 public:
  explicit SceneReader(const SceneDocument& doc) : doc_(doc) {}

  std::optional<Located> Get(const std::string& key);
  bool HasSection(const std::string& section) const { return doc_.sections.count(section) > 0; }
  // Where [section] starts, or file:1:1 of the top file when it is absent.
  Origin SectionOrigin(const std::string& section) const;
  // "missing required key <key> (<meaning>, e.g. <example>)" at the key's section.
  [[noreturn]] void Missing(const KeySpec& spec) const;
  // Reads a row with a field (FieldRef): its value, or what its absence means.
  void ReadField(const KeySpec& spec, Scene& scene);
  // Unknown keys: the first leaf nobody asked for, with the nearest known key.
  void Finish() const;

  const SceneDocument& doc() const { return doc_; }

 private:
  const SceneDocument& doc_;
  std::set<std::string> known_;
  std::set<std::string> used_;
};

// The number of entries a list row must have in `scene` (Count).
size_t ExpectedCount(const KeySpec& spec, const Scene& scene);
// The `enabled` flag of the spec's table (turbulence, dm).
bool TableEnabled(const KeySpec& spec, const Scene& scene);

// Collects "key = value" lines per TOML table, and arrays of tables, and
// prints them in the schema's order.
class TomlWriter {
 public:
  using Entry = std::vector<std::pair<std::string, std::string>>;  // key, value text

  // `value` (TOML text) for `spec`, in its table.
  void Value(const KeySpec& spec, std::string value);
  // [[key]] blocks, after the keys of the table that holds them.
  void TableArray(const KeySpec& spec, const std::vector<Entry>& entries);
  std::string Text() const;

  // Value texts.
  static std::string Quantity(double si_value, Dimension dimension);  // "\"0.3 m\"" or "0.5"
  static std::string String(const std::string& s);                    // quoted, escaped
  template <typename T, typename F>
  static std::string List(const std::vector<T>& values, F format) {
    std::string out = "[";
    for (size_t i = 0; i < values.size(); ++i) out += (i ? ", " : "") + format(values[i]);
    return out + "]";
  }
  static std::string Inline(const Entry& entry);  // {k = v, ...}

 private:
  struct Table {
    std::string name;
    std::vector<std::string> lines;
    std::vector<std::string> arrays;  // whole [[...]] blocks
  };
  Table& TableOf(std::string_view name);
  std::vector<Table> tables_;
};

// Writes a row with a field (FieldRef), unless the row says it is absent.
void WriteField(TomlWriter& writer, const KeySpec& spec, const Scene& scene);

}  // namespace nlcs::scene_internal
