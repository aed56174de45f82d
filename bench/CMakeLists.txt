add_executable(quadtrack_bench bench_main.cpp)
target_link_libraries(quadtrack_bench PRIVATE quadtrack_core quadtrack_warnings)

if(TARGET quadtrack_ui)
  add_executable(quadtrack_ui_bench ui_bench.cpp)
  target_link_libraries(quadtrack_ui_bench PRIVATE quadtrack_ui quadtrack_core quadtrack_warnings)
endif()
