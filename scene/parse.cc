#include "scene/parse.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "core/error.h"
#include "core/files.h"
#include "scene/layout.h"
#include "scene/units.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;
constexpr double kInf = std::numeric_limits<double>::infinity();

// ------------------------------------------------------------------ origins

// Where a value came from: file:line:column, or the --set argument.
struct Origin {
  std::string file;
  int line = 0, column = 0;
  bool from_override = false;

  std::string Describe() const {
    if (from_override || line == 0) return file;
    return Concat(file, ":", line, ":", column);
  }
};

Origin OriginOf(const toml::node& node, const std::string& fallback) {
  const toml::source_region& src = node.source();
  Origin o;
  o.file = src.path ? *src.path : fallback;
  o.line = static_cast<int>(src.begin.line);
  o.column = static_cast<int>(src.begin.column);
  o.from_override = o.file.rfind("--set ", 0) == 0;
  return o;
}

// The value as a user would write it (strings in double quotes).
std::string Show(const toml::node& node) {
  std::ostringstream out;
  if (const auto* str = node.as_string()) {
    out << '"' << str->get() << '"';
  } else if (const auto* array = node.as_array()) {
    out << '[';
    for (size_t i = 0; i < array->size(); ++i) out << (i ? ", " : "") << Show((*array)[i]);
    out << ']';
  } else {
    node.visit([&](const auto& n) { out << n; });
  }
  std::string s = out.str();
  if (s.size() > 60) {
    s.resize(57);
    s += "...";
  }
  return s;
}

[[noreturn]] void Fail(const Origin& where, const std::string& message) {
  throw SceneError(Concat(where.Describe(), ": ", message));
}

// A value in a document, with its full dotted key for messages.
struct Located {
  const toml::node* node;
  Origin origin;  // of the value
  std::string key;
  Origin key_origin = {};  // of the key, where known (unknown-key messages point there)

  [[noreturn]] void Reject(const std::string& rule) const {
    Fail(origin, Concat(key, " = ", Show(*node), ": ", rule));
  }
};

// ------------------------------------------------------------- edit distance

size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1] ? 1 : 0)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// " (did you mean focal_length?)" or "" when nothing is close.
std::string Suggest(const std::string& unknown, const std::set<std::string>& known) {
  const auto last = [](const std::string& k) {
    const size_t dot = k.rfind('.');
    return dot == std::string::npos ? k : k.substr(dot + 1);
  };
  std::string best;
  size_t best_distance = std::numeric_limits<size_t>::max();
  for (const std::string& k : known) {
    // Compare whole keys, and the last component within the same section.
    size_t d = EditDistance(unknown, k);
    const size_t u_dot = unknown.rfind('.'), k_dot = k.rfind('.');
    if (u_dot != std::string::npos && k_dot != std::string::npos &&
        unknown.substr(0, u_dot) == k.substr(0, k_dot)) {
      d = std::min(d, EditDistance(last(unknown), last(k)));
    }
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  const size_t limit = std::max<size_t>(2, last(unknown).size() / 3);
  if (best.empty() || best_distance > limit) return "";
  return Concat(" (did you mean ", best, "?)");
}

// ------------------------------------------------------------- value reading

struct Range {
  double min = -kInf, max = kInf;
  bool min_open = false, max_open = false;
  std::string Rule() const {
    if (min == -kInf && max == kInf) return "";
    if (max == kInf) return Concat("must be ", min_open ? "> " : ">= ", min);
    if (min == -kInf) return Concat("must be ", max_open ? "< " : "<= ", max);
    return Concat("must be in ", min_open ? "(" : "[", min, ", ", max, max_open ? ")" : "]");
  }
  bool Contains(double v) const {
    return (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  }
};
Range Positive() { return {0.0, kInf, true, false}; }
Range NonNegative() { return {0.0, kInf, false, false}; }
Range Between(double a, double b) { return {a, b, false, false}; }
Range Any() { return {}; }

std::string Expectation(Dimension dim) {
  if (dim == Dimension::kDimensionless) return "a number";
  return Concat("a ", DimensionName(dim), " (a number in ", SiUnit(dim),
                " or a string with a unit: ", UnitList(dim), ")");
}

double AsQuantity(const Located& v, Dimension dim, Range range) {
  double value = 0.0;
  if (const auto* s = v.node->as_string()) {
    try {
      value = ParseQuantity(s->get(), dim);
    } catch (const InvalidArgument& e) {
      v.Reject(e.what());
    }
  } else if (const auto* i = v.node->as_integer()) {
    value = static_cast<double>(i->get());
  } else if (const auto* f = v.node->as_floating_point()) {
    value = f->get();
  } else {
    v.Reject(Concat("expected ", Expectation(dim)));
  }
  if (!std::isfinite(value)) v.Reject("must be finite");
  if (!range.Contains(value)) {
    v.Reject(Concat(range.Rule(), dim == Dimension::kDimensionless ? "" : " ", SiUnit(dim)));
  }
  return value;
}

long long AsInteger(const Located& v, long long min, long long max) {
  const auto* i = v.node->as_integer();
  if (i == nullptr) v.Reject("expected an integer");
  if (i->get() < min || i->get() > max) v.Reject(Concat("must be in [", min, ", ", max, "]"));
  return i->get();
}

bool AsBool(const Located& v) {
  const auto* b = v.node->as_boolean();
  if (b == nullptr) v.Reject("expected true or false");
  return b->get();
}

std::string AsChoice(const Located& v, const std::vector<std::string>& allowed) {
  const auto* s = v.node->as_string();
  std::string list;
  for (const std::string& a : allowed) list += (list.empty() ? "\"" : ", \"") + a + "\"";
  if (s == nullptr) v.Reject(Concat("expected a string, one of ", list));
  if (std::find(allowed.begin(), allowed.end(), s->get()) == allowed.end()) {
    v.Reject(Concat("must be one of ", list));
  }
  return s->get();
}

std::string AsString(const Located& v) {
  const auto* s = v.node->as_string();
  if (s == nullptr) v.Reject("expected a string");
  return s->get();
}

const toml::array& AsArray(const Located& v, size_t min_size, size_t max_size) {
  const auto* a = v.node->as_array();
  if (a == nullptr) v.Reject("expected an array [...]");
  if (a->size() < min_size || a->size() > max_size) {
    v.Reject(Concat("must have ", min_size == max_size ? Concat(min_size)
                                                       : Concat(min_size, " to ", max_size),
                    " elements, has ", a->size()));
  }
  return *a;
}

Located Element(const Located& array_value, const toml::array& array, size_t i) {
  const toml::node& n = array[i];
  return {&n, OriginOf(n, array_value.origin.file), Concat(array_value.key, "[", i + 1, "]")};
}

std::vector<double> AsQuantityList(const Located& v, Dimension dim, Range range, size_t min_size,
                                   size_t max_size) {
  const toml::array& a = AsArray(v, min_size, max_size);
  std::vector<double> out;
  for (size_t i = 0; i < a.size(); ++i) out.push_back(AsQuantity(Element(v, a, i), dim, range));
  return out;
}

// --------------------------------------------------------------- documents

// All parsed tables kept alive, and their leaves flattened to dotted keys
// (later files and overrides replace earlier values: last wins). Arrays are
// leaves, so an array of tables is replaced as a whole.
class Document {
 public:
  void LoadFile(const std::string& path, std::vector<std::string>& stack, const Origin* included_at,
                const std::string& as_written = "");
  void LoadText(std::string_view text, const std::string& origin, const std::string& base_dir);
  void ApplyOverride(const std::string& assignment);

  std::map<std::string, Located> leaves;
  std::map<std::string, Origin> sections;  // where each [table] starts
  std::string top_file;

 private:
  void AddTable(std::unique_ptr<toml::table> table, const std::string& file,
                const std::string& base_dir, std::vector<std::string>& stack);
  void Flatten(const toml::table& table, const std::string& prefix, const std::string& file);
  std::vector<std::unique_ptr<toml::table>> tables_;
};

std::unique_ptr<toml::table> ParseToml(std::string_view text, const std::string& origin) {
  try {
    return std::make_unique<toml::table>(toml::parse(text, origin));
  } catch (const toml::parse_error& e) {
    Origin where{origin, static_cast<int>(e.source().begin.line),
                 static_cast<int>(e.source().begin.column)};
    Fail(where, Concat("TOML syntax error: ", e.description()));
  }
}

void Document::LoadFile(const std::string& path, std::vector<std::string>& stack,
                        const Origin* included_at, const std::string& as_written) {
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(path, ec);
  const std::string key = ec ? path : canonical.string();
  if (std::find(stack.begin(), stack.end(), key) != stack.end()) {
    std::string chain;
    for (const std::string& s : stack) chain += fs::path(s).filename().string() + " -> ";
    Fail(*included_at, Concat("include loop: ", chain, fs::path(key).filename().string(),
                              "; remove one of the includes"));
  }
  std::error_code exists_ec;
  if (!fs::exists(path, exists_ec)) {
    if (included_at != nullptr) {
      Fail(*included_at, Concat("include '", as_written, "' does not exist (looked for ", path, ")"));
    }
    throw SceneError(Concat(path, ": scene file does not exist"));
  }
  // A regular file of at most 16 MiB: an include of /dev/zero or a FIFO
  // read without end (docs/fuzzing.md).
  std::string text;
  try {
    text = ReadRegularFile(path, "scene file", 16u << 20);
  } catch (const IoError& e) {
    if (included_at != nullptr) Fail(*included_at, Concat("include '", as_written, "': ", e.what()));
    throw SceneError(e.what());
  }
  stack.push_back(key);
  AddTable(ParseToml(text, path), path, fs::path(path).parent_path().string(), stack);
  stack.pop_back();
}

void Document::LoadText(std::string_view text, const std::string& origin,
                        const std::string& base_dir) {
  std::vector<std::string> stack;
  AddTable(ParseToml(text, origin), origin, base_dir, stack);
}

void Document::AddTable(std::unique_ptr<toml::table> table, const std::string& file,
                        const std::string& base_dir, std::vector<std::string>& stack) {
  if (top_file.empty()) top_file = file;
  if (const toml::node* inc = table->get("include")) {
    const Located v{inc, OriginOf(*inc, file), "include"};
    const toml::array& list = AsArray(v, 0, 64);
    for (size_t i = 0; i < list.size(); ++i) {
      const Located item = Element(v, list, i);
      const std::string name = AsString(item);
      const fs::path resolved = fs::path(name).is_absolute() ? fs::path(name)
                                                              : fs::path(base_dir) / name;
      LoadFile(resolved.string(), stack, &item.origin, name);
    }
  }
  Flatten(*table, "", file);
  tables_.push_back(std::move(table));
}

void Document::Flatten(const toml::table& table, const std::string& prefix,
                       const std::string& file) {
  for (const auto& [k, node] : table) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (key == "include") continue;
    if (const toml::table* sub = node.as_table()) {
      sections[key] = OriginOf(node, file);
      Flatten(*sub, key, file);
    } else {
      Origin key_origin = OriginOf(node, file);
      if (k.source().begin.line > 0) {
        key_origin.line = static_cast<int>(k.source().begin.line);
        key_origin.column = static_cast<int>(k.source().begin.column);
      }
      leaves.insert_or_assign(key, Located{&node, OriginOf(node, file), key, key_origin});
    }
  }
}

void Document::ApplyOverride(const std::string& assignment) {
  const std::string where = "--set " + assignment;
  const size_t eq = assignment.find('=');
  Origin origin{where, 0, 0, true};
  if (eq == std::string::npos || eq == 0) {
    Fail(origin, "expected section.key=value (for example --set lens.focal_length=\"500 mm\")");
  }
  std::string key = assignment.substr(0, eq);
  key.erase(key.find_last_not_of(" \t") + 1);
  key.erase(0, key.find_first_not_of(" \t"));
  const std::string value = assignment.substr(eq + 1);
  for (const auto& [existing, _] : leaves) {
    if (existing.rfind(key + ".", 0) == 0) {
      Fail(origin, Concat("'", key, "' is a section; set one of its keys, e.g. ", existing));
    }
  }
  // A TOML value if it parses as one ("500 mm" needs quotes in TOML), else the raw text as a string.
  std::unique_ptr<toml::table> table;
  try {
    table = std::make_unique<toml::table>(toml::parse("value = " + value, where));
  } catch (const toml::parse_error&) {
    table = std::make_unique<toml::table>();
    table->insert("value", value);
  }
  const toml::node* node = table->get("value");
  leaves.insert_or_assign(key, Located{node, origin, key, origin});
  tables_.push_back(std::move(table));
}

// --------------------------------------------------------------- the schema

// Reads the flattened top-level document, recording every key it knows.
class Reader {
 public:
  explicit Reader(const Document& doc) : doc_(doc) {}

  std::optional<Located> Get(const std::string& key) {
    known_.insert(key);
    auto it = doc_.leaves.find(key);
    if (it == doc_.leaves.end()) return std::nullopt;
    used_.insert(key);
    return it->second;
  }
  bool HasSection(const std::string& section) const { return doc_.sections.count(section) > 0; }

  [[noreturn]] void Missing(const std::string& key, const std::string& meaning) const {
    const std::string section = key.substr(0, key.rfind('.'));
    auto it = doc_.sections.find(section);
    Origin where = it != doc_.sections.end() ? it->second : Origin{doc_.top_file, 1, 1};
    Fail(where, Concat("missing required key ", key, " (", meaning, ")"));
  }

  double Quantity(const std::string& key, Dimension dim, Range range, std::optional<double> def,
                  const std::string& meaning) {
    if (auto v = Get(key)) return AsQuantity(*v, dim, range);
    if (!def) Missing(key, meaning);
    return *def;
  }
  std::optional<double> OptionalQuantity(const std::string& key, Dimension dim, Range range) {
    if (auto v = Get(key)) return AsQuantity(*v, dim, range);
    return std::nullopt;
  }
  long long Integer(const std::string& key, long long min, long long max,
                    std::optional<long long> def, const std::string& meaning) {
    if (auto v = Get(key)) return AsInteger(*v, min, max);
    if (!def) Missing(key, meaning);
    return *def;
  }
  bool Bool(const std::string& key, bool def) {
    if (auto v = Get(key)) return AsBool(*v);
    return def;
  }
  std::string Choice(const std::string& key, const std::vector<std::string>& allowed,
                     std::optional<std::string> def, const std::string& meaning) {
    if (auto v = Get(key)) return AsChoice(*v, allowed);
    if (!def) Missing(key, meaning);
    return *def;
  }

  // Unknown keys: every leaf nobody asked for.
  void Finish() const {
    for (const auto& [key, v] : doc_.leaves) {
      if (used_.count(key)) continue;
      Fail(v.key_origin, Concat("unknown key ", key, Suggest(key, known_)));
    }
  }

  const Document& doc() const { return doc_; }

 private:
  const Document& doc_;
  std::set<std::string> known_;
  std::set<std::string> used_;
};

// Reads one inline table inside an array ({air = "10 mm"}), checking its keys.
class TableReader {
 public:
  TableReader(const Located& v) : v_(v) {
    table_ = v.node->as_table();
    if (table_ == nullptr) v.Reject("expected a table {...}");
  }
  std::optional<Located> Get(const std::string& key) {
    known_.insert(v_.key + "." + key);
    const toml::node* n = table_->get(key);
    if (n == nullptr) return std::nullopt;
    used_.insert(key);
    return Located{n, OriginOf(*n, v_.origin.file), v_.key + "." + key};
  }
  [[noreturn]] void Missing(const std::string& key, const std::string& meaning) const {
    Fail(v_.origin, Concat("missing required key ", v_.key, ".", key, " (", meaning, ")"));
  }
  void Finish() const {
    for (const auto& [k, n] : *table_) {
      if (used_.count(std::string(k.str()))) continue;
      const std::string full = v_.key + "." + std::string(k.str());
      Origin where = OriginOf(n, v_.origin.file);
      if (k.source().begin.line > 0) {
        where.line = static_cast<int>(k.source().begin.line);
        where.column = static_cast<int>(k.source().begin.column);
      }
      Fail(where, Concat("unknown key ", full, Suggest(full, known_)));
    }
  }
  const Located& self() const { return v_; }

 private:
  Located v_;
  const toml::table* table_ = nullptr;
  std::set<std::string> known_;
  std::set<std::string> used_;
};

// {air = L} | {glass = t, index = n} | {thin_lens = f} | {mirror = R}
PathSegment ReadSegment(const Located& v) {
  TableReader t(v);
  const std::optional<Located> air = t.Get("air"), glass = t.Get("glass"), index = t.Get("index"),
                               lens = t.Get("thin_lens"), mirror = t.Get("mirror");
  t.Finish();  // a misspelt key is reported as such, with a suggestion
  PathSegment seg;
  if ((air ? 1 : 0) + (glass ? 1 : 0) + (lens ? 1 : 0) + (mirror ? 1 : 0) != 1) {
    v.Reject("a path segment has exactly one of air, glass, thin_lens, mirror (e.g. {air = "
             "\"50 mm\"} or {glass = \"20 mm\", index = 1.5168})");
  }
  if (air) {
    seg.kind = PathSegment::Kind::kAir;
    seg.length = AsQuantity(*air, Dimension::kLength, NonNegative());
  } else if (glass) {
    seg.kind = PathSegment::Kind::kGlass;
    seg.length = AsQuantity(*glass, Dimension::kLength, NonNegative());
  } else if (lens) {
    seg.kind = PathSegment::Kind::kThinLens;
    seg.focal_length = AsQuantity(*lens, Dimension::kLength, Any());
    if (seg.focal_length == 0.0) lens->Reject("must be non-zero");
  } else {
    seg.kind = PathSegment::Kind::kMirror;
    seg.radius = AsQuantity(*mirror, Dimension::kLength, Any());  // 0 = flat
  }
  if (index) {
    if (seg.kind != PathSegment::Kind::kGlass) index->Reject("index belongs to a glass segment");
    seg.index = AsQuantity(*index, Dimension::kDimensionless, Between(1.0, 4.0));
  } else if (seg.kind == PathSegment::Kind::kGlass) {
    t.Missing("index", "refractive index of the glass, e.g. 1.5168");
  }
  return seg;
}

std::vector<PathSegment> ReadPath(const Located& v) {
  const toml::array& a = AsArray(v, 1, 256);
  std::vector<PathSegment> path;
  for (size_t i = 0; i < a.size(); ++i) path.push_back(ReadSegment(Element(v, a, i)));
  return path;
}

ChannelKind ReadKind(const Located& v) {
  return AsChoice(v, {"fresnel", "focal"}) == "focal" ? ChannelKind::kFocal : ChannelKind::kFresnel;
}

Scene ReadScene(Reader& r) {
  Scene s;
  if (auto v = r.Get("name")) s.name = AsString(*v);

  // [source]
  s.source.wavelength = r.Quantity("source.wavelength", Dimension::kLength, Between(100e-9, 20e-6),
                                   std::nullopt, "wavelength, e.g. \"633 nm\"");
  s.source.photons_per_frame = r.Quantity("source.photons_per_frame", Dimension::kDimensionless,
                                          NonNegative(), 1e8, "");
  // [telescope]
  s.telescope.diameter = r.Quantity("telescope.diameter", Dimension::kLength, Positive(),
                                    std::nullopt, "telescope aperture diameter, e.g. \"0.5 m\"");
  s.telescope.central_obstruction =
      r.Quantity("telescope.central_obstruction", Dimension::kDimensionless,
                 {0.0, 1.0, false, true}, 0.0, "");
  s.telescope.num_spiders = static_cast<int>(r.Integer("telescope.spiders", 0, 16, 0, ""));
  s.telescope.spider_width = r.Quantity("telescope.spider_width", Dimension::kLength,
                                        NonNegative(), 0.0, "");
  s.telescope.spider_angle = r.Quantity("telescope.spider_angle", Dimension::kAngle, Any(), 0.0, "");
  // [turbulence]
  s.turbulence.enabled = r.Bool("turbulence.enabled", r.HasSection("turbulence"));
  s.turbulence.r0 = r.Quantity("turbulence.r0", Dimension::kLength, Positive(),
                               s.turbulence.enabled ? std::nullopt : std::optional<double>(0.0),
                               "Fried parameter at r0_wavelength, e.g. \"15 cm\"");
  s.turbulence.r0_wavelength = r.Quantity("turbulence.r0_wavelength", Dimension::kLength,
                                          Between(100e-9, 20e-6), 500e-9, "");
  s.turbulence.outer_scale = r.OptionalQuantity("turbulence.outer_scale", Dimension::kLength,
                                                Positive());
  s.turbulence.seed = static_cast<std::uint64_t>(
      r.Integer("turbulence.seed", 0, std::numeric_limits<long long>::max(), 1, ""));
  s.turbulence.wind_speed = r.Quantity("turbulence.wind_speed", Dimension::kSpeed, NonNegative(),
                                       0.0, "");
  s.turbulence.wind_direction = r.Quantity("turbulence.wind_direction", Dimension::kAngle, Any(),
                                           0.0, "");
  s.turbulence.frame_rate = r.Quantity("turbulence.frame_rate", Dimension::kFrequency, Positive(),
                                       1000.0, "");
  // [relay]
  s.relay.beam_diameter = r.Quantity("relay.beam_diameter", Dimension::kLength, Positive(),
                                     std::nullopt, "collimated beam diameter at the sensor, "
                                                   "e.g. \"2 mm\"");
  // [dm]
  s.dm.enabled = r.Bool("dm.enabled", r.HasSection("dm"));
  s.dm.actuators_across = static_cast<int>(r.Integer("dm.actuators", 2, 64, 12, ""));
  s.dm.pitch = r.Quantity("dm.pitch", Dimension::kLength, Positive(),
                          s.dm.enabled ? std::nullopt : std::optional<double>(0.0),
                          "actuator pitch on the DM, e.g. \"400 um\"");
  s.dm.mask = r.Choice("dm.mask", {"square-minus-corners", "square", "circle"},
                       "square-minus-corners", "");
  s.dm.coupling = r.Quantity("dm.coupling", Dimension::kDimensionless, {0.0, 1.0, true, true},
                             0.15, "");
  s.dm.stroke = r.Quantity("dm.stroke", Dimension::kLength, Positive(), 3.5e-6, "");
  s.dm.incidence_angle = r.Quantity("dm.incidence_angle", Dimension::kAngle,
                                    {0.0, M_PI / 2, false, true}, 0.0, "");
  if (auto v = r.Get("dm.dead_actuators")) {
    const toml::array& a = AsArray(*v, 0, 4096);
    for (size_t i = 0; i < a.size(); ++i) {
      s.dm.dead_actuators.push_back(static_cast<int>(AsInteger(Element(*v, a, i), 0, 4095)));
    }
  }
  if (auto v = r.Get("dm.shape")) {
    const toml::array& a = AsArray(*v, 0, 64);
    for (size_t i = 0; i < a.size(); ++i) {
      TableReader t(Element(*v, a, i));
      ZernikeTerm term;
      auto noll = t.Get("noll");
      if (!noll) t.Missing("noll", "Noll index of the Zernike mode, e.g. 8 for horizontal coma");
      term.noll = static_cast<int>(AsInteger(*noll, 1, 1000));
      auto pv = t.Get("pv_waves");
      if (!pv) t.Missing("pv_waves", "peak-to-valley in waves");
      term.pv_waves = AsQuantity(*pv, Dimension::kDimensionless, Between(-100.0, 100.0));
      t.Finish();
      s.dm.shape.push_back(term);
    }
  }
  // [dm.registration]
  if (auto v = r.Get("dm.registration.shift")) {
    const std::vector<double> xy = AsQuantityList(*v, Dimension::kDimensionless, Between(-20.0, 20.0), 2, 2);
    s.dm.registration.shift_x = xy[0];
    s.dm.registration.shift_y = xy[1];
  }
  s.dm.registration.rotation = r.Quantity("dm.registration.rotation", Dimension::kAngle,
                                          Between(-M_PI, M_PI), 0.0, "");
  s.dm.registration.magnification = r.Quantity("dm.registration.magnification",
                                               Dimension::kDimensionless, Between(0.5, 2.0), 1.0, "");
  // [lens]
  {
    auto f = r.Get("lens.focal_length");
    auto elements = r.Get("lens.elements");
    const bool none = r.Bool("lens.none", false);
    const int given = (f ? 1 : 0) + (elements ? 1 : 0) + (none ? 1 : 0);
    if (given != 1) {
      const auto it = r.doc().sections.find("lens");
      Origin where = it != r.doc().sections.end() ? it->second : Origin{r.doc().top_file, 1, 1};
      Fail(where, "[lens] needs exactly one of focal_length (a thin lens at the pupil), "
                  "elements (a general relay) or none = true (free space)");
    }
    if (f) {
      // The sensor works in a convergent beam; a diverging element goes in lens.elements.
      s.lens.focal_length = AsQuantity(*f, Dimension::kLength, Positive());
    }
    if (elements) s.lens.elements = ReadPath(*elements);
  }
  // [splitter]
  {
    const std::string layout = r.Choice("splitter.layout", {"cascade", "explicit"}, std::nullopt,
                                        "\"cascade\" or \"explicit\"");
    SplitterConfig& sp = s.splitter;
    if (layout == "cascade") {
      sp.layout = SplitterConfig::Layout::kCascade;
      sp.num_channels = static_cast<int>(r.Integer("splitter.channels", 2, 16, 4, ""));
      const size_t cubes = sp.num_channels - 1;
      sp.glass_index = r.Quantity("splitter.glass_index", Dimension::kDimensionless,
                                  Between(1.0, 4.0), 1.5168, "");
      auto one = r.Get("splitter.cube_size");
      auto many = r.Get("splitter.cube_sizes");
      if (one && many) many->Reject("give cube_size or cube_sizes, not both");
      if (one) sp.cube_sizes.assign(cubes, AsQuantity(*one, Dimension::kLength, Positive()));
      else if (many) sp.cube_sizes = AsQuantityList(*many, Dimension::kLength, Positive(), cubes, cubes);
      else r.Missing("splitter.cube_size", "edge of each beam-splitter cube, e.g. \"10 mm\"");
      sp.lens_to_first_cube = r.Quantity("splitter.lens_to_first_cube", Dimension::kLength,
                                         NonNegative(), std::nullopt,
                                         "air from the lens to the first cube's entrance face");
      auto gaps = r.Get("splitter.gaps");
      if (!gaps) r.Missing("splitter.gaps", Concat(cubes, " air gaps after each cube"));
      sp.gaps = AsQuantityList(*gaps, Dimension::kLength, NonNegative(), cubes, cubes);
      sp.detector_gap = r.Quantity("splitter.detector_gap", Dimension::kLength, NonNegative(),
                                   std::nullopt, "air from the cube faces to the detector");
      sp.last_fold = r.Choice("splitter.last_fold", {"mirror", "prism"}, "mirror", "");
      if (auto v = r.Get("splitter.split_ratios")) {
        sp.split_ratios = AsQuantityList(*v, Dimension::kDimensionless, {0.0, 1.0, true, true},
                                         cubes, cubes);
      }
      if (auto v = r.Get("splitter.kinds")) {
        const toml::array& a = AsArray(*v, sp.num_channels, sp.num_channels);
        for (size_t i = 0; i < a.size(); ++i) sp.kinds.push_back(ReadKind(Element(*v, a, i)));
      }
    } else {
      sp.layout = SplitterConfig::Layout::kExplicit;
      auto v = r.Get("splitter.channel");
      if (!v) r.Missing("splitter.channel", "[[splitter.channel]] tables, one per channel");
      const toml::array& a = AsArray(*v, 1, 16);
      for (size_t i = 0; i < a.size(); ++i) {
        TableReader t(Element(*v, a, i));
        ExplicitChannel ch;
        ch.name = Concat("ch", i + 1);
        if (auto n = t.Get("name")) ch.name = AsString(*n);
        if (auto k = t.Get("kind")) ch.kind = ReadKind(*k);
        auto path = t.Get("path");
        if (!path) t.Missing("path", "segments from the lens to the detector, e.g. [{air = \"100 mm\"}]");
        ch.path = ReadPath(*path);
        if (auto ff = t.Get("flux_fraction")) {
          ch.flux_fraction = AsQuantity(*ff, Dimension::kDimensionless, {0.0, 1.0, true, false});
        }
        t.Finish();
        sp.channels.push_back(std::move(ch));
      }
      sp.num_channels = static_cast<int>(sp.channels.size());
    }
  }
  // [detector]
  {
    DetectorConfig& d = s.detector;
    d.pixel_pitch = r.Quantity("detector.pixel_pitch", Dimension::kLength, Between(0.1e-6, 1e-3),
                               std::nullopt, "pixel pitch, e.g. \"3.45 um\"");
    auto size = r.Get("detector.size");
    if (!size) r.Missing("detector.size", "[nx, ny] pixels, e.g. [2448, 2048]");
    const toml::array& a = AsArray(*size, 2, 2);
    d.nx = static_cast<int>(AsInteger(Element(*size, a, 0), 16, 32768));
    d.ny = static_cast<int>(AsInteger(Element(*size, a, 1), 16, 32768));
    d.qe = r.Quantity("detector.qe", Dimension::kDimensionless, {0.0, 1.0, true, false}, 0.7, "");
    d.read_noise = r.Quantity("detector.read_noise", Dimension::kDimensionless, NonNegative(), 2.0, "");
    d.full_well = r.Quantity("detector.full_well", Dimension::kDimensionless, Positive(), 1e4, "");
    d.bit_depth = static_cast<int>(r.Integer("detector.bit_depth", 1, 32, 12, ""));
    d.gain = r.Quantity("detector.gain", Dimension::kDimensionless, Positive(), 1.0, "");
    d.bias = r.Quantity("detector.bias", Dimension::kDimensionless, NonNegative(), 100.0, "");
    d.dark_current = r.Quantity("detector.dark_current", Dimension::kDimensionless, NonNegative(),
                                0.0, "");
    d.exposure = r.Quantity("detector.exposure", Dimension::kTime, Positive(), 1e-3, "");
    d.roi_margin = r.Quantity("detector.roi_margin", Dimension::kDimensionless, Between(1.0, 10.0),
                              1.5, "");
    if (auto v = r.Get("detector.roi")) {
      const toml::array& rois = AsArray(*v, 0, 16);
      for (size_t i = 0; i < rois.size(); ++i) {
        TableReader t(Element(*v, rois, i));
        RoiOverride roi;
        auto get = [&](const char* key, long long min, long long max, const char* meaning) {
          auto value = t.Get(key);
          if (!value) t.Missing(key, meaning);
          return static_cast<int>(AsInteger(*value, min, max));
        };
        roi.channel = get("channel", 1, s.splitter.num_channels, "1-based channel number");
        roi.x = get("x", 0, d.nx - 1, "lower-left pixel column");
        roi.y = get("y", 0, d.ny - 1, "lower-left pixel row");
        roi.size = get("size", 8, std::min(d.nx, d.ny), "side in pixels");
        t.Finish();
        d.rois.push_back(roi);
      }
    }
  }
  // [retrieval]
  s.retrieval.grid = static_cast<int>(r.Integer("retrieval.grid", 16, 8192, 256, ""));
  s.retrieval.pitch = r.OptionalQuantity("retrieval.pitch", Dimension::kLength, Between(0.1e-6, 1e-2));
  s.retrieval.algorithm = r.Choice("retrieval.algorithm", {"gs", "lbfgs"}, "lbfgs", "");
  s.retrieval.iterations = static_cast<int>(r.Integer("retrieval.iterations", 1, 100000, 300, ""));
  // [simulation]
  s.simulation.pupil_samples = static_cast<int>(r.Integer("simulation.pupil_samples", 32, 4096, 256, ""));
  s.simulation.pixel_oversample = static_cast<int>(r.Integer("simulation.pixel_oversample", 1, 8, 2, ""));
  s.simulation.noise_seed = static_cast<std::uint64_t>(
      r.Integer("simulation.noise_seed", 0, std::numeric_limits<long long>::max(), 1, ""));
  // [calibration]: one entry per channel (the count is checked by DeriveLayout).
  {
    CalibrationConfig& c = s.calibration;
    auto list = [&](const char* key, Dimension dim, Range range, std::vector<double>* out) {
      if (auto v = r.Get(key)) *out = AsQuantityList(*v, dim, range, 1, 16);
    };
    list("calibration.z_offset", Dimension::kLength, Between(-0.1, 0.1), &c.z_offset);
    list("calibration.shift_x", Dimension::kDimensionless, Between(-1e4, 1e4), &c.shift_x);
    list("calibration.shift_y", Dimension::kDimensionless, Between(-1e4, 1e4), &c.shift_y);
    list("calibration.rotation", Dimension::kAngle, Between(-M_PI, M_PI), &c.rotation);
    list("calibration.pixel_scale", Dimension::kDimensionless, Between(0.5, 2.0), &c.pixel_scale);
    list("calibration.flux", Dimension::kDimensionless, Between(0.01, 100.0), &c.flux);
  }
  // [design]
  s.design.max_scale = r.Quantity("design.max_scale", Dimension::kDimensionless, Between(1.0, 1e3),
                                  5.0, "");
  if (auto v = r.Get("design.target_z_eff")) {
    s.design.target_z_eff = AsQuantityList(*v, Dimension::kLength, Any(), 1, 16);
  }
  s.design.target_tolerance = r.Quantity("design.target_tolerance", Dimension::kDimensionless,
                                         {0.0, 0.5, true, false}, 0.01, "");
  if (auto v = r.Get("design.glass_choices")) {
    s.design.glass_choices = AsQuantityList(*v, Dimension::kDimensionless, Between(1.0, 4.0), 1, 16);
  }
  s.design.min_cube_size = r.Quantity("design.min_cube_size", Dimension::kLength, NonNegative(),
                                      0.0, "");
  r.Finish();
  return s;
}

// The scene key whose location best explains a layout problem.
Origin LocateLayoutKey(const Document& doc, const std::string& key) {
  // "detector.roi[2]" -> element 2 of the detector.roi array, etc.
  const size_t bracket = key.find('[');
  const std::string base = key.substr(0, bracket);
  auto it = doc.leaves.find(base);
  if (it != doc.leaves.end()) {
    if (bracket != std::string::npos) {
      const int index = std::stoi(key.substr(bracket + 1)) - 1;
      if (const auto* a = it->second.node->as_array(); a && index >= 0 && index < int(a->size())) {
        return OriginOf((*a)[index], it->second.origin.file);
      }
    }
    return it->second.origin;
  }
  const std::string section = base.substr(0, base.find('.'));
  if (auto s = doc.sections.find(section); s != doc.sections.end()) return s->second;
  return Origin{doc.top_file, 1, 1};
}

Scene Finalise(Document& doc, const std::vector<std::string>& overrides, RoiRule rois) {
  for (const std::string& o : overrides) doc.ApplyOverride(o);
  Reader reader(doc);
  Scene scene = ReadScene(reader);
  scene.source_path = doc.top_file;
  if (scene.name.empty()) scene.name = fs::path(doc.top_file).stem().string();
  SensorLayout layout;
  try {
    layout = DeriveLayout(scene);
  } catch (const LayoutError& e) {
    Fail(LocateLayoutKey(doc, e.key()), e.what());
  }
  if (rois == RoiRule::kMustFit && !layout.roi_problems.empty()) {
    Fail(LocateLayoutKey(doc, "detector.size"),
         Concat(layout.roi_problems.front(), "; give the channels room (a larger detector.size, a smaller "
                "detector.roi_margin, or places of their own in detector.roi); `nlcs design` shows the layout"));
  }
  // The retrieval grid (free-space frame = relay pupil) must hold the beam with room to diffract.
  const double pitch = scene.retrieval.pitch.value_or(scene.detector.pixel_pitch);
  const double extent = scene.retrieval.grid * pitch;
  if (extent < 1.5 * scene.relay.beam_diameter) {
    Fail(LocateLayoutKey(doc, doc.leaves.count("retrieval.pitch") ? "retrieval.pitch" : "retrieval.grid"),
         Concat("the retrieval grid spans ", scene.retrieval.grid, " x ", pitch * 1e6, " um = ",
                extent * 1e3, " mm, less than 1.5x the ", scene.relay.beam_diameter * 1e3,
                " mm beam; raise retrieval.pitch (e.g. \"16 um\") or retrieval.grid"));
  }
  return scene;
}

}  // namespace

Scene LoadScene(const std::string& path, const std::vector<std::string>& overrides, RoiRule rois) {
  Document doc;
  std::vector<std::string> stack;
  doc.LoadFile(path, stack, nullptr);
  return Finalise(doc, overrides, rois);
}

Scene ParseSceneText(std::string_view text, const std::string& origin,
                     const std::vector<std::string>& overrides, const std::string& base_dir,
                     RoiRule rois) {
  Document doc;
  doc.LoadText(text, origin, base_dir);
  return Finalise(doc, overrides, rois);
}

}  // namespace nlcs
