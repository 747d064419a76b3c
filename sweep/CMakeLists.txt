# sweep: studies over many points of a scene (`nlcs sweep`): the study file,
# the points, running them in turn, in worker processes or over MPI ranks,
# the summary table and its plot. Depends on control, calib, pipeline and
# design (a study's points may run `nlcs design`).
find_package(OpenMP REQUIRED)  # each point's thread count (sweep/execute.cc)
find_package(Threads REQUIRED)
add_library(nlcs_sweep execute.cc plot.cc point.cc study.cc summary.cc)
add_library(nlcs::sweep ALIAS nlcs_sweep)
target_link_libraries(nlcs_sweep PUBLIC nlcs::control nlcs::calib nlcs::pipeline nlcs::design nlcs::io nlcs::scene
                      PRIVATE tomlplusplus::tomlplusplus OpenMP::OpenMP_CXX Threads::Threads)
# MPI when the machine has it (Debian: libopenmpi-dev, openmpi-bin); without
# it, `nlcs sweep` runs on one machine and says how to get MPI.
if(NLCS_WITH_MPI)
  target_link_libraries(nlcs_sweep PRIVATE MPI::MPI_CXX)
  target_compile_definitions(nlcs_sweep PRIVATE NLCS_HAVE_MPI)
endif()
