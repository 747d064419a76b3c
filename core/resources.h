// What the machine can give a command, and whether an estimated job fits.
//
// Sizes the scene schema allows (a 32768^2 detector, an 8192^2 retrieval
// grid, 4096 pupil samples at 8x pixel oversampling) can ask for far more
// memory or disk than a machine has; found out by the kernel's OOM killer or
// a full disk after minutes of work. Each layer estimates its own job from
// the sizes that drive it (sim/estimate.h, retrieval/estimate.h, ...); a
// command adds them up and calls CheckResources before any work starts.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace nlcs {

// What a job is estimated to need. Bytes are doubles: an absurd request
// (10^5 frames of a 32768^2 detector) must not overflow.
struct ResourceEstimate {
  double memory_bytes = 0.0;  // peak resident memory
  double disk_bytes = 0.0;    // bytes written to the output folder
  // The settings that drive the memory, as the user writes them
  // ("simulation.pupil_samples = 4096"), and those that drive the disk bytes
  // ("--frames 1000"): named in a refusal.
  std::vector<std::string> drivers;
  std::vector<std::string> disk_drivers;

  // Another job run after this one in the same process: the larger peak
  // memory (the first job's memory is freed), the sum of the disk bytes.
  void Then(const ResourceEstimate& next);
  // Another job held in memory at the same time: the sum of both.
  void With(const ResourceEstimate& other);
};

// For main() only (it sets the process's allocator; library code never
// calls it). A command's arrays of a few MB each (detector ROIs, grids,
// plans' buffers) otherwise come from one fresh mmap each, which the kernel
// zero-fills 4 KiB page by page on first touch: on a VM, a third of a
// 0.35 s `nlcs retrieve`. This keeps arrays up to 32 MiB on the heap,
// keeps freed memory for the next array, and asks for transparent huge
// pages over the first `reserve_bytes` of heap (a 2 MiB fault instead of
// 512), as glibc's glibc.malloc.hugetlb=1 tunable does. Only address space
// is reserved: pages are touched as arrays use them. A no-op under the
// sanitizers (their allocators ignore mallopt) and where the kernel has no
// transparent huge pages.
void KeepLargeArraysOnHugePages(std::size_t reserve_bytes = std::size_t{512} << 20);

// Memory a new job may take now: MemAvailable from /proc/meminfo, lowered to
// what a cgroup limit leaves (v2 memory.max - memory.current, or v1
// memory.limit_in_bytes - memory.usage_in_bytes). nullopt if unknown.
std::optional<double> AvailableMemoryBytes();

// Bytes an unprivileged writer may still put on the file system that holds
// `path`, an existing file or folder, or else the folder it would be made in
// (statvfs: f_bavail x f_frsize). nullopt if unknown.
std::optional<double> FreeDiskBytes(const std::string& path);

// "21.4 GB", "512 MB", "3.1 kB" (SI prefixes, 3 significant digits).
std::string FormatBytes(double bytes);

// Throws InvalidArgument with one line unless `estimate` fits the machine:
// its memory within AvailableMemoryBytes(), its disk bytes within
// FreeDiskBytes(output_path), the output file or folder (checked when
// disk_bytes > 0). The message names
// `what`, the estimate, what the machine has, the drivers and --force:
//   "the simulation needs about 34.2 GB of memory (simulation.pupil_samples =
//    4096, ...), this machine has 21.0 GB available: lower them, or give
//    --force to run it anyway"
// (disk_drivers for the disk). With `force` nothing is refused; a figure the
// machine does not report refuses nothing.
void CheckResources(const ResourceEstimate& estimate, std::string_view what,
                    const std::string& output_path, bool force);

}  // namespace nlcs
