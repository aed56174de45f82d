# The bundled presets' results are a contract: runs every preset headless and compares the
# SHA-256 of its CSV with tests/golden/presets.sha256 (recorded when a change was intended;
# the issue that changed a line says why). A line may name a scenario file instead (NAME.json,
# next to the list: tests/golden/world.sha256 holds the real-world runs no preset flies). Usage:
#   cmake -DQUADTRACK=path/to/quadtrack -DGOLDEN=presets.sha256 -DWORK=dir -P check_golden.cmake
file(STRINGS "${GOLDEN}" lines)
file(MAKE_DIRECTORY "${WORK}")
set(failed "")
set(count 0)
foreach(line IN LISTS lines)
  string(REGEX MATCH "^([^ ]+) ([0-9a-f]+)$" _ "${line}")
  set(name "${CMAKE_MATCH_1}")
  set(expected "${CMAKE_MATCH_2}")
  set(scenario "${name}")
  if(name MATCHES "\\.json$")
    get_filename_component(dir "${GOLDEN}" DIRECTORY)
    set(scenario "${dir}/${name}")
    get_filename_component(name "${name}" NAME_WE)
  endif()
  execute_process(COMMAND "${QUADTRACK}" --headless --scenario "${scenario}"
                          --csv "${WORK}/${name}.csv" --summary "${WORK}/${name}.json"
                  RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    list(APPEND failed "${name} (exit ${rc})")
    continue()
  endif()
  file(SHA256 "${WORK}/${name}.csv" actual)
  if(NOT actual STREQUAL expected)
    list(APPEND failed "${name} (sha256 ${actual}, recorded ${expected})")
  endif()
  math(EXPR count "${count} + 1")
endforeach()
if(failed)
  message(FATAL_ERROR "CSVs of ${GOLDEN} changed: ${failed}")
endif()
message(STATUS "all ${count} CSVs of ${GOLDEN} equal their recorded checksums")
