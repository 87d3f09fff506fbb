# Run at every build (the iaknn_version target): writes the version the
# binaries record, from `git describe` now rather than at configure time,
# so a commit after configuring is not recorded as the old one. The file is
# rewritten only when the version changes, so no-op builds stay no-op.
# In: SOURCE_DIR, PROJECT_VERSION, OUT.
execute_process(COMMAND git describe --always --dirty --tags
                WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT describe)
  set(describe "unknown")
endif()
set(text "// Generated at build time by cmake/write_version.cmake; do not edit.\n#include \"core/build_config.h\"\nnamespace iaknn {\nconst char* const kVersion = \"${PROJECT_VERSION}+${describe}\";\n}  // namespace iaknn\n")
set(old "")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT old STREQUAL text)
  file(WRITE ${OUT} "${text}")
endif()
