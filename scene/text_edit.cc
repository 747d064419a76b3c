#include "scene/text_edit.h"

#include <algorithm>
#include <filesystem>
#include <optional>
#include <sstream>
#include <toml++/toml.h>

#include "core/error.h"

namespace nlcs {

std::vector<std::string> SplitSceneLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string JoinSceneLines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

std::string TrimBlanks(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

std::string SceneTableOf(const std::string& line) {
  const std::string t = TrimBlanks(line);
  if (t.size() < 3 || t[0] != '[' || t[1] == '[') return "";
  const size_t close = t.find(']');
  if (close == std::string::npos) return "";
  return TrimBlanks(t.substr(1, close - 1));
}

namespace {
bool IsAnyHeader(const std::string& line) {
  const std::string t = TrimBlanks(line);
  return !t.empty() && t[0] == '[';
}
}  // namespace

void RemoveSceneTable(std::vector<std::string>& lines, const std::string& table) {
  for (size_t i = 0; i < lines.size(); ++i) {
    if (SceneTableOf(lines[i]) != table) continue;
    size_t end = i + 1;
    while (end < lines.size() && !IsAnyHeader(lines[end])) ++end;
    lines.erase(lines.begin() + i, lines.begin() + end);
    return;
  }
}

bool ReplaceSceneValue(std::vector<std::string>& lines, const std::string& origin,
                       const std::string& table, const std::string& key, const std::string& value) {
  const std::string text = JoinSceneLines(lines);
  toml::table doc;
  try {
    doc = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    throw SceneError(Concat(origin, ":", e.source().begin.line, ":", e.source().begin.column,
                            ": ", e.description()));
  }
  const toml::node* node = doc.at_path(table.empty() ? key : table + "." + key).node();
  if (!node) return false;
  const toml::source_region& r = node->source();
  if (r.begin.line == 0 || r.end.line == 0) return false;
  const size_t b_line = r.begin.line - 1, e_line = r.end.line - 1;
  const std::string head = lines[b_line].substr(0, r.begin.column - 1);
  const std::string tail = lines[e_line].substr(std::min<size_t>(r.end.column - 1, lines[e_line].size()));
  lines.erase(lines.begin() + b_line + 1, lines.begin() + e_line + 1);
  lines[b_line] = head + value + tail;
  return true;
}

void RemoveSceneInlineTable(std::vector<std::string>& lines, const std::string& origin,
                            const std::string& path) {
  toml::table doc;
  try {
    doc = toml::parse(JoinSceneLines(lines), origin);
  } catch (const toml::parse_error&) {
    return;  // reported by ReplaceSceneValue / the caller's parse back
  }
  const toml::node* node = doc.at_path(path).node();
  if (!node || !node->is_table() || !node->as_table()->is_inline()) return;
  const toml::source_region& r = node->source();
  if (r.begin.line == 0) return;
  lines.erase(lines.begin() + (r.begin.line - 1), lines.begin() + r.end.line);
}

void AddToSceneTable(std::vector<std::string>& lines, const std::string& table,
                     const std::string& assignment) {
  for (size_t i = 0; i < lines.size(); ++i) {
    if (SceneTableOf(lines[i]) == table) {
      lines.insert(lines.begin() + i + 1, assignment);
      return;
    }
  }
  lines.push_back("");
  lines.push_back("[" + table + "]");
  lines.push_back(assignment);
}

bool RebaseSceneIncludes(std::vector<std::string>& lines, const std::string& origin,
                         const std::string& from_dir, const std::string& to_dir) {
  namespace fs = std::filesystem;
  toml::table doc;
  try {
    doc = toml::parse(JoinSceneLines(lines), origin);
  } catch (const toml::parse_error&) {
    return false;  // reported by the caller's parse back
  }
  const toml::array* includes = doc["include"].as_array();
  if (!includes) return false;
  const fs::path from = fs::weakly_canonical(from_dir), to = fs::weakly_canonical(to_dir);
  if (from == to) return false;
  std::string value = "[";
  bool changed = false;
  for (size_t i = 0; i < includes->size(); ++i) {
    const std::optional<std::string> entry = includes->get(i)->value<std::string>();
    if (!entry) return false;  // not a list of paths: the scene reader reports it
    std::string path = *entry;
    if (fs::path(path).is_relative()) {
      const fs::path moved = (from / path).lexically_normal().lexically_relative(to);
      if (!moved.empty()) {
        changed |= moved.string() != path;
        path = moved.string();
      }
    }
    std::ostringstream quoted;
    quoted << toml::value<std::string>(path);
    value += (i ? ", " : "") + quoted.str();
  }
  if (!changed) return false;
  return ReplaceSceneValue(lines, origin, "", "include", value + "]");
}

std::string OverrideValueText(const std::string& value) {
  // As SceneDocument::ApplyOverride reads it.
  try {
    (void)toml::parse("value = " + value, std::string_view("--set"));
    return value;
  } catch (const toml::parse_error&) {
    std::ostringstream out;
    out << toml::value<std::string>(value);
    return out.str();
  }
}

}  // namespace nlcs
