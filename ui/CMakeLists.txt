# quadtrack_ui: the Qt 6 desktop front end. Built only when Qt 6 is found, so the core and its
# tests never need Qt.
find_package(Qt6 6.4 COMPONENTS Widgets Charts Svg 3DCore 3DRender 3DExtras 3DInput 3DLogic OpenGL Test)
if(NOT Qt6_FOUND)
  message(STATUS "Qt 6 not found: the desktop app is not built (headless only)")
  return()
endif()
set(CMAKE_AUTOMOC ON)

add_library(quadtrack_ui STATIC
  src/handoff.h
  src/screen_fit.h
  src/flight_ahead.h src/flight_ahead.cpp
  src/simulation_worker.h src/simulation_worker.cpp
  src/scenario_model.h src/scenario_model.cpp
  src/number_editor.h src/number_editor.cpp
  src/number_spin_box.h src/number_spin_box.cpp
  src/panels.h src/panels.cpp
  src/plot_trace.h src/plot_trace.cpp
  src/plot_panel.h src/plot_panel.cpp
  src/signal_browser.h src/signal_browser.cpp
  src/scene_view.h src/scene_view.cpp
  src/tuning_dialog.h src/tuning_dialog.cpp
  src/compare_panel.h src/compare_panel.cpp
  src/sweep_dialog.h src/sweep_dialog.cpp
  src/analysis_panel.h src/analysis_panel.cpp
  src/montecarlo_dialog.h src/montecarlo_dialog.cpp
  src/learn_dialog.h src/learn_dialog.cpp
  src/main_window.h src/main_window.cpp
  src/capture.h src/capture.cpp
  src/close_on_signals.h src/close_on_signals.cpp
  src/allocator.h src/allocator.cpp)
target_include_directories(quadtrack_ui PUBLIC src)
target_compile_definitions(quadtrack_ui PUBLIC QT_NO_CAST_FROM_ASCII QT_NO_FOREACH)
target_link_libraries(quadtrack_ui
  PUBLIC quadtrack_core Qt6::Widgets Qt6::Charts Qt6::Svg Qt6::3DCore Qt6::3DRender
         Qt6::3DExtras Qt6::3DInput Qt6::3DLogic
  PUBLIC nlohmann_json::nlohmann_json
  PRIVATE quadtrack_warnings)
