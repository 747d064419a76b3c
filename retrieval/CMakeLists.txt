# retrieval: stretch by S onto one grid, multi-plane GS and L-BFGS, metrics. Depends on optics.
add_library(nlcs_retrieval bound.cc estimate.cc metrics.cc realtime.cc solver.cc stretch.cc internal/band_basis.cc internal/gs_kernels.cc)
add_library(nlcs::retrieval ALIAS nlcs_retrieval)
find_package(Threads REQUIRED)
target_link_libraries(nlcs_retrieval PUBLIC nlcs::optics Threads::Threads PRIVATE NLopt::nlopt)
# The GS kernels are `omp simd` loops with a sqrt: GCC vectorises them only with
# -fopenmp-simd (no OpenMP runtime), without errno from sqrt and with selects
# allowed to compare without trapping (no nlcs code uses FP traps).
set_source_files_properties(internal/gs_kernels.cc PROPERTIES
  COMPILE_OPTIONS "-fopenmp-simd;-fno-math-errno;-fno-trapping-math")
