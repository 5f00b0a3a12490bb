cmake_minimum_required(VERSION 3.22)
project(orthofuse VERSION 0.1.0 LANGUAGES CXX)

# Release unless the caller says otherwise: the mapping pipeline is unusable at -O0.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(ORTHOFUSE_BUILD_TESTS "Build the tests" ON)
option(ORTHOFUSE_WERROR "Treat warnings as errors" OFF)
option(ORTHOFUSE_BUILD_BENCHMARKS "Build the benchmarks (bench/)" ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(OrthofuseHelpers)
include(OrthofuseDependencies)

# Every include is spelled from the repository root: #include "core/camera.h".
include_directories(${CMAKE_CURRENT_SOURCE_DIR})

if(ORTHOFUSE_BUILD_TESTS)
  enable_testing()
endif()

# Private headers (<module>/internal/) are only for their own module: checked at every build.
add_custom_target(check_private_headers ALL
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/CheckPrivateHeaders.cmake
  COMMENT "Checking that no module includes another's internal/ headers" VERBATIM)

# Libraries, each a folder and an idea (docs/architecture.md has the picture):
#   core/base <- core/geometry <- core/sources <- core/slam <- gps_sync
#   core/geometry <- blender <- render
#   blender + gps_sync <- app/sim, app/eval <- app/pipeline <- app (the executable)
add_subdirectory(core)
add_subdirectory(gps_sync)
add_subdirectory(blender)
add_subdirectory(render)
add_subdirectory(app)
if(ORTHOFUSE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(ORTHOFUSE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
