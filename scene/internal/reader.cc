#include "scene/internal/reader.h"

#include <cstdio>

#include "core/error.h"
#include "core/format.h"

namespace nlcs::scene_internal {

// ------------------------------------------------------------------ reading

std::optional<Located> SceneReader::Get(const std::string& key) {
  known_.insert(key);
  auto it = doc_.leaves.find(key);
  if (it == doc_.leaves.end()) return std::nullopt;
  used_.insert(key);
  return it->second;
}

Origin SceneReader::SectionOrigin(const std::string& section) const {
  auto it = doc_.sections.find(section);
  return it != doc_.sections.end() ? it->second : Origin{doc_.top_file, 1, 1};
}

void SceneReader::Missing(const KeySpec& spec) const {
  const std::string example = spec.example.empty() ? "" : Concat(", e.g. ", spec.example);
  Fail(SectionOrigin(std::string(spec.table())),
       Concat("missing required key ", spec.key, " (", spec.doc, example, ")"));
}

void SceneReader::Finish() const {
  for (const auto& [key, v] : doc_.leaves) {
    if (used_.count(key)) continue;
    Fail(v.key_origin, Concat("unknown key ", key, Suggest(key, known_)));
  }
}

size_t ExpectedCount(const KeySpec& spec, const Scene& scene) {
  switch (spec.size.count) {
    case Count::kPerCube:
      return static_cast<size_t>(scene.splitter.num_channels - 1);
    case Count::kPerChannel:
      return static_cast<size_t>(scene.splitter.num_channels);
    case Count::kRange:
      return 0;
  }
  return 0;
}

bool TableEnabled(const KeySpec& spec, const Scene& scene) {
  const KeySpec& flag = SchemaKey(Concat(spec.table(), ".enabled"));
  auto* ref = std::get_if<bool& (*)(Scene&)>(&flag.field);
  NLCS_CHECK(ref != nullptr, flag.key, " has no boolean field");
  Scene copy = scene;
  return (*ref)(copy);
}

void SceneReader::ReadField(const KeySpec& spec, Scene& scene) {
  const std::optional<Located> v = Get(std::string(spec.key));
  if (!v) {
    if (spec.presence == Presence::kRequired ||
        (spec.presence == Presence::kRequiredIfEnabled && TableEnabled(spec, scene))) {
      Missing(spec);
    }
  }
  std::visit(
      [&](auto ref) {
        using Ref = decltype(ref);
        if constexpr (std::is_same_v<Ref, std::monostate>) {
          NLCS_CHECK(false, spec.key, " has neither a field nor a reader");
        } else if constexpr (std::is_same_v<Ref, double& (*)(Scene&)>) {
          if (v) ref(scene) = ReadQuantity(*v, spec);
        } else if constexpr (std::is_same_v<Ref, std::optional<double>& (*)(Scene&)>) {
          if (v) ref(scene) = ReadQuantity(*v, spec);
        } else if constexpr (std::is_same_v<Ref, int& (*)(Scene&)>) {
          if (v) ref(scene) = static_cast<int>(ReadInteger(*v, spec));
        } else if constexpr (std::is_same_v<Ref, std::uint64_t& (*)(Scene&)>) {
          if (v) ref(scene) = static_cast<std::uint64_t>(ReadInteger(*v, spec));
        } else if constexpr (std::is_same_v<Ref, bool& (*)(Scene&)>) {
          if (v) {
            ref(scene) = AsBool(*v);
          } else if (spec.presence == Presence::kSectionPresent) {
            ref(scene) = HasSection(std::string(spec.table()));
          }
        } else if constexpr (std::is_same_v<Ref, std::string& (*)(Scene&)>) {
          if (v)
            ref(scene) =
                spec.type == ValueType::kChoice ? AsChoice(*v, spec.choices) : AsString(*v);
        } else if constexpr (std::is_same_v<Ref, std::vector<double>& (*)(Scene&)>) {
          if (v) ref(scene) = ReadQuantityList(*v, spec, ExpectedCount(spec, scene));
        } else if constexpr (std::is_same_v<Ref, std::vector<int>& (*)(Scene&)>) {
          if (v) {
            const toml::array& a = AsArray(*v, spec.size.min, spec.size.max);
            std::vector<int> out;
            for (size_t i = 0; i < a.size(); ++i) {
              out.push_back(static_cast<int>(ReadInteger(Element(*v, a, i), spec)));
            }
            ref(scene) = std::move(out);
          }
        }
      },
      spec.field);
}

// ------------------------------------------------------------------ writing

std::string TomlWriter::Quantity(double si_value, Dimension dimension) {
  if (dimension == Dimension::kDimensionless) return FormatQuantity(si_value, dimension);
  return "\"" + FormatQuantity(si_value, dimension) + "\"";
}

std::string TomlWriter::String(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(c));
      out += escaped;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string TomlWriter::Inline(const Entry& entry) {
  std::string out = "{";
  for (size_t i = 0; i < entry.size(); ++i) {
    out += Concat(i ? ", " : "", entry[i].first, " = ", entry[i].second);
  }
  return out + "}";
}

TomlWriter::Table& TomlWriter::TableOf(std::string_view name) {
  for (Table& t : tables_) {
    if (t.name == name) return t;
  }
  tables_.push_back({std::string(name), {}, {}});
  return tables_.back();
}

void TomlWriter::Value(const KeySpec& spec, std::string value) {
  TableOf(spec.table()).lines.push_back(Concat(spec.name(), " = ", value));
}

void TomlWriter::TableArray(const KeySpec& spec, const std::vector<Entry>& entries) {
  Table& table = TableOf(spec.table());
  for (const Entry& entry : entries) {
    std::string block = Concat("[[", spec.key, "]]\n");
    for (const auto& [k, v] : entry) block += Concat(k, " = ", v, "\n");
    table.arrays.push_back(std::move(block));
  }
}

std::string TomlWriter::Text() const {
  std::string out;
  for (const Table& t : tables_) {
    if (t.lines.empty() && t.arrays.empty()) continue;
    if (!t.name.empty() && !t.lines.empty()) out += Concat("[", t.name, "]\n");
    for (const std::string& l : t.lines) out += l + "\n";
    if (!t.lines.empty()) out += "\n";
    for (const std::string& a : t.arrays) out += a + "\n";
  }
  return out;
}

void WriteField(TomlWriter& writer, const KeySpec& spec, const Scene& scene) {
  Scene copy = scene;  // the field references are to a mutable Scene
  const Scene defaults;
  Scene default_copy = defaults;
  std::visit(
      [&](auto ref) {
        using Ref = decltype(ref);
        if constexpr (std::is_same_v<Ref, std::monostate>) {
          NLCS_CHECK(false, spec.key, " has neither a field nor a writer");
        } else {
          const auto& value = ref(copy);
          // A key that is required only when enabled is left out while it holds its default.
          if (spec.presence == Presence::kRequiredIfEnabled && value == ref(default_copy)) return;
          using T = std::decay_t<decltype(value)>;
          if constexpr (std::is_same_v<T, double>) {
            writer.Value(spec, TomlWriter::Quantity(value, spec.dimension));
          } else if constexpr (std::is_same_v<T, std::optional<double>>) {
            if (value) writer.Value(spec, TomlWriter::Quantity(*value, spec.dimension));
          } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::uint64_t>) {
            writer.Value(spec, Concat(value));
          } else if constexpr (std::is_same_v<T, bool>) {
            writer.Value(spec, value ? "true" : "false");
          } else if constexpr (std::is_same_v<T, std::string>) {
            writer.Value(spec, TomlWriter::String(value));
          } else if constexpr (std::is_same_v<T, std::vector<double>>) {
            if (value.empty() && spec.presence == Presence::kOptional) return;
            writer.Value(spec, TomlWriter::List(value, [&](double x) {
                           return TomlWriter::Quantity(x, spec.dimension);
                         }));
          } else if constexpr (std::is_same_v<T, std::vector<int>>) {
            writer.Value(spec, TomlWriter::List(value, [](int x) { return Concat(x); }));
          }
        }
      },
      spec.field);
}

}  // namespace nlcs::scene_internal
