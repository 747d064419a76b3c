#include "scene/sources.h"

#include <toml++/toml.h>

#include <algorithm>
#include <filesystem>

namespace nlcs {
namespace {

namespace fs = std::filesystem;

void Collect(const fs::path& path, std::vector<std::string>* files, std::vector<fs::path>* seen) {
  std::error_code ec;
  const fs::path key = fs::weakly_canonical(path, ec);
  const fs::path& id = ec ? path : key;
  if (std::find(seen->begin(), seen->end(), id) != seen->end()) return;
  seen->push_back(id);
  files->push_back(path.string());
  if (!fs::is_regular_file(path, ec)) return;
  toml::table table;
  try {
    table = toml::parse_file(path.string());
  } catch (const toml::parse_error&) {
    return;
  }
  const toml::array* includes = table["include"].as_array();
  if (includes == nullptr) return;
  for (const toml::node& item : *includes) {
    const std::optional<std::string> name = item.value<std::string>();
    if (!name) continue;
    const fs::path resolved =
        fs::path(*name).is_absolute() ? fs::path(*name) : path.parent_path() / *name;
    Collect(resolved, files, seen);
  }
}

}  // namespace

std::vector<std::string> SceneSourceFiles(const std::string& path) {
  std::vector<std::string> files;
  std::vector<fs::path> seen;
  Collect(path, &files, &seen);
  return files;
}

}  // namespace nlcs
