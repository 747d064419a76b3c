#include "scene/internal/document.h"

#include <algorithm>
#include <filesystem>

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"

namespace nlcs::scene_internal {
namespace {

namespace fs = std::filesystem;

std::unique_ptr<toml::table> ParseToml(std::string_view text, const std::string& origin) {
  try {
    return std::make_unique<toml::table>(toml::parse(text, origin));
  } catch (const toml::parse_error& e) {
    Origin where{origin, static_cast<int>(e.source().begin.line),
                 static_cast<int>(e.source().begin.column)};
    Fail(where, Concat("TOML syntax error: ", e.description()));
  }
}

std::string FileName(const std::string& path) { return fs::path(path).filename().string(); }

}  // namespace

void SceneDocument::LoadFile(const std::string& path) { LoadIncluded(path, nullptr, path); }

void SceneDocument::LoadText(std::string_view text, const std::string& origin,
                             const std::optional<std::string>& include_dir) {
  if (text.size() > kMaxSceneBytes) {
    throw SceneError(Concat(origin, ": scene text is ", text.size(),
                            " bytes; a scene is text of at "
                            "most ",
                            kMaxSceneBytes, " bytes (16 MiB)"));
  }
  bytes_ += text.size();
  Compose(ParseToml(text, origin), origin, include_dir);
}

void SceneDocument::LoadIncluded(const std::string& path, const Located* site,
                                 const std::string& as_written) {
  // Every failure names the file, and the include entry that asked for it.
  const auto fail = [&](const std::string& problem) -> void {
    if (site == nullptr) throw SceneError(OneLine(problem));
    Fail(site->origin, Concat("include '", as_written, "': ", problem));
  };
  const std::string what = site == nullptr ? "scene file" : "included scene file";
  std::uintmax_t size = 0;
  try {
    size = RequireRegularFile(path, what);
  } catch (const IoError& e) {
    fail(e.what());
  }
  std::error_code ec;
  const fs::path canonical = fs::canonical(path, ec);
  if (ec) fail(Concat(path, ": ", what, " cannot be resolved (", ec.message(), ")"));
  const std::string id = canonical.string();
  if (std::find(stack_.begin(), stack_.end(), id) != stack_.end()) {
    std::string chain;
    for (const std::string& s : stack_) chain += FileName(s) + " -> ";
    Fail(site->origin,
         Concat("include loop: ", chain, FileName(id), "; remove one of the includes"));
  }
  // A diamond or a repeated include composes the file once, at its first include.
  if (composed_.count(id)) return;
  if (composed_.size() + 1 > kMaxSceneFiles) {
    fail(Concat("the scene's include tree holds more than ", kMaxSceneFiles,
                " files; compose fewer, larger files"));
  }
  const auto too_much = [&](std::uintmax_t more) {
    if (bytes_ + more > kMaxSceneBytes) {
      fail(Concat(path, ": the scene and its includes exceed ", kMaxSceneBytes,
                  " bytes (16 MiB) of text; a scene is a few kilobytes: is it the right file?"));
    }
  };
  if (size <= kMaxSceneBytes) too_much(size);  // a larger file: ReadRegularFile says so
  std::string text;
  try {
    text = ReadRegularFile(path, what, kMaxSceneBytes);
  } catch (const IoError& e) {
    fail(e.what());
  }
  too_much(text.size());  // it may have grown since
  bytes_ += text.size();
  composed_.insert(id);
  stack_.push_back(id);
  Compose(ParseToml(text, path), path, fs::path(path).parent_path().string());
  stack_.pop_back();
}

void SceneDocument::Compose(std::unique_ptr<toml::table> table, const std::string& file,
                            const std::optional<std::string>& include_dir) {
  if (top_file.empty()) top_file = file;
  if (include_dir) folders.emplace(file, *include_dir);
  if (const toml::node* inc = table->get("include")) {
    const Located v{inc, OriginOf(*inc, file), "include"};
    if (!include_dir) {
      v.Reject(Concat("a scene read from ", file,
                      " cannot include files (a stored scene is "
                      "self-contained); load the scene from its file instead"));
    }
    const KeySpec& spec = SchemaKey("include");
    const toml::array& list = AsArray(v, spec.size.min, spec.size.max);
    for (size_t i = 0; i < list.size(); ++i) {
      const Located item = Element(v, list, i);
      const std::string name = AsString(item);
      const fs::path resolved =
          fs::path(name).is_absolute() ? fs::path(name) : fs::path(*include_dir) / name;
      LoadIncluded(resolved.string(), &item, name);
    }
  }
  Flatten(*table, "", file);
  tables_.push_back(std::move(table));
}

void SceneDocument::Flatten(const toml::table& table, const std::string& prefix,
                            const std::string& file) {
  for (const auto& [k, node] : table) {
    const std::string key = prefix.empty() ? std::string(k.str()) : Concat(prefix, ".", k.str());
    if (key == "include") continue;
    if (const toml::table* sub = node.as_table()) {
      sections[key] = OriginOf(node, file);
      Flatten(*sub, key, file);
    } else {
      leaves.insert_or_assign(key,
                              Located{&node, OriginOf(node, file), key, KeyOrigin(k, node, file)});
    }
  }
}

void SceneDocument::ApplyOverride(const std::string& assignment) {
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
  if (key == "include") {
    Fail(origin, "include cannot be set with --set; write it at the top of the scene file");
  }
  for (const auto& [existing, _] : leaves) {
    if (existing.rfind(key + ".", 0) == 0) {
      Fail(origin, Concat("'", key, "' is a section; set one of its keys, e.g. ", existing));
    }
  }
  // A TOML value if it parses as one ("500 mm" needs quotes in TOML), else the raw text as a
  // string.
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

}  // namespace nlcs::scene_internal
