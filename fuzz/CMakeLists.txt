# Fuzz targets (harnesses.h). The harness library builds with any compiler: the suite's replay
# test links it and feeds it the seed corpus and every regression input. The libFuzzer
# executables need clang and QUADTRACK_FUZZ=ON (see .ci/run and fuzz/run.sh).
add_library(quadtrack_fuzz_harnesses STATIC harnesses.h harnesses.cpp)
target_include_directories(quadtrack_fuzz_harnesses PUBLIC .)
target_link_libraries(quadtrack_fuzz_harnesses PUBLIC quadtrack_core quadtrack_cli
                      PRIVATE quadtrack_warnings)

# The dictionary comes from the registry, so it never falls behind the scenario fields.
add_executable(quadtrack_fuzz_dict make_dict.cpp)
target_link_libraries(quadtrack_fuzz_dict PRIVATE quadtrack_core quadtrack_cli quadtrack_warnings)

if(QUADTRACK_FUZZ)
  foreach(pair scenario:scenarioFile overrides:overrides specs:specs command_line:commandLine
               shortest_double:shortestDouble)
    string(REPLACE ":" ";" parts ${pair})
    list(GET parts 0 name)
    list(GET parts 1 function)
    add_executable(fuzz_${name} fuzz_main.cpp)
    target_compile_definitions(fuzz_${name} PRIVATE QUADTRACK_FUZZ_TARGET=${function})
    target_link_libraries(fuzz_${name} PRIVATE quadtrack_fuzz_harnesses quadtrack_warnings)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
