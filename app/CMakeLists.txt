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
# Statically linked (a static PIE: address randomisation stays): the dynamic loader's mapping and
# relocation of libstdc++, libm and libc were half of `--help` (4.8 -> 2.7 ms) and ~3 ms of every
# headless run (issue 10). It uses no NSS, dlopen or named locales, which static glibc restricts.
# Not with the sanitizers, whose runtimes are shared libraries; off if the toolchain cannot.
option(QUADTRACK_STATIC_CLI "Link the quadtrack command statically (static PIE)" ON)
if(QUADTRACK_STATIC_CLI AND NOT QUADTRACK_SANITIZE AND NOT QUADTRACK_TSAN AND NOT QUADTRACK_FUZZ)
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_LINK_OPTIONS -static-pie)
  check_cxx_source_compiles("#include <string>\nint main(int c, char**) { return std::to_string(c).size() > 9; }"
                            QUADTRACK_CAN_LINK_STATIC_PIE)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  if(QUADTRACK_CAN_LINK_STATIC_PIE)
    target_link_options(quadtrack PRIVATE -static-pie)
  endif()
endif()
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
