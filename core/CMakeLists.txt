# core: what every layer shares (error types, formatting, warnings, files
# read and written safely). Depends on the standard library only.
add_library(nlcs_core error.cc files.cc format.cc log.cc resources.cc)
add_library(nlcs::core ALIAS nlcs_core)
# Installed, the headers sit under include/nlcs (cmake/install.cmake).
target_include_directories(nlcs_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_compile_features(nlcs_core PUBLIC cxx_std_20)  # the headers are C++20
