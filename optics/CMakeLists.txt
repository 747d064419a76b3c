# optics: grids, fields, FFT, propagators, ABCD. Depends on libraries only.
add_library(nlcs_optics
  abcd.cc aperture.cc collins_kernel.cc collins_kernel_avx2.cc
  collins_kernel_avx512.cc fft.cc grid.cc propagators.cc
  resample.cc select.cc zernike.cc unwrap.cc)
add_library(nlcs::optics ALIAS nlcs_optics)
target_include_directories(nlcs_optics PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
# 64-byte aligned Eigen heap arrays let FFTW's SIMD plans run on them without a copy.
# Public: every translation unit must agree on Eigen's alignment.
target_compile_definitions(nlcs_optics PUBLIC EIGEN_MAX_ALIGN_BYTES=64)
target_link_libraries(nlcs_optics
  PUBLIC nlcs::core Eigen3::Eigen
  PRIVATE PkgConfig::FFTW3 fftw3_threads fftw3f_threads)
# The matrix Collins products for CPUs with AVX-512 or AVX2 + FMA, chosen at run time
# (optics/collins_kernel.h); the rest of the library stays baseline x86-64.
set_source_files_properties(collins_kernel_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(collins_kernel_avx512.cc PROPERTIES COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mfma;-Wno-maybe-uninitialized")
# (GCC 12 reports its own _mm512_undefined_ps as maybe uninitialised there.)
