// Running a study's points: in this process one after another, in up to N
// forked worker processes on this machine (--jobs N), or over the ranks of
// an MPI job (mpirun -np N nlcs sweep ..., when nlcs was built with MPI).
// Every way writes the same points and the same summary rows.
//
// The output folder DIR holds study.json (the study's hash: a changed study
// is refused rather than mixed with old points), points/NNNN/ (sweep/point.h)
// and the summary (sweep/summary.h), rewritten by the coordinating process
// (rank 0) after every point. Rerunning the same study resumes: points with
// a marker are kept; points without one (their process or rank died) and
// points whose worker crashed are run again.
#pragma once

#include <string>

#include "core/progress.h"
#include "io/dataset.h"
#include "sweep/study.h"

namespace nlcs {

struct SweepOptions {
  std::string out_dir;
  bool force = false;  // start over in a folder that holds another study's points
  int jobs = 1;        // worker processes at a time on this machine; 1 = in this process
  // OpenMP threads each point may use; 0 = the cores divided among the
  // points running at once on this machine. Results do not depend on it.
  int threads_per_point = 0;
  Provenance provenance;
  ProgressSink progress;  // stage "sweep: points", after each finished point (coordinator only)
};

struct SweepOutcome {
  int points = 0;           // in the study
  int kept = 0;             // finished before this run
  int ran = 0;              // run now
  int ok = 0;               // of all points, status ok
  int failed = 0;           // of all points, status failed
  int ranks = 1;            // MPI ranks (1 without MPI)
  bool coordinator = true;  // this process wrote the summary (rank 0)
};

// Whether this process was started by mpirun / srun (OMPI_COMM_WORLD_SIZE,
// PMI_SIZE or PMIX_RANK in the environment).
bool UnderMpiLauncher();
// Whether nlcs was built with MPI (NLCS_HAVE_MPI).
bool BuiltWithMpi();

// Runs the study's unfinished points and writes the summary. Throws
// IoError/SceneError before any point runs (a folder of another study
// without --force, an unwritable folder); a point that fails does not throw.
// Under an MPI launcher without MPI support: UsageError saying how to get it.
SweepOutcome RunSweep(const Study& study, const SweepOptions& options);

}  // namespace nlcs
