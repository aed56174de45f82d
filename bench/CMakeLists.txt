add_executable(quadtrack_bench bench_main.cpp)
target_link_libraries(quadtrack_bench PRIVATE quadtrack_core quadtrack_warnings)
# The process figures start the real command.
target_compile_definitions(quadtrack_bench PRIVATE QUADTRACK_BINARY="$<TARGET_FILE:quadtrack>")
add_dependencies(quadtrack_bench quadtrack)

if(TARGET quadtrack_ui)
  add_executable(quadtrack_ui_bench ui_bench.cpp)
  target_link_libraries(quadtrack_ui_bench PRIVATE quadtrack_ui quadtrack_core quadtrack_warnings)
endif()
