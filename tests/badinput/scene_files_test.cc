// Every broken scene in tests/scenes/bad/ must give one line naming
// file:line:column and what is wrong. Each file's header says what to expect:
//   # expect: <text the message must contain>
//   # line: <line of the error>        (in this file), or
//   # at: <file>:<line>                (in another file of bad/)
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "core/error.h"
#include "scene/parse.h"

namespace fs = std::filesystem;
using namespace nlcs;

namespace {
struct Expectation {
  std::string text;
  std::string file;
  int line = 0;
};

Expectation ReadHeader(const fs::path& path) {
  std::ifstream in(path);
  Expectation e;
  e.file = path.string();
  std::string line;
  while (std::getline(in, line) && line.rfind("#", 0) == 0) {
    if (line.rfind("# expect: ", 0) == 0) e.text = line.substr(10);
    if (line.rfind("# line: ", 0) == 0) e.line = std::stoi(line.substr(8));
    if (line.rfind("# at: ", 0) == 0) {
      const std::string at = line.substr(6);
      const size_t colon = at.rfind(':');
      e.file = (path.parent_path() / at.substr(0, colon)).string();
      e.line = std::stoi(at.substr(colon + 1));
    }
  }
  return e;
}
}  // namespace

TEST_CASE("at least 25 broken scenes each give one clear line with file:line:column") {
  const fs::path dir = fs::path(NLCS_SOURCE_DIR) / "tests/scenes/bad";
  int count = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    const Expectation e = ReadHeader(entry.path());
    CAPTURE(entry.path().filename().string());
    REQUIRE_FALSE(e.text.empty());
    REQUIRE(e.line > 0);
    std::string message;
    try {
      LoadScene(entry.path().string());
    } catch (const SceneError& error) {
      message = error.what();
    }
    CAPTURE(message);
    ++count;
    CHECK(message.find(e.text) != std::string::npos);
    CHECK(message.find('\n') == std::string::npos);
    // Starts with the file, the expected line and a column.
    const std::regex where("^" + std::regex_replace(e.file, std::regex(R"([.^$|()\[\]{}*+?\\])"),
                                                    R"(\$&)") +
                           ":" + std::to_string(e.line) + ":[0-9]+: ");
    CHECK(std::regex_search(message, where));
  }
  CHECK(count >= 25);
}

TEST_CASE("command-line overrides: bad assignments, unknown keys, bad values") {
  const std::string scene = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/minimal.toml";
  auto message = [&](const std::string& assignment) {
    try {
      LoadScene(scene, {assignment});
    } catch (const SceneError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK(message("lens.focal_length") ==
        "--set lens.focal_length: expected section.key=value (for example --set "
        "lens.focal_length=\"500 mm\")");
  CHECK(message("lens.focal_lenght=0.5") ==
        "--set lens.focal_lenght=0.5: unknown key lens.focal_lenght (did you mean "
        "lens.focal_length?)");
  CHECK(message("lens.focal_length=\"-5 mm\"") ==
        "--set lens.focal_length=\"-5 mm\": lens.focal_length = \"-5 mm\": must be > 0 m");
  CHECK(message("lens=3") == "--set lens=3: 'lens' is a section; set one of its keys, e.g. "
                             "lens.focal_length");
}

TEST_CASE("a missing or unreadable scene file is one line naming it") {
  try {
    LoadScene("/nonexistent/scene.toml");
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(std::string(e.what()) == "/nonexistent/scene.toml: scene file does not exist");
  }
}
