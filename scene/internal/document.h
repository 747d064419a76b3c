// A scene document: a top-level TOML file (or text) composed with its
// includes and the command line's --set overrides, flattened to dotted keys
// (last wins). Internal to scene/.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "scene/internal/values.h"

namespace nlcs::scene_internal {

// Bounds on what one scene may read. A scene is text of a few kilobytes;
// these stop a pathological include tree long before memory or time does.
inline constexpr std::uintmax_t kMaxSceneBytes = 16u << 20;  // one file, and all files together
inline constexpr size_t kMaxSceneFiles = 256;                // distinct files of an include tree

class SceneDocument {
 public:
  // The file at `path` and, recursively, its includes (each distinct file
  // composed once, at its first include).
  void LoadFile(const std::string& path);
  // Scene text held in memory; `include_dir` is where its includes resolve,
  // none = an `include` is an error (a stored scene must be self-contained).
  void LoadText(std::string_view text, const std::string& origin,
                const std::optional<std::string>& include_dir);
  // "section.key=value"; last wins.
  void ApplyOverride(const std::string& assignment);

  // Every leaf (arrays are leaves, an array of tables too), by dotted key.
  std::map<std::string, Located> leaves;
  std::map<std::string, Origin> sections;  // where each [table] starts
  // The folder each file's relative paths (includes, dm.plugin) resolve
  // against, by the file name its origins carry; text without one is absent.
  std::map<std::string, std::string> folders;
  std::string top_file;

 private:
  // `site`: the include entry that names the file (nullptr for the top file).
  void LoadIncluded(const std::string& path, const Located* site, const std::string& as_written);
  void Compose(std::unique_ptr<toml::table> table, const std::string& file,
               const std::optional<std::string>& include_dir);
  void Flatten(const toml::table& table, const std::string& prefix, const std::string& file);

  std::vector<std::unique_ptr<toml::table>> tables_;  // keeps the nodes of `leaves` alive
  std::vector<std::string> stack_;                    // canonical paths being composed
  std::set<std::string> composed_;                    // canonical paths already composed
  std::uintmax_t bytes_ = 0;
};

}  // namespace nlcs::scene_internal
