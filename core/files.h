// Files as every layer reads and writes them: inputs that are bounded
// regular files, outputs that never destroy what the user had.
//
// Reading. A FIFO, device or directory handed over as an input would block,
// never end or read as empty, so every reader first asks for a regular
// file (RequireRegularFile) and reads text through ReadRegularFile, which
// caps its size.
//
// Writing. An output is written to "<path>.tmp.<pid>" beside the target and
// renamed over it only when complete (AtomicFile), so an interrupted or
// failed run leaves the target as it was. Before any work, CheckOutput
// refuses a target that is not a regular file (/dev/null stays a device),
// that is the same file as one of the command's inputs (even with
// overwrite), or that exists without overwrite (the CLI's --force). The
// temporary file carries an exclusive lock while it is written: a second
// run onto the same target is refused while the first one lives, and a
// leftover from a killed run is removed (with a warning) by the next one.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nlcs {

// Throws IoError naming `path` (as "<what> <path>: ...") unless it names a
// regular file, following symbolic links: missing, unreadable, a directory,
// a FIFO, a device, a socket, or a symbolic-link loop. Returns its size in bytes.
std::uintmax_t RequireRegularFile(const std::string& path, std::string_view what);

// The whole content of the regular file `path`, at most `max_bytes` long
// (IoError beyond: "<what> <path> is N bytes; ... at most M"). Opened
// without blocking, so a FIFO swapped in after the check cannot hang it.
std::string ReadRegularFile(const std::string& path, std::string_view what,
                            std::uintmax_t max_bytes);

// Where a command writes one output, and what it must never destroy.
struct OutputTarget {
  OutputTarget() = default;
  OutputTarget(std::string path_, bool overwrite_ = false, std::vector<std::string> inputs_ = {},
               std::string what_ = "output")
      : path(std::move(path_)), overwrite(overwrite_), inputs(std::move(inputs_)), what(std::move(what_)) {}

  std::string path;
  bool overwrite = false;           // an existing regular file may be replaced (--force)
  std::vector<std::string> inputs;  // files the command reads: never replaced, overwrite or not
  std::string what = "output";      // the output's role in messages ("result", "report")
};

// Throws IoError naming the path and what to do unless `target` may be
// written: its folder exists; it is not an existing non-regular file (a
// device, FIFO, directory, or a link to one); it is not the same file as any
// of target.inputs (std::filesystem::equivalent); it does not exist, or
// target.overwrite is set; no live process is writing it now. Leftover
// "<path>.tmp.<pid>" files of killed runs are removed, each with a Warn().
void CheckOutput(const OutputTarget& target);

// CheckOutput for each of a command's outputs, and IoError if two of them
// name one file ("<path>: given as both the report and the calibrated scene;
// give each its own name"): the second would replace the first.
void CheckOutputs(const std::vector<OutputTarget>& targets);

// Whether the folder `path` for outputs such as pictures exists; throws
// IoError with one line if it, or a folder on its way, exists as something
// else (a file, a device). `what` names it ("picture folder"). Nothing is
// created.
bool CheckOutputFolder(const std::string& path, std::string_view what);

// CheckOutputFolder, then makes the folder and its parents; IoError if that fails.
void CreateOutputFolder(const std::string& path, std::string_view what);

// One output being written. The constructor runs CheckOutput and creates
// the locked temporary file; the writer fills temporary_path() (HDF5,
// FITS, PNG or plain bytes), then calls Commit(), which flushes it to disk
// and renames it over path(). If Commit() is never reached (an error, an
// exception) the destructor removes the temporary and the target is
// untouched.
class AtomicFile {
 public:
  explicit AtomicFile(OutputTarget target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // The final path (a symbolic link to a regular file is written through).
  const std::string& path() const { return path_; }
  const std::string& temporary_path() const { return temporary_; }
  // fsync the temporary, re-check the target (it may have changed while
  // the output was computed) and rename into place. Throws IoError, after
  // removing the temporary, if any step fails (ENOSPC included).
  void Commit();
  // The same, but never replaces a file: throws IoError if the target
  // exists by now (link(), not rename()). For outputs that are only ever created.
  void CommitNew();
  bool committed() const { return committed_; }

 private:
  void Finish(bool replace);
  OutputTarget target_;
  std::string path_, temporary_;
  int lock_fd_ = -1;
  bool committed_ = false;
};

// `content` written to `target` through an AtomicFile.
void WriteFileAtomically(const OutputTarget& target, std::string_view content);

// An exclusive lock held on an existing file for the lock's lifetime (an
// open-file-description lock, which other descriptors of this process or
// HDF5's own flock do not disturb). Throws IoError naming the file when
// another process holds it: "<what> <path> is in use by another nlcs
// process; wait for it to finish or stop it".
class FileLock {
 public:
  FileLock(const std::string& path, std::string_view what);
  // Instead waits while another process holds the lock, creating `path`
  // (empty) if it does not exist: for short critical sections that every
  // process may enter in turn. Throws IoError if the file cannot be made or locked.
  struct Wait {};
  FileLock(const std::string& path, std::string_view what, Wait);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace nlcs
