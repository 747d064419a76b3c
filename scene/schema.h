// The scene schema: one table of every key a scene file may hold, with its
// type, unit, range, default, one-sentence meaning and the reason for its
// range. The table drives the parser (scene/parse.cc), the writer
// (SceneToToml, scene/serialize.cc) and the key tables of
// docs/scene-format.md (tests/unit/scene_test.cc fails when they differ).
//
// Defaults are the initial values of the Scene fields (scene/scene.h): a
// default-constructed Scene holds every default, and the table reads them
// from it, so a default is written once.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "scene/scene.h"
#include "scene/units.h"

namespace nlcs {

namespace scene_internal {
class SceneReader;
class TomlWriter;
}  // namespace scene_internal

// Bounds shared by several keys (SI).
inline constexpr double kMaxPathLength =
    100.0;  // m: air or glass in one segment, and the cascade's gaps
inline constexpr double kMinFocalLength = 1e-6;  // m: |f| of any lens (a mirror's |R|/2)

enum class ValueType {
  kQuantity,  // a number with a dimension (Dimension), or a plain number
  kInteger,
  kBoolean,
  kString,
  kChoice,        // one of a fixed set of strings
  kQuantityList,  // array of quantities
  kIntegerList,
  kChoiceList,
  kCompound,  // read and written by a reader of its own; doc_type says what it is
};

// A closed or open interval of SI values.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false, max_open = false;

  bool Contains(double v) const {
    return (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  }
  // "must be > 0 m", "must be in [1e-07, 2e-05] m" ("" for any finite value).
  std::string Rule(Dimension dimension) const;
};
inline Range Positive(double max = std::numeric_limits<double>::infinity()) {
  return {0.0, max, true, false};
}
inline Range NonNegative(double max = std::numeric_limits<double>::infinity()) {
  return {0.0, max, false, false};
}
inline Range Between(double a, double b) { return {a, b, false, false}; }
inline Range OpenBetween(double a, double b) { return {a, b, true, true}; }

struct IntRange {
  long long min = 0, max = std::numeric_limits<long long>::max();
};

// What an absent key means.
enum class Presence {
  kDefault,            // the Scene{} value
  kRequired,           // an error ("missing required key")
  kRequiredIfEnabled,  // required when the table's `enabled` is true, else the Scene{} value
  kSectionPresent,     // an `enabled` flag: true when the file has the key's table
  kOptional,  // none: an unset std::optional or an empty list (default_doc says what it means)
};

// How many entries a list has.
enum class Count {
  kRange,       // ListSize::min to ListSize::max
  kPerCube,     // exactly splitter.channels - 1
  kPerChannel,  // exactly splitter.channels
};
struct ListSize {
  size_t min = 0, max = 16;
  Count count = Count::kRange;
};

// Where a simple key's value lives in a Scene.
using FieldRef =
    std::variant<std::monostate, double& (*)(Scene&), std::optional<double>& (*)(Scene&),
                 int& (*)(Scene&), std::uint64_t& (*)(Scene&), bool& (*)(Scene&),
                 std::string& (*)(Scene&), std::vector<double>& (*)(Scene&),
                 std::vector<int>& (*)(Scene&)>;

struct KeySpec;
// A key without a simple field (compound keys, keys read together with
// others) has its own reader and writer (scene/schema.cc).
using CustomRead = void (*)(scene_internal::SceneReader& reader, const KeySpec& spec, Scene& scene);
using CustomWrite = void (*)(scene_internal::TomlWriter& writer, const KeySpec& spec,
                             const Scene& scene);

struct KeySpec {
  // The dotted key as a file writes it ("source.wavelength"). Keys inside
  // the entries of an array carry "[]": "dm.shape[].noll",
  // "splitter.channel[].path"; "path[].air" is a key of a path segment
  // (lens.elements, splitter.channel[].path). Such keys are read by their
  // array's reader.
  std::string_view key;
  // The table of docs/scene-format.md that lists the key.
  std::string_view doc_table;
  ValueType type = ValueType::kQuantity;
  Dimension dimension = Dimension::kDimensionless;  // of a quantity or of each list entry
  std::string_view unit = "-";                      // unit column of the docs
  Presence presence = Presence::kDefault;
  Range range = {};         // quantities: SI value; lists: each entry
  IntRange int_range = {};  // integers; integer lists: each entry
  ListSize size = {};       // lists
  std::vector<std::string_view> choices = {};
  std::string_view doc;           // one sentence: what the key means
  std::string_view why = "";      // why the range is what it is
  std::string_view example = "";  // for "missing required key" messages: "\"633 nm\""
  FieldRef field = {};
  // Read (and written) only when this holds for the scene read so far
  // (e.g. the cascade keys); nullptr = always.
  bool (*applies)(const Scene&) = nullptr;
  CustomRead read = nullptr;
  CustomWrite write = nullptr;
  // Docs overrides, where the column cannot be derived.
  std::string_view doc_type = "";     // e.g. "array of path segments"
  std::string_view doc_default = "";  // e.g. "none: the detector pixel pitch"
  std::string_view doc_allowed = "";  // e.g. "[1, number of channels]"

  // The last component: "wavelength", "noll", "air".
  std::string_view name() const;
  // The TOML table holding it: "source", "dm.registration", "" (top level);
  // for keys inside array entries, the array ("dm.shape[]").
  std::string_view table() const;
  bool InArrayEntry() const { return key.find("[]") != std::string_view::npos; }
};

// Every key, in the order the parser reads them (a key that depends on
// another comes after it) and the writer writes them.
const std::vector<KeySpec>& SceneSchema();
// The row of `key`; throws InternalError for a key the table lacks.
const KeySpec& SchemaKey(std::string_view key);

// The documentation: the ids of the key tables of docs/scene-format.md, in
// order, and each table's rows as cells of kDocColumns.
inline constexpr std::array<std::string_view, 7> kDocColumns = {
    "key", "type", "unit", "default", "allowed", "meaning", "why this range"};
std::vector<std::string_view> SchemaDocTables();
std::vector<std::array<std::string, 7>> SchemaDocRows(std::string_view doc_table);
// The whole markdown table (header, separator, rows), as the docs hold it.
std::string SchemaDocMarkdown(std::string_view doc_table);

// Values as the docs print them: "100 nm", "3.5 µm", "90°", "1 kHz", "1e8".
std::string DocQuantity(double si_value, Dimension dimension);

}  // namespace nlcs
