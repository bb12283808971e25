# Run at build time (cmake -P): writes OUT, the definitions of
# util/version.h, with the project version and the source tree's git commit
# ("-dirty" when tracked files differ from it; "unknown" outside a git
# checkout). configure_file rewrites OUT only when its text changes, so a new
# commit recompiles one file and relinks, and nothing else.
# Inputs: -DSOURCE_DIR=... -DVERSION=... -DOUT=...
set(HSURE_GIT_COMMIT "unknown")
find_program(GIT_EXECUTABLE git)
if(GIT_EXECUTABLE)
  execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${SOURCE_DIR}" rev-parse HEAD
                  OUTPUT_VARIABLE _commit OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
  if(_rc EQUAL 0 AND _commit)
    set(HSURE_GIT_COMMIT "${_commit}")
    execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${SOURCE_DIR}" status --porcelain --untracked-files=no
                    OUTPUT_VARIABLE _changes RESULT_VARIABLE _rc ERROR_QUIET)
    if(_rc EQUAL 0 AND NOT _changes STREQUAL "")
      string(APPEND HSURE_GIT_COMMIT "-dirty")
    endif()
  endif()
endif()
set(HSURE_VERSION "${VERSION}")
configure_file("${SOURCE_DIR}/cmake/version_info.cpp.in" "${OUT}" @ONLY)
