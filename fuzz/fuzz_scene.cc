// Scene files with includes and overrides (scene/parse.h LoadScene,
// ParseSceneText), and the promise that SceneToToml parses back to the same
// scene.
//
// The input is a bundle of text files:
//   <main.toml text>
//   #%% common/base.toml        <- starts the file common/base.toml
//   <its text>
//   #%% ../other.toml           <- names are relative to main.toml's folder
// Each "#%% NAME" line (a TOML comment, so the whole bundle is also a valid
// scene) starts a file; the text before the first is main.toml, written two
// folders deep in the scratch folder so that "../" includes stay inside it.
// A name that leaves the scratch folder is skipped. In main.toml, a line
// "#%set KEY=VALUE" adds a --set override, and "#%report" loads with
// RoiRule::kReport (as `nlcs design` does).
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "scene/parse.h"

namespace fs = std::filesystem;
using namespace nlcs;

namespace {

// Drops the first line ("# ... Generated from PATH"), which names the source.
std::string Body(const std::string& toml) {
  const size_t eol = toml.find('\n');
  return eol == std::string::npos ? toml : toml.substr(eol + 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& root = fuzz::ScratchDir("scene");
  fuzz::ClearDir(root);
  const fs::path top = fs::path(root) / "a" / "b";
  const std::string main_path = (top / "main.toml").string();

  const std::string_view bundle(reinterpret_cast<const char*>(data), size);
  std::vector<std::pair<std::string, std::string>> files = {{"main.toml", ""}};
  std::vector<std::string> overrides;
  RoiRule rule = RoiRule::kMustFit;
  size_t pos = 0;
  while (pos < bundle.size()) {
    size_t eol = bundle.find('\n', pos);
    if (eol == std::string_view::npos) eol = bundle.size();
    const std::string_view line = bundle.substr(pos, eol - pos);
    pos = eol + 1;
    if (line.rfind("#%% ", 0) == 0) {
      files.emplace_back(std::string(line.substr(4, 64)), "");
      continue;
    }
    if (files.size() == 1 && line.rfind("#%set ", 0) == 0 && overrides.size() < 8) {
      overrides.emplace_back(line.substr(6));
    }
    if (files.size() == 1 && line == "#%report") rule = RoiRule::kReport;
    std::string& text = files.back().second;
    text.append(line);
    if (eol < bundle.size()) text += '\n';
  }
  for (const auto& [name, text] : files) {
    const fs::path p = (top / name).lexically_normal();
    if (p.string().rfind(root + "/", 0) == 0 && p.has_filename())
      fuzz::WriteBytes(p.string(), text);  // else not written
  }

  fuzz::Guard([&] {
    const Scene scene = LoadScene(main_path, overrides, rule);
    // The resolved scene must parse back, to the same scene.
    const std::string toml = SceneToToml(scene);
    Scene again;
    try {
      again = ParseSceneText(toml, "resolved.toml", {}, top.string(), rule);
    } catch (const InputError& e) {
      fuzz::Finding(std::string("SceneToToml does not parse back: ") + e.what());
    }
    if (Body(SceneToToml(again)) != Body(toml)) {
      fuzz::Finding("SceneToToml parsed back gives another scene:\n" + Body(toml) + "\n----\n" +
                    Body(SceneToToml(again)));
    }
  });
  // The same main text from memory (includes still resolve from its folder).
  fuzz::Guard([&] { ParseSceneText(files[0].second, "main.toml", overrides, top.string(), rule); });
  return 0;
}
