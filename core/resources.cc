#include "core/resources.h"

#include <malloc.h>
#include <sys/mman.h>
#include <sys/statvfs.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace nlcs {
namespace {

// The first number in the file, if it holds one ("max" is no number).
std::optional<double> ReadNumber(const std::string& path) {
  std::ifstream in(path);
  double value = 0.0;
  if (in >> value && value >= 0.0) return value;
  return std::nullopt;
}

// The process's cgroup v2 folder ("0::/some/path" in /proc/self/cgroup).
std::string CgroupV2Folder() {
  std::ifstream in("/proc/self/cgroup");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("0::", 0) == 0) return "/sys/fs/cgroup" + line.substr(3);
  }
  return "/sys/fs/cgroup";
}

// What the cgroup's limit leaves, if a limit is set.
std::optional<double> CgroupRoom() {
  const std::string v2 = CgroupV2Folder();
  for (const auto& [limit, usage] :
       {std::pair{v2 + "/memory.max", v2 + "/memory.current"},
        std::pair{std::string("/sys/fs/cgroup/memory/memory.limit_in_bytes"),
                  std::string("/sys/fs/cgroup/memory/memory.usage_in_bytes")}}) {
    const std::optional<double> max = ReadNumber(limit);
    // cgroup v1 reports "no limit" as a number near 2^63.
    if (!max || *max > 1e18) continue;
    return std::max(0.0, *max - ReadNumber(usage).value_or(0.0));
  }
  return std::nullopt;
}

std::string List(const std::vector<std::string>& drivers) {
  std::string text;
  for (const std::string& d : drivers) text += (text.empty() ? "" : ", ") + d;
  return text;
}

}  // namespace

void ResourceEstimate::Then(const ResourceEstimate& next) {
  memory_bytes = std::max(memory_bytes, next.memory_bytes);
  disk_bytes += next.disk_bytes;
  drivers.insert(drivers.end(), next.drivers.begin(), next.drivers.end());
  disk_drivers.insert(disk_drivers.end(), next.disk_drivers.begin(), next.disk_drivers.end());
}

void ResourceEstimate::With(const ResourceEstimate& other) {
  memory_bytes += other.memory_bytes;
  disk_bytes += other.disk_bytes;
  drivers.insert(drivers.end(), other.drivers.begin(), other.drivers.end());
  disk_drivers.insert(disk_drivers.end(), other.disk_drivers.begin(), other.disk_drivers.end());
}

void KeepLargeArraysOnHugePages(std::size_t reserve_bytes) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  (void)reserve_bytes;
#else
  // glibc's ceiling for the mmap threshold is 32 MiB on 64-bit.
  constexpr std::size_t kThreshold = std::size_t{32} << 20;
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  if (mallopt(M_MMAP_THRESHOLD, static_cast<int>(kThreshold)) != 1) return;
  // Freed memory is kept (a command's peak is short-lived and it exits), the
  // reserve above all: a heap trimmed and grown again by brk() is a new
  // mapping, without the advice.
  mallopt(M_TRIM_THRESHOLD, static_cast<int>(std::min<std::size_t>(2 * reserve_bytes + 2 * kThreshold, 1u << 30)));
  // Grow the heap by the reserve in blocks under the threshold (so they come
  // from the heap, one after the other), advise huge pages over the span,
  // and give the blocks back to the heap's top.
  std::vector<void*> blocks;
  const std::size_t block = kThreshold - 4096;
  for (std::size_t got = 0; got < reserve_bytes; got += block) {
    void* p = std::malloc(block);
    if (p == nullptr) break;
    blocks.push_back(p);
  }
  if (!blocks.empty()) {
    auto [lo, hi] = std::minmax_element(blocks.begin(), blocks.end());
    const std::uintptr_t begin = (reinterpret_cast<std::uintptr_t>(*lo) + kHugePage - 1) & ~(kHugePage - 1);
    const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(*hi) + block) & ~(kHugePage - 1);
    // Without transparent huge pages (EINVAL) the heap is simply kept.
    if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
  }
  for (void* p : blocks) std::free(p);
#endif
}

std::optional<double> AvailableMemoryBytes() {
  std::optional<double> available;
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kib = 0.0;
  std::string unit;
  while (in >> key >> kib) {
    std::getline(in, unit);
    if (key == "MemAvailable:") {
      available = kib * 1024.0;
      break;
    }
  }
  if (const std::optional<double> room = CgroupRoom()) {
    available = available ? std::min(*available, *room) : *room;
  }
  return available;
}

std::optional<double> FreeDiskBytes(const std::string& path) {
  // The path itself if it exists, else the nearest folder above it that does.
  std::filesystem::path at =
      path.empty() ? std::filesystem::path(".") : std::filesystem::path(path);
  for (int depth = 0; depth < 256; ++depth) {
    struct statvfs fs {};
    if (::statvfs(at.c_str(), &fs) == 0) {
      return static_cast<double>(fs.f_bavail) * static_cast<double>(fs.f_frsize);
    }
    if (errno != ENOENT || !at.has_parent_path() || at.parent_path() == at) break;
    at = at.parent_path();
  }
  if (!at.is_absolute()) {
    struct statvfs fs {};
    if (::statvfs(".", &fs) == 0)
      return static_cast<double>(fs.f_bavail) * static_cast<double>(fs.f_frsize);
  }
  return std::nullopt;
}

std::string FormatBytes(double bytes) {
  static const char* const kUnits[] = {"bytes", "kB", "MB", "GB", "TB", "PB", "EB"};
  int unit = 0;
  while (bytes >= 1000.0 && unit < 6) {
    bytes /= 1000.0;
    ++unit;
  }
  char text[32];
  if (unit == 0) {
    std::snprintf(text, sizeof text, "%.0f bytes", bytes);
  } else {
    std::snprintf(text, sizeof text, "%.3g %s", bytes, kUnits[unit]);
  }
  return text;
}

void CheckResources(const ResourceEstimate& estimate, std::string_view what,
                    const std::string& output_path, bool force) {
  NLCS_CHECK(std::isfinite(estimate.memory_bytes) && estimate.memory_bytes >= 0.0 &&
                 std::isfinite(estimate.disk_bytes) && estimate.disk_bytes >= 0.0,
             "resource estimate of ", what, ": ", estimate.memory_bytes, " / ",
             estimate.disk_bytes);
  if (force) return;
  const auto named = [](const std::vector<std::string>& list) {
    return list.empty() ? std::string() : Concat(" (", List(list), ")");
  };
  const auto advice = [](const std::vector<std::string>& list) {
    return list.empty() ? "make the job smaller" : "lower them";
  };
  if (const std::optional<double> memory = AvailableMemoryBytes();
      memory && estimate.memory_bytes > *memory) {
    throw InvalidArgument(Concat(what, " needs about ", FormatBytes(estimate.memory_bytes),
                                 " of memory", named(estimate.drivers), ", this machine has ",
                                 FormatBytes(*memory), " available: ", advice(estimate.drivers),
                                 ", or give --force to run it anyway"));
  }
  if (estimate.disk_bytes > 0.0) {
    if (const std::optional<double> free = FreeDiskBytes(output_path);
        free && estimate.disk_bytes > *free) {
      throw InvalidArgument(Concat(what, " writes about ", FormatBytes(estimate.disk_bytes),
                                   named(estimate.disk_drivers), ", the file system of ",
                                   output_path, " has ", FormatBytes(*free),
                                   " free: ", advice(estimate.disk_drivers),
                                   ", free space, or give --force to run it anyway"));
    }
  }
}

}  // namespace nlcs
