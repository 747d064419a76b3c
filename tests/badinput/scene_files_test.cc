// Every broken scene in tests/scenes/bad/ must give one line naming
// file:line:column and what is wrong. Each file's header says what to expect:
//   # expect: <text the message must contain>
//   # line: <line of the error>        (in this file), or
//   # at: <file>:<line>                (in another file of bad/)
#include <doctest/doctest.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "core/error.h"
#include "scene/parse.h"
#include "test_util.h"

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
        "--set lens.focal_length=\"-5 mm\": lens.focal_length = \"-5 mm\": must be in [1e-06, "
        "1000] m");
  CHECK(message("retrieval.misfit=\"poisson\"") ==
        "--set retrieval.misfit=\"poisson\": retrieval.misfit = \"poisson\": must be one of \"amplitude\", "
        "\"likelihood\"");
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

// ------------------------------------------------------ files and includes

namespace {

using Folder = test::ScratchFolder;
void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string LoadError(const std::string& path) {
  try {
    LoadScene(path);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

const std::string kMinimal = std::string(NLCS_SOURCE_DIR) + "/tests/scenes/minimal.toml";

}  // namespace

TEST_CASE("a FIFO, a device, a folder or a link loop is refused as a scene or an include") {
  Folder dir("scene-files-special");
  REQUIRE(::mkfifo((dir / "pipe.toml").c_str(), 0600) == 0);
  fs::create_directory(dir / "folder.toml");
  fs::create_symlink(dir / "loop-b.toml", dir / "loop-a.toml");
  fs::create_symlink(dir / "loop-a.toml", dir / "loop-b.toml");
  // A character device like /dev/zero (1, 5), made here; only root may.
  const bool device = ::mknod((dir / "zero.toml").c_str(), S_IFCHR | 0600, makedev(1, 5)) == 0;
  if (!device) MESSAGE("not root: the device case is skipped");

  struct Case {
    const char* name;
    const char* what;  // what RequireRegularFile says of it
  };
  const std::string not_regular = ", not a regular file; give the path of a file";
  std::vector<Case> cases = {{"pipe.toml", "is a FIFO (named pipe)"},
                             {"folder.toml", "is a folder"},
                             {"loop-a.toml", "is a loop of symbolic links"}};
  if (device) cases.push_back({"zero.toml", "is a character device"});
  for (const Case& c : cases) {
    CAPTURE(c.name);
    const std::string tail =
        Concat(c.what, std::string(c.what).find("loop") == std::string::npos ? not_regular : "");
    // As the scene itself: the path and what it is.
    CHECK(LoadError(dir / c.name) == Concat(dir / c.name, ": scene file ", tail));
    // As an include: the include entry's file:line:column, the name as written, the path.
    Write(dir / "top.toml", Concat("include = [\"", kMinimal, "\", \"", c.name, "\"]\n"));
    CHECK(LoadError(dir / "top.toml") == Concat(dir / "top.toml", ":1:", 16 + kMinimal.size(),
                                                ": include '", c.name, "': ", dir / c.name,
                                                ": included scene file ", tail));
  }
}

TEST_CASE("an include tree is capped at 256 files and 16 MiB, with a message at the include") {
  Folder dir("scene-files-caps");
  // A chain of 300 distinct files: the 257th include is refused.
  for (int k = 0; k < 300; ++k) {
    Write(dir / Concat("f", k, ".toml"), Concat("include = [\"f", k + 1, ".toml\"]\n"));
  }
  Write(dir / "f300.toml", "");
  const std::string chain = LoadError(dir / "f0.toml");
  CAPTURE(chain);
  CHECK(chain.rfind(Concat(dir / "f255.toml", ":1:12: include 'f256.toml': the scene's include tree "
                           "holds more than 256 files"), 0) == 0);
  // Two files of 9 MiB each (comments): each is allowed, together they are not.
  const std::string comment = "#" + std::string(9u << 20, 'x') + "\n";
  Write(dir / "big1.toml", comment);
  Write(dir / "big2.toml", comment);
  Write(dir / "two.toml", Concat("include = [\"", kMinimal, "\", \"big1.toml\", \"big2.toml\"]\n"));
  const std::string bytes = LoadError(dir / "two.toml");
  CAPTURE(bytes.substr(0, 300));
  CHECK(bytes.find("include 'big2.toml': ") != std::string::npos);
  CHECK(bytes.find("the scene and its includes exceed 16777216 bytes (16 MiB)") != std::string::npos);
  // One file over 16 MiB, as the scene itself.
  Write(dir / "huge.toml", "#" + std::string(17u << 20, 'x') + "\n");
  CHECK(LoadError(dir / "huge.toml").find("scene file is 17825794 bytes; nlcs reads at most 16777216") !=
        std::string::npos);
}

TEST_CASE("a missing include names the include entry and the path it looked for") {
  Folder dir("scene-files-missing");
  Write(dir / "top.toml", "include = [\"nope.toml\"]\n");
  CHECK(LoadError(dir / "top.toml") ==
        Concat(dir / "top.toml", ":1:12: include 'nope.toml': ", dir / "nope.toml",
               ": included scene file does not exist"));
}

TEST_CASE("include cannot be set on the command line") {
  std::string message;
  try {
    LoadScene(kMinimal, {"include=[\"x.toml\"]"});
  } catch (const SceneError& e) {
    message = e.what();
  }
  CHECK(message == "--set include=[\"x.toml\"]: include cannot be set with --set; write it at the top "
                   "of the scene file");
}
