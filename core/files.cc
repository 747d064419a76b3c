#include "core/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "core/log.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;

std::string Reason(int error) { return std::strerror(error); }

// "a folder", "a FIFO (named pipe)", ... for a stat mode that is not a regular file.
std::string KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// Why stat() failed, as the end of a sentence about the path.
std::string StatFailure(int error) {
  switch (error) {
    case ENOENT: return "does not exist";
    case EACCES: return "cannot be reached (permission denied)";
    case ELOOP: return "is a loop of symbolic links";
    case ENOTDIR: return "does not exist (a folder on its path is a file)";
    case ENAMETOOLONG: return "is too long a name";
    default: return Concat("cannot be examined (", Reason(error), ")");
  }
}

// An open-file-description write lock on the whole of `fd`: false if
// another description holds one (EAGAIN / EACCES), throws for other errors.
bool TryLock(int fd, const std::string& path) {
  struct flock lock {};
  lock.l_type = F_WRLCK;
  lock.l_whence = SEEK_SET;
  if (::fcntl(fd, F_OFD_SETLK, &lock) == 0) return true;
  if (errno == EAGAIN || errno == EACCES) return false;
  throw IoError(Concat(path, ": cannot lock (", Reason(errno), ")"));
}

// The folder holding `path` ("." for a bare name).
fs::path FolderOf(const fs::path& path) {
  const fs::path parent = path.parent_path();
  return parent.empty() ? fs::path(".") : parent;
}

// Checks the existing target (after following links) is a regular file and
// none of the inputs; returns whether it exists. `path` as the user wrote it.
bool CheckExistingTarget(const OutputTarget& target, const std::string& resolved) {
  struct stat st {};
  if (::stat(resolved.c_str(), &st) != 0) {
    if (errno == ENOENT) return false;
    throw IoError(Concat(target.path, ": the ", target.what, " path ", StatFailure(errno)));
  }
  if (!S_ISREG(st.st_mode)) {
    throw IoError(Concat(target.path, ": is ", KindOf(st.st_mode), ", not a regular file; nlcs "
                         "writes its ", target.what, " only to a regular file: give a file name"));
  }
  for (const std::string& input : target.inputs) {
    if (input.empty()) continue;
    std::error_code ec;
    if (fs::equivalent(resolved, input, ec) && !ec) {
      throw IoError(Concat(target.path, ": is also an input of this command (", input,
                           "); write the ", target.what, " to another file"));
    }
  }
  return true;
}

// Removes "<name>.tmp.<pid>" files beside `resolved` left by killed runs;
// throws if a live run is writing one.
void ClearLeftovers(const OutputTarget& target, const fs::path& resolved) {
  const std::string prefix = resolved.filename().string() + ".tmp.";
  std::error_code ec;
  fs::directory_iterator it(FolderOf(resolved), ec);
  if (ec) return;  // an unreadable folder: creating the temporary will say so
  for (const fs::directory_entry& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size()) continue;
    if (name.find_first_not_of("0123456789", prefix.size()) != std::string::npos) continue;
    std::error_code type_ec;
    if (!entry.is_regular_file(type_ec)) continue;
    // Named as the user named the output's folder (no "./" for a bare name).
    const std::string leftover = (resolved.parent_path() / name).string();
    const int fd = ::open(leftover.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) continue;
    const bool free = TryLock(fd, leftover);
    ::close(fd);
    if (!free) {
      throw IoError(Concat(target.path, ": another nlcs process (pid ", name.substr(prefix.size()),
                           ") is writing it now (", leftover, "); wait for it to finish or stop it"));
    }
    if (::unlink(leftover.c_str()) == 0) {
      Warn(Concat("removed ", leftover, ", left by an earlier run that stopped before it finished"));
    }
  }
}

// The path to write: a symbolic link to a regular file is written through.
std::string Resolve(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode)) {
    std::error_code ec;
    const fs::path target = fs::canonical(path, ec);
    if (!ec) return target.string();
  }
  return path;
}

void WriteAll(int fd, std::string_view content, const std::string& path) {
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      throw IoError(Concat(path, ": cannot write (", Reason(n < 0 ? errno : EIO),
                           "); free space or choose another folder; the file is unchanged"));
    }
    done += static_cast<size_t>(n);
  }
}

}  // namespace

std::uintmax_t RequireRegularFile(const std::string& path, std::string_view what) {
  if (path.empty()) throw IoError(Concat(what, ": no file name given"));
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw IoError(Concat(path, ": ", what, " ", StatFailure(errno)));
  if (!S_ISREG(st.st_mode)) {
    throw IoError(Concat(path, ": ", what, " is ", KindOf(st.st_mode),
                         ", not a regular file; give the path of a file"));
  }
  return static_cast<std::uintmax_t>(st.st_size);
}

std::string ReadRegularFile(const std::string& path, std::string_view what, std::uintmax_t max_bytes) {
  const auto too_big = [&](std::uintmax_t size) {
    return IoError(Concat(path, ": ", what, " is ", size, " bytes; nlcs reads at most ", max_bytes,
                          " bytes of it (is it the right file?)"));
  };
  const std::uintmax_t size = RequireRegularFile(path, what);
  if (size > max_bytes) throw too_big(size);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw IoError(Concat(path, ": ", what, " cannot be opened (", Reason(errno), ")"));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw IoError(Concat(path, ": ", what, " is not a regular file; give the path of a file"));
  }
  std::string text;
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      throw IoError(Concat(path, ": ", what, " cannot be read (", Reason(error), ")"));
    }
    if (n == 0) break;
    text.append(buffer, static_cast<size_t>(n));
    if (text.size() > max_bytes) {
      ::close(fd);
      throw too_big(text.size());
    }
  }
  ::close(fd);
  return text;
}

void CheckOutput(const OutputTarget& target) {
  if (target.path.empty()) throw IoError(Concat("no file name given for the ", target.what));
  const std::string resolved = Resolve(target.path);
  struct stat st {};
  if (::lstat(resolved.c_str(), &st) == 0 && S_ISLNK(st.st_mode)) {
    throw IoError(Concat(target.path, ": is a symbolic link to nothing (or a loop of links); give "
                         "the ", target.what, " a real file name"));
  }
  const fs::path folder = FolderOf(resolved);
  struct stat dir {};
  if (::stat(folder.c_str(), &dir) != 0 || !S_ISDIR(dir.st_mode)) {
    throw IoError(Concat(target.path, ": the folder ", folder.string(),
                         " does not exist; create it first"));
  }
  const bool exists = CheckExistingTarget(target, resolved);
  if (exists && !target.overwrite) {
    throw IoError(Concat(target.path, ": exists; give --force to replace it, or choose another name"));
  }
  ClearLeftovers(target, resolved);
}

void CheckOutputs(const std::vector<OutputTarget>& targets) {
  for (size_t i = 0; i < targets.size(); ++i) {
    CheckOutput(targets[i]);
    std::error_code ec;
    const fs::path a = fs::weakly_canonical(Resolve(targets[i].path), ec);
    for (size_t j = 0; j < i && !ec; ++j) {
      std::error_code other_ec;
      const fs::path b = fs::weakly_canonical(Resolve(targets[j].path), other_ec);
      if (!other_ec && a == b) {
        throw IoError(Concat(targets[i].path, ": given as both the ", targets[j].what, " and the ",
                             targets[i].what, "; give each its own name"));
      }
    }
  }
}

namespace {

// The folders of `path` that do not exist yet, deepest first; throws if
// `path` or a folder on its way is something else.
std::vector<fs::path> MissingFolders(const std::string& path, std::string_view what) {
  if (path.empty()) throw IoError(Concat("no name given for the ", what));
  std::vector<fs::path> missing;
  fs::path at = fs::path(path).lexically_normal();
  if (!at.has_filename() && at.has_parent_path()) at = at.parent_path();  // "dir/"
  const fs::path whole = at;
  for (;;) {
    struct stat st {};
    if (::stat(at.c_str(), &st) == 0) {
      if (!S_ISDIR(st.st_mode)) {
        throw IoError(Concat(path, ": ", at == whole ? std::string() : at.string() + " ", "is ",
                             S_ISREG(st.st_mode) ? "a file" : KindOf(st.st_mode), ", not a folder; give the ", what,
                             " the name of a folder (or of one to create)"));
      }
      return missing;
    }
    if (errno != ENOENT) throw IoError(Concat(path, ": the ", what, " ", StatFailure(errno)));
    missing.push_back(at);
    if (!at.has_parent_path() || at.parent_path() == at) return missing;
    at = at.parent_path();
  }
}

}  // namespace

bool CheckOutputFolder(const std::string& path, std::string_view what) {
  return MissingFolders(path, what).empty();
}

void CreateOutputFolder(const std::string& path, std::string_view what) {
  const std::vector<fs::path> missing = MissingFolders(path, what);
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
    if (::mkdir(it->c_str(), 0777) != 0 && errno != EEXIST) {
      throw IoError(Concat(path, ": cannot create the ", what, " (", it->string(), ": ", Reason(errno),
                           ")"));
    }
  }
}

AtomicFile::AtomicFile(OutputTarget target) : target_(std::move(target)) {
  CheckOutput(target_);
  path_ = Resolve(target_.path);
  temporary_ = Concat(path_, ".tmp.", ::getpid());
  lock_fd_ = ::open(temporary_.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (lock_fd_ < 0) {
    throw IoError(Concat(target_.path, ": cannot create ", temporary_, " (", Reason(errno),
                         "); check the folder is writable"));
  }
  if (!TryLock(lock_fd_, temporary_)) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw IoError(Concat(target_.path, ": this process writes it twice at once (", temporary_, ")"));
  }
  // A replaced file keeps its permissions.
  struct stat st {};
  if (::stat(path_.c_str(), &st) == 0) (void)::fchmod(lock_fd_, st.st_mode & 07777);
}

AtomicFile::~AtomicFile() {
  if (!committed_) ::unlink(temporary_.c_str());
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

void AtomicFile::Commit() { Finish(true); }
void AtomicFile::CommitNew() { Finish(false); }

void AtomicFile::Finish(bool replace) {
  NLCS_CHECK(!committed_, "AtomicFile committed twice: ", path_);
  const auto fail = [&](const std::string& step, int error) {
    ::unlink(temporary_.c_str());
    committed_ = true;  // nothing left to remove
    return IoError(Concat(target_.path, ": ", step, " failed (", Reason(error), "); ",
                          error == ENOSPC || error == EDQUOT ? "free space and run again; " : "",
                          "the ", target_.what, " is unchanged"));
  };
  // Through a new descriptor: a writer (cfitsio) may have replaced the file.
  const int data = ::open(temporary_.c_str(), O_RDONLY | O_CLOEXEC);
  if (data < 0) throw fail("reopening the written file", errno);
  const bool synced = ::fsync(data) == 0;
  const int sync_error = errno;
  ::close(data);
  if (!synced) throw fail("writing", sync_error);
  // The target may have changed while the output was computed.
  try {
    CheckExistingTarget(target_, path_);
  } catch (...) {
    ::unlink(temporary_.c_str());
    committed_ = true;
    throw;
  }
  if (replace) {
    if (::rename(temporary_.c_str(), path_.c_str()) != 0) {
      throw fail("moving the finished file into place", errno);
    }
  } else {
    if (::link(temporary_.c_str(), path_.c_str()) != 0) {
      const int error = errno;
      ::unlink(temporary_.c_str());
      committed_ = true;
      throw IoError(Concat(target_.path, error == EEXIST ? ": appeared while it was written; nlcs "
                                                           "will not replace it"
                                                         : Concat(": cannot create it (", Reason(error), ")")));
    }
    ::unlink(temporary_.c_str());
  }
  committed_ = true;
  const int dir = ::open(FolderOf(path_).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    (void)::fsync(dir);  // the rename itself on disk; best effort
    ::close(dir);
  }
  ::close(lock_fd_);
  lock_fd_ = -1;
}

void WriteFileAtomically(const OutputTarget& target, std::string_view content) {
  AtomicFile file(target);
  const int fd = ::open(file.temporary_path().c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
  if (fd < 0) throw IoError(Concat(target.path, ": cannot write (", Reason(errno), ")"));
  try {
    WriteAll(fd, content, target.path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) {
    throw IoError(Concat(target.path, ": cannot write (", Reason(errno),
                         "); free space or choose another folder; the file is unchanged"));
  }
  file.Commit();
}

FileLock::FileLock(const std::string& path, std::string_view what) {
  fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw IoError(Concat(path, ": ", what, " cannot be opened for writing (", Reason(errno), ")"));
  if (!TryLock(fd_, path)) {
    ::close(fd_);
    fd_ = -1;
    throw IoError(Concat(path, ": ", what, " is in use by another nlcs process; wait for it to "
                         "finish or stop it"));
  }
}

FileLock::FileLock(const std::string& path, std::string_view what, Wait) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(Concat(path, ": ", what, " cannot be opened for writing (", Reason(errno), ")"));
  struct flock lock {};
  lock.l_type = F_WRLCK;
  lock.l_whence = SEEK_SET;
  while (::fcntl(fd_, F_OFD_SETLKW, &lock) != 0) {
    if (errno == EINTR) continue;
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    throw IoError(Concat(path, ": ", what, " cannot be locked (", Reason(error), ")"));
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace nlcs
