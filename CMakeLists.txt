cmake_minimum_required(VERSION 3.22)
project(sphd VERSION 0.1.0 DESCRIPTION "WCSPH fluid simulation service" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPH_BUILD_TESTS "Build the GoogleTest suites (run with ctest)" ON)
option(SPH_BUILD_BENCHMARKS "Build the benchmark programs" ON)
# The instruction set the project's own code is compiled for (-march=...). x86-64-v3 (AVX2 + FMA,
# every x86 CPU since 2013-2015, RHEL 10's baseline) is what the engine's pair loops are tuned
# for; "native" tunes for the building machine; "" keeps the compiler's default (any x86-64).
# sphd and sph_bench check at start that the CPU has what the build needs.
set(SPH_ARCH "x86-64-v3" CACHE STRING "CPU the build targets (-march value; empty = compiler default)")
# Hardening builds (docs/hardening.md): sanitizers for every project target, e.g.
# -DSPH_SANITIZE=address,undefined or -DSPH_SANITIZE=thread, and the libFuzzer targets in fuzz/
# (clang only; the project's code then also gets coverage instrumentation).
set(SPH_SANITIZE "" CACHE STRING "Sanitizers for the project's targets (-fsanitize=...), empty = none")
option(SPH_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
if(SPH_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SPH_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
if(SPH_FUZZ AND NOT SPH_SANITIZE)
  message(FATAL_ERROR "SPH_FUZZ needs a sanitizer runtime: -DSPH_SANITIZE=address,undefined")
endif()

# Both programs land in build/bin/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)
find_package(spdlog REQUIRED)
find_package(absl REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC REQUIRED)

include(cmake/SphHelpers.cmake)

add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
if(SPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(validation)
endif()
if(SPH_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(SPH_FUZZ)
  add_subdirectory(fuzz)
endif()
