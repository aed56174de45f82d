add_executable(quadtrack_bench bench_main.cpp)
target_link_libraries(quadtrack_bench PRIVATE quadtrack_core quadtrack_warnings)
# The process figures start the real command.
# The real world's run is the recorded one of tests/golden (world.sha256).
target_compile_definitions(
  quadtrack_bench PRIVATE QUADTRACK_BINARY="$<TARGET_FILE:quadtrack>"
                          QUADTRACK_WORLD_SCENARIO="${PROJECT_SOURCE_DIR}/tests/golden/world-circle.json")
add_dependencies(quadtrack_bench quadtrack)

if(TARGET quadtrack_ui)
  add_executable(quadtrack_ui_bench ui_bench.cpp)
  target_link_libraries(quadtrack_ui_bench PRIVATE quadtrack_ui quadtrack_core quadtrack_warnings)
endif()

# The kernels one at a time, with Google Benchmark (libbenchmark-dev) where it is installed.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(quadtrack_micro_bench micro_bench.cpp)
  target_link_libraries(quadtrack_micro_bench PRIVATE quadtrack_core benchmark::benchmark
                                                      quadtrack_warnings)
endif()
