#include "sweep/study.h"

#include <toml++/toml.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"
#include "scene/parse.h"
#include "scene/schema.h"
#include "scene/units.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;

constexpr std::uintmax_t kMaxStudyBytes = 1u << 20;  // a study is a page of text
constexpr size_t kMaxPoints = 1000000;               // a study beyond this is a mistake

// "file:line:col" of a node (toml++ keeps source positions).
std::string Where(const toml::node& node, const std::string& file) {
  const toml::source_region& s = node.source();
  return Concat(file, ":", s.begin.line, ":", s.begin.column);
}

[[noreturn]] void Fail(const std::string& where, const std::string& message) {
  throw SceneError(OneLine(Concat(where, ": ", message)));
}

// A double as TOML that parses back to the same value ("1e+05", "0.5", "3.0").
std::string TomlDouble(double v) {
  std::string s = ShortestText(v);
  if (s.find_first_of(".e") == std::string::npos && std::isfinite(v)) s += ".0";
  return s;
}

std::string ShowNode(const toml::node& node) {
  std::ostringstream out;
  node.visit([&](const auto& n) { out << n; });
  return out.str();
}

class StudyReader {
 public:
  StudyReader(const toml::table& root, std::string file) : root_(root), file_(std::move(file)) {}

  const std::string& file() const { return file_; }

  // Every key of `table` must be one of `known`.
  void OnlyKeys(const toml::table& table, std::initializer_list<const char*> known,
                const std::string& name) const {
    for (const auto& [k, v] : table) {
      bool ok = false;
      std::string list;
      for (const char* n : known) {
        ok = ok || k.str() == n;
        list += list.empty() ? n : Concat(", ", n);
      }
      if (!ok) {
        Fail(Where(v, file_), Concat("unknown key ", name.empty() ? "" : name + ".", k.str(),
                                     " (known: ", list, ")"));
      }
    }
  }

  const toml::table& Table(const toml::node& node, const std::string& key) const {
    const toml::table* t = node.as_table();
    if (t == nullptr) Fail(Where(node, file_), Concat(key, ": expected a table {...}"));
    return *t;
  }

  long long Integer(const toml::node& node, const std::string& key, long long min) const {
    const auto* i = node.as_integer();
    if (i == nullptr)
      Fail(Where(node, file_), Concat(key, " = ", ShowNode(node), ": expected an integer"));
    if (i->get() < min)
      Fail(Where(node, file_), Concat(key, " = ", i->get(), ": must be >= ", min));
    return i->get();
  }

  std::string String(const toml::node& node, const std::string& key) const {
    const auto* s = node.as_string();
    if (s == nullptr)
      Fail(Where(node, file_), Concat(key, " = ", ShowNode(node), ": expected a string"));
    return s->get();
  }

  // A number, or a quantity with a unit of `spec`'s dimension, in SI.
  double Number(const toml::node& node, const std::string& key, const KeySpec& spec) const {
    if (const auto* i = node.as_integer()) return static_cast<double>(i->get());
    if (const auto* f = node.as_floating_point()) {
      if (!std::isfinite(f->get())) Fail(Where(node, file_), Concat(key, ": must be finite"));
      return f->get();
    }
    if (const auto* s = node.as_string()) {
      try {
        return ParseQuantity(s->get(), spec.dimension);
      } catch (const InvalidArgument& e) {
        Fail(Where(node, file_), Concat(key, " = \"", s->get(), "\": ", e.what()));
      }
    }
    Fail(Where(node, file_), Concat(key, " = ", ShowNode(node),
                                    ": expected a number or a quantity "
                                    "such as \"60 mm\""));
  }

 private:
  const toml::table& root_;
  std::string file_;
};

// The schema row of a simple scene key, or nullptr.
const KeySpec* FindKey(const std::string& key) {
  for (const KeySpec& spec : SceneSchema()) {
    if (spec.key == key && !spec.InArrayEntry()) return &spec;
  }
  return nullptr;
}

// The scene's own message for an unknown key (with its "did you mean"),
// by trying it as an override of the base scene.
std::string UnknownKeyMessage(const Study& study, const std::string& key,
                              const std::string& value) {
  std::vector<std::string> probe = study.overrides;
  probe.push_back(key + "=" + value);
  try {
    LoadScene(study.scene_path, probe);
  } catch (const SceneError& e) {
    const std::string m = e.what();
    const size_t at = m.find("unknown key");
    if (at != std::string::npos) return m.substr(at);
    if (const size_t s = m.find("is a section"); s != std::string::npos) {
      return m.substr(m.rfind(": ", s) + 2);
    }
  }
  return Concat("unknown key ", key);
}

AxisValue ValueOf(const toml::node& node, const KeySpec& spec, const StudyReader& r,
                  const std::string& name) {
  AxisValue v;
  v.toml = ShowNode(node);
  v.text = v.toml;
  if (const auto* s = node.as_string()) {
    v.text = s->get();
    if (spec.type == ValueType::kQuantity) {
      try {
        v.number = ParseQuantity(s->get(), spec.dimension);
      } catch (const InvalidArgument&) {
        // The scene refuses it when the point runs; its error names the value.
      }
    }
  } else if (const auto* i = node.as_integer()) {
    v.number = static_cast<double>(i->get());
  } else if (const auto* f = node.as_floating_point()) {
    v.number = f->get();
    v.toml = TomlDouble(f->get());
    v.text = v.toml;
  } else if (node.is_boolean()) {
    v.number = node.as_boolean()->get() ? 1.0 : 0.0;
  } else if (!node.is_array()) {
    Fail(Where(node, r.file()), Concat(name, ": expected a value of scene key ", spec.key));
  }
  return v;
}

AxisValue NumberValue(double x, const KeySpec& spec) {
  AxisValue v;
  if (spec.type == ValueType::kInteger) {
    const long long n = std::llround(x);
    v.toml = std::to_string(n);
    v.number = static_cast<double>(n);
  } else {
    v.toml = TomlDouble(x);
    v.number = x;
  }
  v.text = v.toml;
  return v;
}

StudyAxis ReadAxis(const toml::table& t, const toml::node& node, Study& study, const StudyReader& r,
                   size_t index) {
  const std::string name = Concat("axis[", index + 1, "]");
  r.OnlyKeys(t, {"key", "values", "range", "log"}, name);
  StudyAxis axis;
  axis.where = Where(node, r.file());
  const toml::node* key = t.get("key");
  if (key == nullptr)
    Fail(axis.where, Concat(name, ": missing key = \"section.key\", the scene key it varies"));
  axis.key = r.String(*key, name + ".key");
  axis.where = Where(*key, r.file());
  const KeySpec* spec = FindKey(axis.key);
  int given = 0;
  for (const char* k : {"values", "range", "log"}) given += t.contains(k) ? 1 : 0;
  if (given != 1) {
    Fail(axis.where, Concat(name, " (", axis.key,
                            "): give exactly one of values = [...], range = "
                            "{from, to, count} or log = {from, to, count}"));
  }
  if (spec == nullptr) {
    const toml::node* first = nullptr;
    if (const auto* values = t.get("values");
        values && values->is_array() && !values->as_array()->empty()) {
      first = values->as_array()->get(0);
    }
    Fail(axis.where,
         Concat(name, ": ", UnknownKeyMessage(study, axis.key, first ? ShowNode(*first) : "0")));
  }
  if (spec->type != ValueType::kInteger && spec->type != ValueType::kQuantity &&
      !t.contains("values")) {
    Fail(axis.where,
         Concat(name, " (", axis.key, "): range and log need a numeric key; give values = [...]"));
  }
  axis.unit = spec->type == ValueType::kQuantity || spec->type == ValueType::kQuantityList
                  ? SiUnit(spec->dimension)
                  : "";
  if (const toml::node* values = t.get("values")) {
    const toml::array* a = values->as_array();
    if (a == nullptr || a->empty()) {
      Fail(Where(*values, r.file()), Concat(name, ".values: expected a non-empty array [...]"));
    }
    for (size_t i = 0; i < a->size(); ++i) {
      axis.values.push_back(ValueOf(*a->get(i), *spec, r, Concat(name, ".values[", i + 1, "]")));
    }
    return axis;
  }
  const bool log = t.contains("log");
  const char* what = log ? "log" : "range";
  const toml::node& range_node = *t.get(what);
  const std::string rname = Concat(name, ".", what);
  const toml::table& range = r.Table(range_node, rname);
  r.OnlyKeys(range, {"from", "to", "count"}, rname);
  for (const char* k : {"from", "to", "count"}) {
    if (!range.contains(k)) Fail(Where(range_node, r.file()), Concat(rname, ": missing ", k));
  }
  const double from = r.Number(*range.get("from"), rname + ".from", *spec);
  const double to = r.Number(*range.get("to"), rname + ".to", *spec);
  const long long count = r.Integer(*range.get("count"), rname + ".count", 1);
  if (count > 100000)
    Fail(Where(*range.get("count"), r.file()),
         Concat(rname, ".count = ", count, ": at most 100000"));
  if (log && (from <= 0 || to <= 0)) {
    Fail(Where(range_node, r.file()), Concat(rname, ": from and to must be > 0 for a log range"));
  }
  axis.log = log;
  for (long long i = 0; i < count; ++i) {
    const double u = count == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(count - 1);
    // Powers of ten stay exact: 10^(5 + 1) is 1e6, not its neighbour.
    const double x =
        log ? std::pow(10.0, std::log10(from) + u * (std::log10(to) - std::log10(from)))
            : from + u * (to - from);
    axis.values.push_back(NumberValue(i == count - 1 ? to : x, *spec));
  }
  return axis;
}

// [calibrate] of a calibrate study: its keys, each checked where it is
// written; the nominal overrides against the base scene.
void ReadCalibration(const toml::table& t, Study& study, const StudyReader& r) {
  const std::string& path = r.file();
  r.OnlyKeys(t, {"amplitude", "max_pokes", "global_evaluations", "local_evaluations", "nominal"},
             "calibrate");
  StudyCalibration& c = study.calibration;
  if (const toml::node* a = t.get("amplitude")) {
    KeySpec length;
    length.dimension = Dimension::kLength;
    c.amplitude = r.Number(*a, "calibrate.amplitude", length);
    if (!(c.amplitude > 0)) {
      Fail(Where(*a, path), Concat("calibrate.amplitude = ", ShowNode(*a),
                                   ": must be > 0 (DM surface per push-pull, e.g. \"100 nm\")"));
    }
  }
  if (const toml::node* n = t.get("max_pokes")) {
    c.max_pokes = static_cast<int>(r.Integer(*n, "calibrate.max_pokes", 1));
  }
  if (const toml::node* n = t.get("global_evaluations")) {
    c.global_evaluations = static_cast<int>(r.Integer(*n, "calibrate.global_evaluations", 0));
  }
  if (const toml::node* n = t.get("local_evaluations")) {
    c.local_evaluations = static_cast<int>(r.Integer(*n, "calibrate.local_evaluations", 1));
  }
  for (const auto& [key, most] : std::initializer_list<std::pair<const char*, long long>>{
           {"max_pokes", 10000}, {"global_evaluations", 1000000}, {"local_evaluations", 1000000}}) {
    if (const toml::node* n = t.get(key); n && n->as_integer()->get() > most) {
      Fail(Where(*n, path),
           Concat("calibrate.", key, " = ", n->as_integer()->get(), ": at most ", most));
    }
  }
  const toml::node* nominal = t.get("nominal");
  if (nominal == nullptr) return;
  const toml::table& n = r.Table(*nominal, "calibrate.nominal");
  std::vector<std::pair<std::string, std::string>> where;  // override, where
  for (const auto& [k, v] : n) {
    if (v.is_table()) {
      Fail(Where(v, path), Concat("calibrate.nominal.", k.str(), ": write the full key, e.g. \"",
                                  k.str(), ".key\" = value (quoted, with its dots)"));
    }
    c.nominal.push_back(Concat(k.str(), "=", ShowNode(v)));
    where.emplace_back(c.nominal.back(), Where(v, path));
  }
  std::vector<std::string> overrides = study.overrides;
  overrides.insert(overrides.end(), c.nominal.begin(), c.nominal.end());
  try {
    LoadScene(study.scene_path, overrides);
  } catch (const SceneError& e) {
    const std::string m = e.what();
    for (const auto& [o, at] : where) {
      const std::string prefix = "--set " + o + ": ";
      if (m.rfind(prefix, 0) == 0) Fail(at, Concat("calibrate.nominal: ", m.substr(prefix.size())));
    }
    Fail(Where(*nominal, path), Concat("calibrate.nominal: ", m));
  }
}

// A calibrate study's base scene has what the fit needs: a DM to poke and
// a thin lens whose focal length is fitted.
void CheckCalibrable(const Study& study, const std::string& where) {
  const Scene scene = LoadScene(study.scene_path, study.overrides);
  if (!scene.dm.enabled) {
    Fail(where, Concat("command = \"calibrate\": the scene ", study.scene_path,
                       " has no [dm] to poke; add one or choose another command"));
  }
  if (!scene.lens.focal_length) {
    Fail(where, Concat("command = \"calibrate\": the scene ", study.scene_path,
                       " has no lens.focal_length to fit; give one"));
  }
}

}  // namespace

std::string ShortestText(double v) {
  char buffer[64];
  const auto r = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, r.ptr);
}

std::string HashText(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a 64-bit offset basis
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

Study LoadStudy(const std::string& path, const std::vector<std::string>& cli_overrides) {
  const std::string text = ReadRegularFile(path, "study file", kMaxStudyBytes);
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    Fail(Concat(path, ":", e.source().begin.line, ":", e.source().begin.column),
         std::string(e.description()));
  }
  StudyReader r(root, path);
  Study study;
  study.path = path;
  r.OnlyKeys(root, {"study", "axis", "set", "calibrate"}, "");
  const toml::node* study_node = root.get("study");
  if (study_node == nullptr) {
    Fail(Concat(path, ":1:1"), "missing [study] table (with scene = \"SCENE.toml\")");
  }
  const toml::table& s = r.Table(*study_node, "study");
  r.OnlyKeys(s, {"scene", "command", "combine", "seeds", "seed_keys", "frames"}, "study");
  const toml::node* scene = s.get("scene");
  if (scene == nullptr)
    Fail(Where(*study_node, path),
         "study.scene: missing; the base scene file, relative to the study file");
  const std::string scene_rel = r.String(*scene, "study.scene");
  study.scene_path = fs::path(scene_rel).is_absolute()
                         ? scene_rel
                         : (fs::path(path).parent_path() / scene_rel).lexically_normal().string();
  if (study.scene_path.empty()) study.scene_path = scene_rel;
  if (const toml::node* c = s.get("command")) {
    study.command = r.String(*c, "study.command");
    bool known = false;
    for (const char* k : kStudyCommands) known = known || study.command == k;
    if (!known) {
      Fail(Where(*c, path), Concat("study.command = \"", study.command,
                                   "\": must be \"run\", \"design\", \"loop\" or \"calibrate\""));
    }
  }
  if (const toml::node* c = s.get("combine")) {
    const std::string combine = r.String(*c, "study.combine");
    if (combine != "cross" && combine != "zip") {
      Fail(Where(*c, path),
           Concat("study.combine = \"", combine, "\": must be \"cross\" or \"zip\""));
    }
    study.zip = combine == "zip";
  }
  if (const toml::node* f = s.get("frames")) {
    study.frames = static_cast<int>(r.Integer(*f, "study.frames", 1));
  }
  std::vector<std::string> seed_where;
  if (const toml::node* k = s.get("seed_keys")) {
    const toml::array* a = k->as_array();
    if (a == nullptr || a->empty())
      Fail(Where(*k, path), "study.seed_keys: expected a non-empty array of scene keys");
    study.seed_keys.clear();
    for (size_t i = 0; i < a->size(); ++i) {
      study.seed_keys.push_back(r.String(*a->get(i), Concat("study.seed_keys[", i + 1, "]")));
      seed_where.push_back(Where(*a->get(i), path));
    }
  }
  if (const toml::node* seeds = s.get("seeds")) {
    if (const toml::array* a = seeds->as_array()) {
      if (a->empty()) Fail(Where(*seeds, path), "study.seeds: expected at least one seed");
      std::set<std::int64_t> seen;
      for (size_t i = 0; i < a->size(); ++i) {
        const long long seed = r.Integer(*a->get(i), Concat("study.seeds[", i + 1, "]"), 0);
        if (!seen.insert(seed).second) {
          Fail(Where(*a->get(i), path),
               Concat("study.seeds[", i + 1, "] = ", seed, ": given twice"));
        }
        study.seeds.push_back(seed);
      }
    } else if (const toml::table* t = seeds->as_table()) {
      r.OnlyKeys(*t, {"from", "count"}, "study.seeds");
      if (!t->contains("from") || !t->contains("count")) {
        Fail(Where(*seeds, path), "study.seeds: expected {from = FIRST, count = N}");
      }
      const long long from = r.Integer(*t->get("from"), "study.seeds.from", 0);
      const long long count = r.Integer(*t->get("count"), "study.seeds.count", 1);
      if (count > 100000) Fail(Where(*t->get("count"), path), "study.seeds.count: at most 100000");
      for (long long i = 0; i < count; ++i) study.seeds.push_back(from + i);
    } else {
      Fail(Where(*seeds, path), "study.seeds: expected [1, 2, 3] or {from = 1, count = 10}");
    }
  }
  // [set], in file order, then --set: each "key=value" as the scene's --set takes it.
  std::vector<std::pair<std::string, std::string>> set_where;  // override, where
  if (const toml::node* set = root.get("set")) {
    const toml::table& t = r.Table(*set, "set");
    for (const auto& [k, v] : t) {
      if (v.is_table()) {
        Fail(Where(v, path), Concat("set.", k.str(), ": write the full key, e.g. \"", k.str(),
                                    ".key\" = value (quoted, with its dots)"));
      }
      study.overrides.push_back(Concat(k.str(), "=", ShowNode(v)));
      set_where.emplace_back(study.overrides.back(), Where(v, path));
    }
  }
  for (const std::string& o : cli_overrides) study.overrides.push_back(o);
  // The base scene with the fixed overrides: a [set] entry it refuses is
  // named by its place in the study file.
  std::string base_toml;
  try {
    base_toml =
        SceneToToml(LoadScene(study.scene_path, study.overrides,
                              study.command == "design" ? RoiRule::kReport : RoiRule::kMustFit));
  } catch (const SceneError& e) {
    const std::string m = e.what();
    for (const auto& [o, where] : set_where) {
      const std::string prefix = "--set " + o + ": ";
      if (m.rfind(prefix, 0) == 0) Fail(where, Concat("set: ", m.substr(prefix.size())));
    }
    Fail(Where(*scene, path), Concat("study.scene: ", m));
  }
  if (const toml::node* c = root.get("calibrate")) {
    if (study.command != "calibrate") {
      Fail(Where(*c, path),
           Concat("calibrate: only for command = \"calibrate\" (this study's is \"", study.command,
                  "\")"));
    }
    ReadCalibration(r.Table(*c, "calibrate"), study, r);
  }
  if (study.command == "calibrate") CheckCalibrable(study, Where(*s.get("command"), path));
  for (size_t i = 0; i < study.seed_keys.size(); ++i) {
    const KeySpec* spec = FindKey(study.seed_keys[i]);
    if (spec == nullptr || spec->type != ValueType::kInteger) {
      const std::string where = seed_where.empty() ? Where(*study_node, path) : seed_where[i];
      Fail(where, Concat("study.seed_keys: ", study.seed_keys[i],
                         spec ? " is not an integer key"
                              : Concat(" ", UnknownKeyMessage(study, study.seed_keys[i], "1"))));
    }
  }
  if (const toml::node* axes = root.get("axis")) {
    const toml::array* a = axes->as_array();
    if (a == nullptr)
      Fail(Where(*axes, path), "axis: write each axis as [[axis]] with key and values");
    std::set<std::string> keys;
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node& n = *a->get(i);
      study.axes.push_back(ReadAxis(r.Table(n, Concat("axis[", i + 1, "]")), n, study, r, i));
      if (!keys.insert(study.axes.back().key).second) {
        Fail(study.axes.back().where,
             Concat("axis[", i + 1, "]: ", study.axes.back().key, " is already an axis"));
      }
      for (const std::string& k : study.seed_keys) {
        if (k == study.axes.back().key) {
          Fail(study.axes.back().where,
               Concat("axis[", i + 1, "]: ", k, " is a seed key; vary it with study.seeds"));
        }
      }
    }
  }
  if (study.zip) {
    for (const StudyAxis& axis : study.axes) {
      if (axis.values.size() != study.axes.front().values.size()) {
        Fail(axis.where, Concat("combine = \"zip\": axis ", axis.key, " has ", axis.values.size(),
                                " values, axis ", study.axes.front().key, " has ",
                                study.axes.front().values.size(), "; zipped axes need as many"));
      }
    }
  }
  size_t combos = study.axes.empty() ? 1 : (study.zip ? study.axes.front().values.size() : 1);
  if (!study.zip) {
    for (const StudyAxis& axis : study.axes) {
      combos *= axis.values.size();
      if (combos > kMaxPoints) break;
    }
  }
  if (combos * std::max<size_t>(1, study.seeds.size()) > kMaxPoints) {
    Fail(Where(*study_node, path),
         Concat("the study has more than ", kMaxPoints, " points; split it"));
  }
  // What decides the results: the base scene, resolved, and each point's overrides.
  std::ostringstream canonical;
  canonical << "command=" << study.command << "\nframes=" << study.frames << "\n";
  if (study.command == "calibrate") {
    const StudyCalibration& c = study.calibration;
    canonical << "calibrate: amplitude=" << ShortestText(c.amplitude)
              << " max_pokes=" << c.max_pokes << " global_evaluations=" << c.global_evaluations
              << " local_evaluations=" << c.local_evaluations << " nominal:";
    for (const std::string& o : c.nominal) canonical << " " << o;
    canonical << "\n";
  }
  canonical << base_toml;
  for (const StudyPoint& p : ExpandPoints(study)) {
    canonical << "\npoint " << p.index << ":";
    for (const std::string& o : p.overrides) canonical << " " << o;
  }
  study.canonical = canonical.str();
  return study;
}

std::vector<StudyPoint> ExpandPoints(const Study& study) {
  std::vector<std::vector<size_t>> combos;
  if (study.axes.empty()) {
    combos.push_back({});
  } else if (study.zip) {
    for (size_t i = 0; i < study.axes.front().values.size(); ++i) {
      combos.push_back(std::vector<size_t>(study.axes.size(), i));
    }
  } else {
    std::vector<size_t> at(study.axes.size(), 0);
    bool done = false;
    while (!done) {
      combos.push_back(at);
      done = true;
      for (size_t k = study.axes.size(); k-- > 0;) {  // the last axis varies fastest
        if (++at[k] < study.axes[k].values.size()) {
          done = false;
          break;
        }
        at[k] = 0;
      }
    }
  }
  std::vector<StudyPoint> points;
  const size_t num_seeds = std::max<size_t>(1, study.seeds.size());
  for (const std::vector<size_t>& combo : combos) {
    for (size_t s = 0; s < num_seeds; ++s) {
      StudyPoint p;
      p.index = static_cast<int>(points.size());
      p.value_index = combo;
      p.overrides = study.overrides;
      for (size_t a = 0; a < study.axes.size(); ++a) {
        p.overrides.push_back(study.axes[a].key + "=" + study.axes[a].values[combo[a]].toml);
      }
      if (!study.seeds.empty()) {
        p.seed = study.seeds[s];
        for (const std::string& k : study.seed_keys) p.overrides.push_back(Concat(k, "=", *p.seed));
      }
      points.push_back(std::move(p));
    }
  }
  return points;
}

}  // namespace nlcs
