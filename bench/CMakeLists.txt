# Benchmarks measure; they never assert (STYLE.md habit 14).
add_executable(bench_propagators propagators_bench.cc)
target_link_libraries(bench_propagators PRIVATE nlcs::optics benchmark::benchmark)

add_executable(bench_simulate simulate_bench.cc)
target_link_libraries(bench_simulate PRIVATE nlcs::sim benchmark::benchmark)
target_compile_definitions(bench_simulate PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_gs gs_bench.cc)
target_link_libraries(bench_gs PRIVATE nlcs::retrieval benchmark::benchmark)

# Interaction matrix of the lab scene: a plain timed program (one measurement takes minutes).
add_executable(bench_imat imat_bench.cc)
target_link_libraries(bench_imat PRIVATE nlcs::calib nlcs::sim)
target_compile_definitions(bench_imat PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Calibration fit: small scene whole, lab scene per evaluation and capped (a plain timed program).
add_executable(bench_calibrate calibrate_bench.cc)
target_link_libraries(bench_calibrate PRIVATE nlcs::calib nlcs::sim)
target_compile_definitions(bench_calibrate PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The real-time path: reconstructions per second and latency percentiles (a plain timed program).
add_executable(bench_realtime realtime_bench.cc)
target_link_libraries(bench_realtime PRIVATE nlcs::sensor nlcs::sim)
target_compile_definitions(bench_realtime PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The simulated camera on the lab scene: seconds per poke (a plain timed program).
add_executable(bench_acquire acquire_bench.cc)
find_package(OpenMP REQUIRED)
target_link_libraries(bench_acquire PRIVATE nlcs::hw_simulated OpenMP::OpenMP_CXX)
target_compile_definitions(bench_acquire PRIVATE NLCS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# How the retrieval's cost grows with N, and a second FFTW thread at 1024^2 (a plain timed program).
add_executable(bench_scaling scaling_bench.cc)
target_link_libraries(bench_scaling PRIVATE nlcs::retrieval)

# The L-BFGS evaluation with the likelihood misfit against the amplitude one (a plain timed program).
add_executable(bench_misfit misfit_bench.cc)
target_link_libraries(bench_misfit PRIVATE nlcs::retrieval)
