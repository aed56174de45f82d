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
quadtrack_core_test(test_tuning test_tuning.cpp)
quadtrack_core_test(test_registry test_registry.cpp)
# These drive the command line in-process: they link its parser (app/) too.
target_link_libraries(test_scenario_cli PRIVATE quadtrack_cli)
# The kill test runs the real binary.
target_compile_definitions(test_scenario_cli PRIVATE QUADTRACK_BINARY="$<TARGET_FILE:quadtrack>")
add_dependencies(test_scenario_cli quadtrack)
target_link_libraries(test_tuning PRIVATE quadtrack_cli)
target_link_libraries(test_registry PRIVATE quadtrack_cli)
target_compile_definitions(test_registry PRIVATE QUADTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
quadtrack_core_test(test_live_update test_live_update.cpp)
quadtrack_core_test(test_bad_values test_bad_values.cpp)
target_link_libraries(test_bad_values PRIVATE quadtrack_cli)
quadtrack_core_test(test_run_history test_run_history.cpp)
quadtrack_core_test(test_environment test_environment.cpp)
quadtrack_core_test(test_qp test_qp.cpp)
quadtrack_core_test(test_nmpc test_nmpc.cpp)
quadtrack_core_test(test_learning test_learning.cpp)
target_link_libraries(test_learning PRIVATE quadtrack_cli)
quadtrack_core_test(test_reference test_reference.cpp)
quadtrack_core_test(test_analysis test_analysis.cpp)
quadtrack_core_test(test_montecarlo test_montecarlo.cpp)
quadtrack_core_test(test_shortest_double test_shortest_double.cpp)
quadtrack_core_test(test_csv_stream test_csv_stream.cpp)
target_link_libraries(test_montecarlo PRIVATE quadtrack_cli)
target_link_libraries(test_analysis PRIVATE quadtrack_cli)
quadtrack_core_test(test_report test_report.cpp)
target_link_libraries(test_report PRIVATE quadtrack_cli)
# The fuzz targets on their corpus and on every input a fuzzer found (fuzz/).
quadtrack_core_test(test_fuzz_replay test_fuzz_replay.cpp)
target_link_libraries(test_fuzz_replay PRIVATE quadtrack_fuzz_harnesses)
target_compile_definitions(test_fuzz_replay PRIVATE QUADTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Replaces the global operator new, so it gets an executable of its own.
quadtrack_core_test(test_no_alloc test_no_alloc.cpp)
# Its replacement operator delete frees what its operator new mallocs; once inlined (-O1 and up)
# GCC 12 takes that for a mismatched new/free.
target_compile_options(test_no_alloc PRIVATE -Wno-mismatched-new-delete)

# The app binary as a smoke test: a short circle through the real command line.
add_test(NAME app_smoke_headless_circle
         COMMAND quadtrack --headless --scenario mpc-circle --duration 2 --summary -)
set_tests_properties(app_smoke_headless_circle PROPERTIES LABELS core
                     PASS_REGULAR_EXPRESSION "\"status\": \"finished\"")
# The Slurm script's job modes, run as Slurm runs them (no Slurm needed).
add_test(NAME cluster_script_shards_merge
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_cluster_script.sh $<TARGET_FILE:quadtrack>
                 ${PROJECT_SOURCE_DIR}/resources/cluster/slurm-study.sh)
set_tests_properties(cluster_script_shards_merge PROPERTIES LABELS core)
# The presets' CSVs, byte for byte (tests/golden/presets.sha256).
add_test(NAME presets_golden_csv
         COMMAND ${CMAKE_COMMAND} -DQUADTRACK=$<TARGET_FILE:quadtrack>
                 -DGOLDEN=${CMAKE_CURRENT_SOURCE_DIR}/golden/presets.sha256
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/golden -P ${CMAKE_CURRENT_SOURCE_DIR}/check_golden.cmake)
set_tests_properties(presets_golden_csv PROPERTIES LABELS core)
# The real world's runs too (tests/golden/world.sha256: every option of docs/model.md §13 on,
# through the extended plant, the noise streams and the constrained QP; no preset flies them).
add_test(NAME world_golden_csv
         COMMAND ${CMAKE_COMMAND} -DQUADTRACK=$<TARGET_FILE:quadtrack>
                 -DGOLDEN=${CMAKE_CURRENT_SOURCE_DIR}/golden/world.sha256
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/golden-world -P ${CMAKE_CURRENT_SOURCE_DIR}/check_golden.cmake)
set_tests_properties(world_golden_csv PROPERTIES LABELS core)
# Bad input exits 2 exactly, naming the field (a crash would exit otherwise and fail).
add_test(NAME app_smoke_bad_input
         COMMAND ${CMAKE_COMMAND} -DEXPECT=2 "-DSTDERR_MATCHES=mpc\\.hc: got 0"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exit.cmake --
                 $<TARGET_FILE:quadtrack> --headless --scenario mpc-circle --set mpc.hc=0)
set_tests_properties(app_smoke_bad_input PROPERTIES LABELS core)
add_test(NAME app_smoke_diverged
         COMMAND ${CMAKE_COMMAND} -DEXPECT=3 "-DSTDERR_MATCHES=diverged: .*not finite"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exit.cmake --
                 $<TARGET_FILE:quadtrack> --headless --scenario mpc-circle
                 --set vehicle.thrust_coeff=1e-308 --summary -)
set_tests_properties(app_smoke_diverged PROPERTIES LABELS core)

# The window without a display: a clear message and exit 2 (not Qt's abort).
if(TARGET quadtrack_ui)
  # --help, --version and headless runs load no Qt: quadtrack links the core only and starts
  # quadtrack-window for the window mode.
  add_test(NAME app_headless_loads_no_qt
           COMMAND ${CMAKE_COMMAND} -DQUADTRACK=$<TARGET_FILE:quadtrack>
                   -DWINDOW=$<TARGET_FILE:quadtrack-window>
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_qt.cmake)
  set_tests_properties(app_headless_loads_no_qt PROPERTIES LABELS core)
  add_test(NAME app_window_without_display
           COMMAND ${CMAKE_COMMAND} -DEXPECT=2 "-DSTDERR_MATCHES=needs a display.*--headless.*xvfb-run"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exit.cmake --
                   $<TARGET_FILE:quadtrack> --scenario mpc-circle)
  set_tests_properties(app_window_without_display PROPERTIES LABELS core
                       ENVIRONMENT "DISPLAY=;WAYLAND_DISPLAY=;QT_QPA_PLATFORM=")
  # A capture of a scenario it cannot open fails (a window would open the last one instead).
  add_test(NAME app_capture_of_a_bad_scenario
           COMMAND ${CMAKE_COMMAND} -DEXPECT=2
                   "-DSTDERR_MATCHES=got pid-setpoint.*did you mean .mpc-setpoint.*Nothing was captured"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exit.cmake --
                   $<TARGET_FILE:quadtrack> --scenario pid-setpoint --screenshot
                   ${CMAKE_CURRENT_BINARY_DIR}/never-written.png)
  set_tests_properties(app_capture_of_a_bad_scenario PROPERTIES LABELS ui
                       ENVIRONMENT "QT_QPA_PLATFORM=offscreen")
endif()

# Desktop tests (Qt, offscreen): only when the UI is built.
if(TARGET quadtrack_ui)
  find_package(Qt6 REQUIRED COMPONENTS Test)
  add_executable(test_ui test_ui.cpp ui_test_main.cpp)
  target_link_libraries(test_ui PRIVATE quadtrack_ui quadtrack_cli quadtrack_core GTest::gtest Qt6::Test
                                        nlohmann_json::nlohmann_json quadtrack_warnings)
  target_compile_definitions(test_ui PRIVATE
                             QUADTRACK_WINDOW_BINARY="$<TARGET_FILE:quadtrack-window>")
  add_dependencies(test_ui quadtrack-window)
  gtest_discover_tests(test_ui DISCOVERY_TIMEOUT 120
    PROPERTIES LABELS ui ENVIRONMENT "QT_QPA_PLATFORM=offscreen;QT3D_RENDERER=opengl")

  # Real pixels: the window under Xvfb with software OpenGL (skips without an X server).
  add_executable(test_ui_screenshot test_ui_screenshot.cpp ui_test_main.cpp)
  target_link_libraries(test_ui_screenshot PRIVATE quadtrack_ui quadtrack_core GTest::gtest
                                                   Qt6::Test quadtrack_warnings)
  target_compile_definitions(test_ui_screenshot PRIVATE QUADTRACK_SCREENSHOT_TEST=1
                             QUADTRACK_BINARY="$<TARGET_FILE:quadtrack>")
  add_dependencies(test_ui_screenshot quadtrack)
  set(QUADTRACK_ARTIFACTS "${CMAKE_BINARY_DIR}/artifacts")
  find_program(XVFB_RUN xvfb-run)
  if(XVFB_RUN)
    add_test(NAME ui_screenshot
             COMMAND ${XVFB_RUN} -a -s "-screen 0 1920x1200x24" $<TARGET_FILE:test_ui_screenshot>)
  else()
    add_test(NAME ui_screenshot COMMAND test_ui_screenshot)
  endif()
  set(screenshot_env "QT_QPA_PLATFORM=xcb;LIBGL_ALWAYS_SOFTWARE=1;QT3D_RENDERER=opengl;QUADTRACK_ARTIFACTS=${QUADTRACK_ARTIFACTS};QT_LOGGING_RULES=Qt3D.*=false")
  set_tests_properties(ui_screenshot PROPERTIES LABELS ui TIMEOUT 300
    ENVIRONMENT "${screenshot_env}" SKIP_RETURN_CODE 77)
  # The layout on small screens: 1280x720, and 1920x1080 at 150 % (1280x720 logical pixels).
  if(XVFB_RUN)
    add_test(NAME ui_layout_1280x720
             COMMAND ${XVFB_RUN} -a -s "-screen 0 1280x720x24" $<TARGET_FILE:test_ui_screenshot>
                     --gtest_filter=Layout.*)
    add_test(NAME ui_layout_1920x1080_at_150
             COMMAND ${XVFB_RUN} -a -s "-screen 0 1920x1080x24" $<TARGET_FILE:test_ui_screenshot>
                     --gtest_filter=Layout.*)
    set_tests_properties(ui_layout_1280x720 PROPERTIES LABELS ui TIMEOUT 120
      ENVIRONMENT "${screenshot_env}" SKIP_RETURN_CODE 77)
    set_tests_properties(ui_layout_1920x1080_at_150 PROPERTIES LABELS ui TIMEOUT 120
      ENVIRONMENT "${screenshot_env};QT_SCALE_FACTOR=1.5" SKIP_RETURN_CODE 77)
  endif()
endif()
