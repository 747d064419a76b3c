#include "sweep/execute.h"

#include <omp.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#ifdef NLCS_HAVE_MPI
#include <mpi.h>
#endif

#include "core/error.h"
#include "core/files.h"
#include "core/format.h"
#include "io/json.h"
#include "sweep/point.h"
#include "sweep/summary.h"

namespace nlcs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Markers = std::vector<std::optional<json>>;

// What the coordinator holds while the study runs.
struct Coordinator {
  const Study& study;
  const SweepOptions& options;
  std::vector<StudyPoint> points;
  Markers markers;
  std::vector<int> pending;  // points to run now, in order
  std::unique_ptr<FileLock> lock;
  int kept = 0, ran = 0;

  void Finished(int index, json marker) {
    markers[index] = std::move(marker);
    ++ran;
    WriteSummary(study, markers, options.out_dir);
    if (options.progress) {
      int done = 0;
      for (const auto& m : markers) done += m ? 1 : 0;
      options.progress({"sweep: points", done, static_cast<long>(points.size()),
                        Concat("point ", index, " ", markers[index]->value("status", ""))});
    }
  }

  SweepOutcome Outcome(int ranks) const {
    SweepOutcome o;
    o.points = static_cast<int>(points.size());
    o.kept = kept;
    o.ran = ran;
    o.ranks = ranks;
    for (const auto& m : markers) {
      if (!m) continue;
      ((*m)["status"] == "ok" ? o.ok : o.failed) += 1;
    }
    return o;
  }
};

json StudyJson(const Study& study, int num_points) {
  json axes = json::array();
  for (const StudyAxis& a : study.axes) {
    axes.push_back({{"key", a.key}, {"unit", a.unit}, {"log", a.log}, {"values", a.values.size()}});
  }
  json metrics = json::array();
  for (const MetricColumn& m : MetricColumns(study.command)) {
    metrics.push_back({{"name", m.name}, {"units", m.units}, {"meaning", m.meaning}});
  }
  return {{"study_hash", HashText(study.canonical)},
          {"study_file", study.path},
          {"scene_file", study.scene_path},
          {"command", study.command},
          {"points", num_points},
          {"seeds", study.seeds.size()},
          {"axes", axes},
          {"metrics", metrics}};
}

// The folder, its lock, study.json and the markers already there.
void Prepare(Coordinator& c) {
  const std::string& dir = c.options.out_dir;
  CreateOutputFolder(dir, "sweep folder");
  const std::string lock_path = dir + "/.sweep.lock";
  { std::ofstream touch(lock_path, std::ios::app); }
  c.lock = std::make_unique<FileLock>(lock_path, "sweep folder lock");
  const std::string study_json = dir + "/study.json";
  const std::string hash = HashText(c.study.canonical);
  std::error_code ec;
  if (fs::exists(study_json, ec)) {
    const json old =
        json::parse(ReadRegularFile(study_json, "study record", 1u << 20), nullptr, false);
    const std::string old_hash = old.is_object() ? old.value("study_hash", "") : "";
    if (old_hash != hash) {
      if (!c.options.force) {
        throw IoError(
            Concat(dir, " holds the points of another study (", study_json, ": hash ",
                   old_hash.empty() ? "unreadable" : old_hash, ", this study's is ", hash,
                   "); give another -o, or --force to start over (its points are removed)"));
      }
      fs::remove_all(fs::path(dir) / "points", ec);
      if (ec) throw IoError(Concat(dir, "/points: cannot remove it (", ec.message(), ")"));
      fs::remove(fs::path(dir) / "summary.h5", ec);
      fs::remove(fs::path(dir) / "summary.csv", ec);
    }
  } else {
    // A folder with files but no study record is someone else's.
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name == ".sweep.lock") continue;
      if (!c.options.force) {
        throw IoError(
            Concat(dir, " already holds files (", name,
                   ") and no study.json: it is not a sweep folder; give another -o, or --force "
                   "to use it anyway"));
      }
      break;
    }
  }
  WriteFileAtomically({study_json, true, {}, "study record"},
                      DumpJson(StudyJson(c.study, int(c.points.size()))));
  c.markers.assign(c.points.size(), std::nullopt);
  for (const StudyPoint& p : c.points) {
    std::optional<json> m = ReadMarker(dir, p.index);
    if (m && m->value("crashed", false)) m.reset();  // its worker died: redo it
    if (m) {
      ++c.kept;
      c.markers[p.index] = std::move(m);
    } else {
      c.pending.push_back(p.index);
    }
  }
  WriteSummary(c.study, c.markers, dir);
}

void SetPointThreads(int threads) {
  if (threads > 0) omp_set_num_threads(threads);
}

int DefaultThreads(int concurrent) {
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  return std::max(1, cores / std::max(1, concurrent));
}

void RunInTurn(Coordinator& c) {
  SetPointThreads(c.options.threads_per_point);
  for (int i : c.pending)
    c.Finished(i, RunPoint(c.study, c.points[i], c.options.out_dir, c.options.provenance));
}

// The marker of point `index` after its worker process ended with `status`.
json AfterChild(Coordinator& c, int index, pid_t pid, int status) {
  std::optional<json> m;
  std::string why;
  try {
    m = ReadMarker(c.options.out_dir, index);
  } catch (const Error& e) {
    why = e.what();
  }
  if (m) return *m;
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    why = Concat("point ", index, ": its worker process (pid ", pid, ") was killed by signal ", sig,
                 " (", strsignal(sig), "); rerun the sweep to redo it");
  } else if (why.empty()) {
    why = Concat("point ", index, ": its worker process (pid ", pid, ") exited with status ",
                 WEXITSTATUS(status), " without writing its marker; rerun the sweep to redo it");
  }
  return WriteCrashMarker(c.study, c.points[index], c.options.out_dir, why);
}

void RunInChildren(Coordinator& c) {
  const int threads = c.options.threads_per_point;
  std::map<pid_t, int> running;
  size_t next = 0;
  const pid_t parent = getpid();
  while (next < c.pending.size() || !running.empty()) {
    while (static_cast<int>(running.size()) < c.options.jobs && next < c.pending.size()) {
      const int index = c.pending[next++];
      std::fflush(stdout);
      std::fflush(stderr);
      const pid_t pid = fork();
      if (pid < 0)
        throw IoError(Concat("cannot start a worker process (fork: ", std::strerror(errno), ")"));
      if (pid == 0) {
        // The worker: dies with the coordinator; runs its point; leaves at
        // once (no exit handlers, no flushing of the parent's buffers twice).
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(4);
        int code = 0;
        try {
          SetPointThreads(threads);
          RunPoint(c.study, c.points[index], c.options.out_dir, c.options.provenance);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "nlcs sweep: point %d: %s\n", index, OneLine(e.what()).c_str());
          code = 3;
        }
        std::fflush(stdout);
        std::fflush(stderr);
        _exit(code);
      }
      running[pid] = index;
    }
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw InternalError(Concat("waitpid failed: ", std::strerror(errno)));
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const int index = it->second;
    running.erase(it);
    c.Finished(index, AfterChild(c, index, pid, status));
  }
}

#ifdef NLCS_HAVE_MPI
constexpr int kTagRequest = 1, kTagReply = 2;

// Ranks other than 0: ask for a point, run it, report it, ask again.
void MpiWorker(const Study& study, const std::vector<StudyPoint>& points,
               const SweepOptions& options) {
  int message[2] = {-1, 0};  // the point just finished (-1: none yet)
  while (true) {
    MPI_Send(message, 2, MPI_INT, 0, kTagRequest, MPI_COMM_WORLD);
    int next = -1;
    MPI_Recv(&next, 1, MPI_INT, 0, kTagReply, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (next < 0) return;
    RunPoint(study, points[next], options.out_dir, options.provenance);
    message[0] = next;
  }
}

// Rank 0: this thread (the only one calling MPI) hands out points to the
// other ranks and writes the summary; a second thread runs points here.
void MpiDispatch(Coordinator& c, int size) {
  std::mutex mutex;
  size_t next = 0;
  std::vector<int> local_done;
  bool local_finished = false;
  std::string local_error;
  auto take = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return next < c.pending.size() ? c.pending[next++] : -1;
  };
  const int threads = c.options.threads_per_point;
  std::thread local([&] {
    try {
      SetPointThreads(threads);
      for (int i = take(); i >= 0; i = take()) {
        RunPoint(c.study, c.points[i], c.options.out_dir, c.options.provenance);
        std::lock_guard<std::mutex> lock(mutex);
        local_done.push_back(i);
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mutex);
      local_error = OneLine(e.what());
    }
    std::lock_guard<std::mutex> lock(mutex);
    local_finished = true;
  });
  auto finished = [&](int index, int rank) {
    std::optional<json> m = ReadMarker(c.options.out_dir, index);
    if (!m) {
      m = WriteCrashMarker(
          c.study, c.points[index], c.options.out_dir,
          Concat("point ", index, ": rank ", rank, " ran it but its marker is missing; is ",
                 c.options.out_dir, " on a file system every rank shares?"));
    }
    c.Finished(index, *m);
  };
  int active = size - 1, message[2] = {0, 0};
  MPI_Request request = MPI_REQUEST_NULL;
  if (active > 0)
    MPI_Irecv(message, 2, MPI_INT, MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &request);
  while (true) {
    bool idle = true;
    if (active > 0) {
      int flag = 0;
      MPI_Status status;
      MPI_Test(&request, &flag, &status);
      if (flag) {
        idle = false;
        if (message[0] >= 0) finished(message[0], status.MPI_SOURCE);
        int reply = take();
        MPI_Send(&reply, 1, MPI_INT, status.MPI_SOURCE, kTagReply, MPI_COMM_WORLD);
        if (reply < 0) --active;
        if (active > 0) {
          MPI_Irecv(message, 2, MPI_INT, MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &request);
        }
      }
    }
    std::vector<int> done;
    bool local_over = false;
    {
      std::lock_guard<std::mutex> lock(mutex);
      done.swap(local_done);
      local_over = local_finished;
    }
    for (int i : done) finished(i, 0);
    if (!done.empty()) idle = false;
    if (active == 0 && local_over && done.empty()) break;
    if (idle) std::this_thread::sleep_for(std::chrono::milliseconds(5));  // not a busy loop
  }
  local.join();
  if (!local_error.empty()) throw IoError(local_error);
}

SweepOutcome RunMpi(Coordinator& c) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int refused = 0;
  std::string why;
  if (rank == 0) {
    try {
      Prepare(c);
    } catch (const std::exception& e) {
      refused = 1;
      why = e.what();
    }
  }
  MPI_Bcast(&refused, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (refused) {
    MPI_Finalize();
    if (rank == 0) throw IoError(why);
    throw IoError(Concat("rank ", rank, ": rank 0 refused the study (its message says why)"));
  }
  SweepOutcome outcome;
  try {
    if (rank == 0) {
      MpiDispatch(c, size);
      outcome = c.Outcome(size);
    } else {
      SetPointThreads(c.options.threads_per_point);
      MpiWorker(c.study, c.points, c.options);
      outcome.points = static_cast<int>(c.points.size());
      outcome.ranks = size;
      outcome.coordinator = false;
    }
  } catch (const std::exception& e) {
    // One rank cannot go on: the others would wait for it for ever.
    std::fprintf(stderr, "nlcs sweep: rank %d: error: %s\n", rank, OneLine(e.what()).c_str());
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  MPI_Finalize();
  return outcome;
}
#endif

}  // namespace

bool UnderMpiLauncher() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}

bool BuiltWithMpi() {
#ifdef NLCS_HAVE_MPI
  return true;
#else
  return false;
#endif
}

SweepOutcome RunSweep(const Study& study, const SweepOptions& given) {
  if (given.jobs < 1) throw InvalidArgument(Concat("jobs = ", given.jobs, ": must be >= 1"));
  if (given.threads_per_point < 0) {
    throw InvalidArgument(
        Concat("threads per point = ", given.threads_per_point, ": must be >= 0"));
  }
  SweepOptions options = given;
  if (options.threads_per_point == 0 && UnderMpiLauncher()) {
    // The ranks on this machine share its cores.
    const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
    options.threads_per_point = DefaultThreads(local ? std::atoi(local) : 1);
  } else if (options.threads_per_point == 0 && options.jobs > 1) {
    options.threads_per_point = DefaultThreads(options.jobs);
  }
  Coordinator c{study, options, ExpandPoints(study), {}, {}, {}};
  if (UnderMpiLauncher()) {
#ifdef NLCS_HAVE_MPI
    if (options.jobs > 1) {
      throw UsageError(
          "--jobs does not combine with mpirun: each rank runs one point at a time; start more "
          "ranks");
    }
    return RunMpi(c);
#else
    throw UsageError(
        "started by mpirun, but this nlcs was built without MPI: install libopenmpi-dev and "
        "openmpi-bin "
        "(tools/install-deps.sh) and rebuild, or run nlcs sweep without mpirun (--jobs N uses the "
        "cores of "
        "one machine)");
#endif
  }
  Prepare(c);
  if (options.jobs > 1) {
    RunInChildren(c);
  } else {
    RunInTurn(c);
  }
  return c.Outcome(1);
}

}  // namespace nlcs
