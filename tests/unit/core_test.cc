// The core layer: error tiers, one-line messages, warnings, and files that
// are read bounded and written without ever destroying what the user had.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/files.h"
#include "core/log.h"
#include "test_util.h"

using namespace nlcs;
namespace fs = std::filesystem;

namespace {

using Folder = test::ScratchFolder;
constexpr auto Read = test::ReadText;
std::string ErrorOf(auto&& call) { return test::MessageOf<IoError>(call); }
void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }
// Collects warnings while alive.
struct Warnings {
  std::vector<std::string> lines;
  WarningHandler previous;
  Warnings() : previous(SetWarningHandler([this](const std::string& m) { lines.push_back(m); })) {}
  ~Warnings() { SetWarningHandler(previous); }
};

}  // namespace

TEST_CASE("errors: input errors and bugs are separate tiers") {
  CHECK_THROWS_AS(throw SceneError("x"), InputError);
  CHECK_THROWS_AS(throw IoError("x"), InputError);
  CHECK_THROWS_AS(throw HardwareError("x"), InputError);
  CHECK_THROWS_AS(throw InvalidArgument("x"), InputError);
  CHECK_THROWS_AS(throw UsageError("x"), InputError);
  bool caught_as_input = false;
  try {
    NLCS_CHECK(1 + 1 == 3, "arithmetic ", 42);
  } catch (const InputError&) {
    caught_as_input = true;
  } catch (const InternalError& e) {
    const std::string m = e.what();
    CHECK(m.find("core_test.cc") != std::string::npos);
    CHECK(m.find("arithmetic 42") != std::string::npos);
    CHECK(m.find("bug") != std::string::npos);
  }
  CHECK_FALSE(caught_as_input);
}

TEST_CASE("OneLine folds line breaks and control characters into single spaces") {
  CHECK(OneLine("a\nb") == "a b");
  CHECK(OneLine("  HDF5: Thu Dec 17 10:00:00 2026\n\n") == "HDF5: Thu Dec 17 10:00:00 2026");
  CHECK(OneLine("x\r\n\ty   z") == "x y z");
  CHECK(OneLine("") == "");
}

TEST_CASE("warnings reach the installed handler as one line") {
  Warnings w;
  Warn("first\nsecond");
  REQUIRE(w.lines.size() == 1);
  CHECK(w.lines[0] == "first second");
}

TEST_CASE("inputs: only bounded regular files are read") {
  Folder dir("core-inputs");
  Write(dir / "scene.toml", "name = \"x\"\n");
  CHECK(ReadRegularFile(dir / "scene.toml", "scene file", 1024) == "name = \"x\"\n");
  CHECK(ErrorOf([&] { ReadRegularFile(dir / "scene.toml", "scene file", 4); }).find("at most 4 bytes") !=
        std::string::npos);
  CHECK(ErrorOf([&] { RequireRegularFile(dir / "missing.toml", "scene file"); }).find("does not exist") !=
        std::string::npos);
  CHECK(ErrorOf([&] { RequireRegularFile(dir.path.string(), "scene file"); }).find("a folder") !=
        std::string::npos);
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  // Would block forever if opened for reading without a writer.
  CHECK(ErrorOf([&] { ReadRegularFile(dir / "fifo", "scene file", 1024); }).find("FIFO") != std::string::npos);
  fs::create_symlink(dir / "loop-b", dir / "loop-a");
  fs::create_symlink(dir / "loop-a", dir / "loop-b");
  CHECK(ErrorOf([&] { RequireRegularFile(dir / "loop-a", "scene file"); }).find("loop of symbolic links") !=
        std::string::npos);
}

TEST_CASE("outputs: never a device, never an input, never an existing file without overwrite") {
  Folder dir("core-outputs");
  // A character device of the test's own (as root; the same node type as /dev/null).
  const std::string device = dir / "null";
  const bool have_device = ::mknod(device.c_str(), S_IFCHR | 0600, makedev(1, 3)) == 0;
  if (have_device) {
    CHECK(ErrorOf([&] { WriteFileAtomically({device, true}, "x"); }).find("character device") !=
          std::string::npos);
    struct stat st {};
    REQUIRE(::stat(device.c_str(), &st) == 0);
    CHECK(S_ISCHR(st.st_mode));  // still the device
  }
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  CHECK(ErrorOf([&] { WriteFileAtomically({dir / "fifo", true}, "x"); }).find("FIFO") != std::string::npos);
  CHECK(ErrorOf([&] { WriteFileAtomically({dir.path.string(), true}, "x"); }).find("a folder") !=
        std::string::npos);

  const std::string input = dir / "scene.toml";
  Write(input, "original");
  const std::string via_link = dir / "link.toml";
  fs::create_symlink(input, via_link);
  CHECK(ErrorOf([&] { WriteFileAtomically({input, true, {input}}, "x"); }).find("is also an input") !=
        std::string::npos);
  CHECK(ErrorOf([&] { WriteFileAtomically({via_link, true, {input}}, "x"); }).find("is also an input") !=
        std::string::npos);
  CHECK(ErrorOf([&] { WriteFileAtomically({input, false}, "x"); }).find("--force") != std::string::npos);
  CHECK(Read(input) == "original");

  CHECK(ErrorOf([&] { WriteFileAtomically({dir / "no-such-folder/out.txt"}, "x"); }).find("does not exist") !=
        std::string::npos);

  // Overwrite replaces a regular file, and a link to one is written through.
  WriteFileAtomically({via_link, true}, "replaced");
  CHECK(fs::is_symlink(via_link));
  CHECK(Read(input) == "replaced");
  const std::string fresh = dir / "fresh.txt";
  WriteFileAtomically({fresh}, "new");
  CHECK(Read(fresh) == "new");
  for (const auto& e : fs::directory_iterator(dir.path)) {
    CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);
  }
}

TEST_CASE("outputs: an abandoned write leaves the target as it was") {
  Folder dir("core-abandoned");
  const std::string target = dir / "result.h5";
  Write(target, "old");
  std::string temporary;
  {
    AtomicFile file({target, true});
    temporary = file.temporary_path();
    Write(temporary, "half");
    CHECK(fs::exists(temporary));
  }  // no Commit: an exception unwinding
  CHECK_FALSE(fs::exists(temporary));
  CHECK(Read(target) == "old");
}

TEST_CASE("outputs: a killed run's leftover is removed, a live writer is refused") {
  Folder dir("core-leftovers");
  const std::string target = dir / "run.h5";
  // A leftover of a dead process (no lock held).
  const std::string leftover = target + ".tmp.999999999";
  Write(leftover, "partial");
  Warnings w;
  WriteFileAtomically({target}, "done");
  CHECK_FALSE(fs::exists(leftover));
  REQUIRE(w.lines.size() == 1);
  CHECK(w.lines[0].find(leftover) != std::string::npos);

  // A live writer in a child process holds its temporary's lock.
  int ready[2], release[2];
  REQUIRE(::pipe(ready) == 0);
  REQUIRE(::pipe(release) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    AtomicFile file({target, true});
    char c = 1;
    (void)!::write(ready[1], &c, 1);
    (void)!::read(release[0], &c, 1);
    ::_exit(0);  // never commits; the leftover is the parent's to see
  }
  char c = 0;
  REQUIRE(::read(ready[0], &c, 1) == 1);
  CHECK(ErrorOf([&] { WriteFileAtomically({target, true}, "second"); }).find("is writing it now") !=
        std::string::npos);
  CHECK(Read(target) == "done");
  (void)!::write(release[1], &c, 1);
  int status = 0;
  ::waitpid(child, &status, 0);
  for (int fd : {ready[0], ready[1], release[0], release[1]}) ::close(fd);
}

TEST_CASE("CommitNew never replaces a file that appeared meanwhile") {
  Folder dir("core-commit-new");
  const std::string target = dir / "pokes.h5";
  AtomicFile file(OutputTarget{target});
  Write(file.temporary_path(), "mine");
  Write(target, "someone else's");
  CHECK_THROWS_AS(file.CommitNew(), IoError);
  CHECK(Read(target) == "someone else's");
}

TEST_CASE("FileLock: a second holder is refused with the file's name") {
  Folder dir("core-lock");
  const std::string journal = dir / "pokes.h5";
  Write(journal, "journal");
  const FileLock first(journal, "poke file");
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    try {
      FileLock second(journal, "poke file");
      ::_exit(0);
    } catch (const IoError& e) {
      ::_exit(std::string(e.what()).find("in use by another nlcs process") != std::string::npos ? 3 : 1);
    }
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 3);
}
