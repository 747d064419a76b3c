# core: what every layer shares (error types, formatting, warnings, files
# read and written safely). Depends on the standard library only.
add_library(nlcs_core error.cc files.cc format.cc log.cc resources.cc)
add_library(nlcs::core ALIAS nlcs_core)
target_include_directories(nlcs_core PUBLIC ${PROJECT_SOURCE_DIR})
