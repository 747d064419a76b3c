#include "scene/internal/values.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "core/format.h"

namespace nlcs::scene_internal {

std::string Origin::Describe() const {
  if (from_override || line == 0) return file;
  return Concat(file, ":", line, ":", column);
}

Origin OriginOf(const toml::node& node, const std::string& fallback) {
  const toml::source_region& src = node.source();
  Origin o;
  o.file = src.path ? *src.path : fallback;
  o.line = static_cast<int>(src.begin.line);
  o.column = static_cast<int>(src.begin.column);
  o.from_override = o.file.rfind("--set ", 0) == 0;
  return o;
}

Origin KeyOrigin(const toml::key& key, const toml::node& node, const std::string& fallback) {
  Origin o = OriginOf(node, fallback);
  if (key.source().begin.line > 0) {
    o.line = static_cast<int>(key.source().begin.line);
    o.column = static_cast<int>(key.source().begin.column);
  }
  return o;
}

void Fail(const Origin& where, const std::string& message) {
  throw SceneError(OneLine(Concat(where.Describe(), ": ", message)));
}

namespace {

void ShowInto(const toml::node& node, std::ostringstream& out) {
  if (const auto* str = node.as_string()) {
    out << '"' << str->get() << '"';
  } else if (const auto* array = node.as_array()) {
    out << '[';
    for (size_t i = 0; i < array->size(); ++i) {
      if (i) out << ", ";
      ShowInto((*array)[i], out);
    }
    out << ']';
  } else if (const auto* table = node.as_table()) {
    out << '{';
    bool first = true;
    for (const auto& [k, v] : *table) {
      out << (first ? "" : ", ") << k.str() << " = ";
      ShowInto(v, out);
      first = false;
    }
    out << '}';
  } else if (const auto* f = node.as_floating_point()) {
    out << FormatQuantity(f->get(),
                          Dimension::kDimensionless);  // shortest exact form: 1e+15, 0.999999
  } else {
    node.visit([&](const auto& n) { out << n; });
  }
}

}  // namespace

std::string Show(const toml::node& node) {
  std::ostringstream out;
  ShowInto(node, out);
  std::string s = OneLine(out.str());
  if (s.size() > 60) {
    s.resize(57);
    s += "...";
  }
  return s;
}

void Located::Reject(const std::string& rule) const {
  Fail(origin, Concat(key, " = ", Show(*node), ": ", rule));
}

// ------------------------------------------------------------- suggestions

namespace {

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

}  // namespace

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

// ------------------------------------------------------------- typed values

namespace {

std::string Expectation(Dimension dim) {
  if (dim == Dimension::kDimensionless) return "a number";
  return Concat("a ", DimensionName(dim), " (a number in ", SiUnit(dim),
                " or a string with a unit: ", UnitList(dim), ")");
}

}  // namespace

double AsQuantity(const Located& v, Dimension dim, const Range& range) {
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
  if (!range.Contains(value)) v.Reject(range.Rule(dim));
  return value;
}

long long AsInteger(const Located& v, const IntRange& range) {
  const auto* i = v.node->as_integer();
  if (i == nullptr) v.Reject("expected an integer");
  if (i->get() < range.min || i->get() > range.max) {
    v.Reject(Concat("must be in [", range.min, ", ", range.max, "]"));
  }
  return i->get();
}

bool AsBool(const Located& v) {
  const auto* b = v.node->as_boolean();
  if (b == nullptr) v.Reject("expected true or false");
  return b->get();
}

std::string AsString(const Located& v) {
  const auto* s = v.node->as_string();
  if (s == nullptr) v.Reject("expected a string");
  return s->get();
}

std::string AsChoice(const Located& v, const std::vector<std::string_view>& allowed) {
  const auto* s = v.node->as_string();
  std::string list;
  for (std::string_view a : allowed) list += Concat(list.empty() ? "\"" : ", \"", a, "\"");
  if (s == nullptr) v.Reject(Concat("expected a string, one of ", list));
  if (std::find(allowed.begin(), allowed.end(), s->get()) == allowed.end()) {
    v.Reject(Concat("must be one of ", list));
  }
  return s->get();
}

const toml::array& AsArray(const Located& v, size_t min_size, size_t max_size) {
  const auto* a = v.node->as_array();
  if (a == nullptr) v.Reject("expected an array [...]");
  if (a->size() < min_size || a->size() > max_size) {
    v.Reject(Concat("must have ",
                    min_size == max_size ? Concat(min_size) : Concat(min_size, " to ", max_size),
                    " elements, has ", a->size()));
  }
  return *a;
}

Located Element(const Located& array_value, const toml::array& array, size_t i) {
  const toml::node& n = array[i];
  return {&n, OriginOf(n, array_value.origin.file), Concat(array_value.key, "[", i + 1, "]")};
}

std::vector<double> AsQuantityList(const Located& v, Dimension dim, const Range& range,
                                   size_t min_size, size_t max_size) {
  const toml::array& a = AsArray(v, min_size, max_size);
  std::vector<double> out;
  for (size_t i = 0; i < a.size(); ++i) out.push_back(AsQuantity(Element(v, a, i), dim, range));
  return out;
}

double ReadQuantity(const Located& v, const KeySpec& spec) {
  return AsQuantity(v, spec.dimension, spec.range);
}

long long ReadInteger(const Located& v, const KeySpec& spec) {
  return AsInteger(v, spec.int_range);
}

std::vector<double> ReadQuantityList(const Located& v, const KeySpec& spec, size_t count) {
  const bool exact = spec.size.count != Count::kRange;
  return AsQuantityList(v, spec.dimension, spec.range, exact ? count : spec.size.min,
                        exact ? count : spec.size.max);
}

// ------------------------------------------------------------- inline tables

TableReader::TableReader(const Located& v, std::string_view prefix) : v_(v), prefix_(prefix) {
  table_ = v.node->as_table();
  if (table_ == nullptr) v.Reject("expected a table {...}");
}

const KeySpec& TableReader::Spec(std::string_view name) const {
  return SchemaKey(Concat(prefix_, ".", name));
}

std::optional<Located> TableReader::Get(std::string_view name) {
  known_.insert(Concat(v_.key, ".", name));
  const toml::node* n = table_->get(name);
  if (n == nullptr) return std::nullopt;
  used_.insert(std::string(name));
  return Located{n, OriginOf(*n, v_.origin.file), Concat(v_.key, ".", name)};
}

Located TableReader::Require(std::string_view name) {
  if (auto v = Get(name)) return *v;
  Fail(v_.origin, Concat("missing required key ", v_.key, ".", name, " (", Spec(name).doc, ")"));
}

void TableReader::Finish() const {
  for (const auto& [k, n] : *table_) {
    if (used_.count(std::string(k.str()))) continue;
    const std::string full = Concat(v_.key, ".", k.str());
    Fail(KeyOrigin(k, n, v_.origin.file), Concat("unknown key ", full, Suggest(full, known_)));
  }
}

}  // namespace nlcs::scene_internal
