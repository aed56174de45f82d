# The command line of both modes (CLI11, header-only) in a small library that the tests link,
# and the thin `quadtrack` executable.
find_package(CLI11 2.1 REQUIRED)
add_library(quadtrack_cli STATIC command_line.h command_line.cpp)
target_include_directories(quadtrack_cli PUBLIC .)
target_link_libraries(quadtrack_cli PUBLIC quadtrack_core PRIVATE CLI11::CLI11 quadtrack_warnings)
# The source revision for the reports' provenance, read when CMake configures (a later commit
# without a reconfigure keeps the old one; "-dirty" marks uncommitted changes then).
execute_process(COMMAND git describe --always --dirty --abbrev=12
                WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}" OUTPUT_VARIABLE QUADTRACK_COMMIT
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _git_result)
if(NOT _git_result EQUAL 0 OR QUADTRACK_COMMIT STREQUAL "")
  set(QUADTRACK_COMMIT "unknown")
endif()
target_compile_definitions(quadtrack_cli PRIVATE QUADTRACK_VERSION="${PROJECT_VERSION}"
                                                 QUADTRACK_COMMIT="${QUADTRACK_COMMIT}")

# `quadtrack` links the core only: --help, --version and headless runs load no Qt library. The
# window mode runs `quadtrack-window` (built beside it) with the same arguments.
add_executable(quadtrack main.cpp)
target_link_libraries(quadtrack PRIVATE quadtrack_cli quadtrack_core quadtrack_warnings)
if(TARGET quadtrack_ui)
  target_compile_definitions(quadtrack PRIVATE QUADTRACK_HAVE_UI=1)
  add_executable(quadtrack-window window_main.cpp)
  target_link_libraries(quadtrack-window PRIVATE quadtrack_ui quadtrack_cli quadtrack_core
                                                 quadtrack_warnings)
  target_compile_definitions(quadtrack-window PRIVATE
                             QUADTRACK_VERSION_STRING="${PROJECT_VERSION}")
  # Building quadtrack builds the window program too (the README's command builds one target).
  add_dependencies(quadtrack quadtrack-window)
endif()
