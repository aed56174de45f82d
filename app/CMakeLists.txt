# The command line of both modes (CLI11, header-only) in a small library that the tests link,
# and the thin `quadtrack` executable.
find_package(CLI11 2.1 REQUIRED)
add_library(quadtrack_cli STATIC command_line.h command_line.cpp)
target_include_directories(quadtrack_cli PUBLIC .)
target_link_libraries(quadtrack_cli PUBLIC quadtrack_core PRIVATE CLI11::CLI11 quadtrack_warnings)
target_compile_definitions(quadtrack_cli PRIVATE QUADTRACK_VERSION="${PROJECT_VERSION}")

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
