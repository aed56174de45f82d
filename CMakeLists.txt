cmake_minimum_required(VERSION 3.25)
project(QuadTrack VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Quadrotor trajectory tracking with E-SSPC model predictive control")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(QUADTRACK_WERROR "Treat warnings as errors" OFF)
option(QUADTRACK_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(QUADTRACK_TSAN "Build with ThreadSanitizer (the worker/UI hand-off, tuning threads)" OFF)
option(QUADTRACK_BUILD_UI "Build the Qt desktop front end (needs Qt 6)" ON)
option(QUADTRACK_BUILD_TESTS "Build the GoogleTest suites" ON)
option(QUADTRACK_BUILD_BENCH "Build quadtrack_bench" ON)
option(QUADTRACK_FUZZ "Build the libFuzzer targets (clang; ASan + UBSan everywhere)" OFF)
option(QUADTRACK_GCC_COLLECT "Let GCC collect its garbage while compiling (less memory, slower)" OFF)

# One warnings target applied to every target of ours.
add_library(quadtrack_warnings INTERFACE)
target_compile_options(quadtrack_warnings INTERFACE -Wall -Wextra -Wshadow)
# GCC 12 reports bogus -Wrestrict on std::string operator+ at -O2/-O3 (GCC PR 105329).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(quadtrack_warnings INTERFACE -Wno-restrict)
endif()
if(QUADTRACK_WERROR)
  target_compile_options(quadtrack_warnings INTERFACE -Werror)
endif()
# Compile time: GCC collects its garbage from ~128 MB of heap on (its default on a machine of
# >= 1 GB), and this project's Eigen-heavy files grow to 0.9-1.8 GB. Without collecting, the
# objects are the same bytes (compared) and a compile needs up to ~35 % more memory (analysis.cpp
# 1.3 -> 1.8 GB): test_pid.cpp 28-31 s -> 24 s, the whole Release build on 2 cores 630 -> 599 s
# (21 December 2026). QUADTRACK_GCC_COLLECT=ON for a machine short of memory.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT QUADTRACK_GCC_COLLECT)
  target_compile_options(quadtrack_warnings INTERFACE
    --param=ggc-min-expand=1000 --param=ggc-min-heapsize=8388608)
endif()
if(QUADTRACK_SANITIZE)
  # -g1: line tables only (file:line in every report) for a smaller, faster sanitizer build.
  # UBSan without the checks that ASan or Eigen already make, which cost 30-40 % of this build's
  # compile time in the Eigen-heavy files: null and object-size (ASan reports the bad access),
  # pointer-overflow (ASan reports it once it is dereferenced), alignment (Eigen asserts its
  # alignment in Debug builds; x86 does not fault otherwise), vptr and the nonnull attributes.
  # The signed-overflow, shift, division, bounds, enum/bool, return and unreachable checks stay;
  # The fuzz build (fuzz/run.sh) leaves out the same checks (ASan is on there too).
  target_compile_options(quadtrack_warnings INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-sanitize=null,object-size,pointer-overflow,alignment,vptr,nonnull-attribute,returns-nonnull-attribute
    -fno-omit-frame-pointer -g1)
  target_link_options(quadtrack_warnings INTERFACE -fsanitize=address,undefined)
endif()
if(QUADTRACK_TSAN)
  target_compile_options(quadtrack_warnings INTERFACE -fsanitize=thread -fno-omit-frame-pointer -g1)
  target_link_options(quadtrack_warnings INTERFACE -fsanitize=thread)
endif()

if(QUADTRACK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "QUADTRACK_FUZZ needs clang (libFuzzer): CXX=clang++ cmake ...")
  endif()
  # UBSan without the checks ASan already makes, as the ASan build above: with them clang took
  # 80 s for analysis.cpp, without them 45 s (20 December 2026), and the fuzz build was the
  # CI stage that pushed the run to the edge of its budget. float-cast-overflow, the
  # signed-overflow, shift, division, bounds, enum/bool, return and unreachable checks stay.
  target_compile_options(quadtrack_warnings INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-sanitize=null,object-size,pointer-overflow,alignment,vptr,nonnull-attribute,returns-nonnull-attribute
    -fno-omit-frame-pointer -gline-tables-only)
  target_link_options(quadtrack_warnings INTERFACE -fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)

add_subdirectory(core)
if(QUADTRACK_BUILD_UI)
  add_subdirectory(ui)
endif()
add_subdirectory(app)
if(QUADTRACK_BUILD_TESTS OR QUADTRACK_FUZZ)
  add_subdirectory(fuzz)
endif()
if(QUADTRACK_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(QUADTRACK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
