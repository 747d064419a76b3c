#include "fuzz/fuzz_util.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <typeinfo>

namespace nlcs::fuzz {
namespace fs = std::filesystem;

void Finding(const std::string& what) {
  std::fprintf(stderr, "nlcs fuzz finding: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

namespace {
std::string* scratch = nullptr;
void RemoveScratch() {
  std::error_code ec;
  if (scratch != nullptr) fs::remove_all(*scratch, ec);
}
}  // namespace

const std::string& ScratchDir(std::string_view name) {
  if (scratch != nullptr) return *scratch;
  std::error_code ec;
  // NLCS_FUZZ_SCRATCH (fuzz/run.sh sets it) holds the folder even when a
  // finding aborts the process before it can remove it.
  const char* chosen = std::getenv("NLCS_FUZZ_SCRATCH");
  fs::path base = chosen != nullptr ? chosen : "/dev/shm";  // memory: a file per input
  if (::access(base.c_str(), W_OK) != 0) base = fs::temp_directory_path();
  const fs::path dir = base / ("nlcs-fuzz-" + std::string(name) + "-" + std::to_string(::getpid()));
  fs::remove_all(dir, ec);
  if (!fs::create_directories(dir, ec)) {
    std::fprintf(stderr, "nlcs fuzz: cannot create %s: %s\n", dir.c_str(), ec.message().c_str());
    std::abort();
  }
  scratch = new std::string(dir.string());
  std::atexit(RemoveScratch);
  return *scratch;
}

void ClearDir(const std::string& dir) {
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) fs::remove_all(e.path(), ec);
}

bool WriteBytes(const std::string& path, std::string_view bytes) {
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  return static_cast<bool>(out);
}

std::string Bytes::Text(std::size_t n) {
  const std::size_t take = std::min(n, remaining());
  std::string out(reinterpret_cast<const char*>(data_ + pos_), take);
  pos_ += take;
  return out;
}

}  // namespace nlcs::fuzz
