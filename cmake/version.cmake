# Writes OUTPUT (tools/version.h) from INPUT with NLCS_VERSION and the git
# commit of SOURCE_DIR. Run at every build (tools/CMakeLists.txt), not only at
# configure time, so a binary rebuilt after a commit or an edit records the
# commit it was built from, with "-dirty" when tracked files differ from it.
# configure_file rewrites the header only when its text changes, so an
# unchanged commit recompiles nothing.
execute_process(COMMAND git describe --always --dirty --abbrev=12 --match=no-tag-matches-this
                WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE NLCS_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT NLCS_GIT_COMMIT)
  set(NLCS_GIT_COMMIT "unknown")
endif()
configure_file(${INPUT} ${OUTPUT} @ONLY)
