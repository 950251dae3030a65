# monoalt: vision-based terrain hold for small fixed-wing UAVs (ground-station daemon).
cmake_minimum_required(VERSION 3.25)
project(monoalt VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MONOALT_WERROR "Treat warnings as errors" OFF)
set(MONOALT_SANITIZE "" CACHE STRING "Sanitizers: address, undefined, thread (comma-separated)")
option(MONOALT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MONOALT_BUILD_BENCH "Build the Google Benchmark programs" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(MonoaltWarnings)
include(MonoaltDependencies)

add_subdirectory(src)

if(MONOALT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MONOALT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
