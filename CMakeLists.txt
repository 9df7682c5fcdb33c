cmake_minimum_required(VERSION 3.25)
project(meshae VERSION 0.1.0 LANGUAGES C CXX)

# Release unless the caller asks otherwise: the numerical core is unusably slow in Debug.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(MESHAE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MESHAE_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(MESHAE_ASAN_TESTS "Build the hostile-input corpus a second time under AddressSanitizer" ON)
option(MESHAE_FUZZ "Build the libFuzzer targets of every reader (fuzz/README.md; clang only, ctest -L fuzz)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(cmake/Dependencies.cmake)
include(cmake/MeshaeHelpers.cmake)

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(wire)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(tools)

if(MESHAE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MESHAE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(MESHAE_FUZZ)
  enable_testing()  # here, not in fuzz/: ctest reads the test list from the top of the build directory
  add_subdirectory(fuzz)
endif()
