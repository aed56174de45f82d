find_package(GTest REQUIRED)
include(GoogleTest)

# Core tests link only quadtrack_core (no Qt).
function(quadtrack_core_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE quadtrack_core GTest::gtest GTest::gtest_main
                                        nlohmann_json::nlohmann_json quadtrack_warnings)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)
endfunction()

quadtrack_core_test(test_dynamics test_dynamics.cpp)
quadtrack_core_test(test_integrator test_integrator.cpp)
quadtrack_core_test(test_pid test_pid.cpp)
quadtrack_core_test(test_esspc test_esspc.cpp)
quadtrack_core_test(test_closed_loop test_closed_loop.cpp)
quadtrack_core_test(test_scenario_cli test_scenario_cli.cpp)
# Replaces the global operator new, so it gets an executable of its own.
quadtrack_core_test(test_no_alloc test_no_alloc.cpp)

# The app binary as a smoke test: a short circle through the real command line.
add_test(NAME app_smoke_headless_circle
         COMMAND quadtrack --headless --scenario mpc-circle --duration 2 --summary -)
set_tests_properties(app_smoke_headless_circle PROPERTIES LABELS core
                     PASS_REGULAR_EXPRESSION "\"status\": \"finished\"")
add_test(NAME app_smoke_bad_input COMMAND quadtrack --headless --scenario mpc-circle --set mpc.hc=0)
set_tests_properties(app_smoke_bad_input PROPERTIES LABELS core WILL_FAIL TRUE)
