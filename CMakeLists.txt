cmake_minimum_required(VERSION 3.22)
project(iaknn VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(IAKNN_BUILD_TESTS "Build the GoogleTest suites" ON)
option(IAKNN_BUILD_BENCH "Build the benchmarks" ON)
# AddressSanitizer + UndefinedBehaviorSanitizer over everything built here
# (scripts/test.sh --sanitize). Third-party libraries stay uninstrumented;
# tests/sanitizers/*.supp says why each of their reports is suppressed.
option(IAKNN_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(IAKNN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer targets in tests/fuzz (clang; scripts/fuzz.sh). Instruments the
# project's code for coverage and ASan/UBSan; tests and benchmarks are off.
option(IAKNN_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(IAKNN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IAKNN_FUZZ needs clang: configure with CC=clang CXX=clang++ (scripts/fuzz.sh does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  set(IAKNN_BUILD_TESTS OFF)
  set(IAKNN_BUILD_BENCH OFF)
endif()

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
find_package(NLopt REQUIRED)  # iaknn calibrate: derivative-free search
find_package(ZLIB REQUIRED)  # deflating dataset chunks off the producer thread
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 content checksums
# Torch targets are imported here so every directory that links the predictor
# sees them.
find_package(Torch REQUIRED)

# SUMO's own CMake config (Debian ships it in /usr/share/sumo/cmake) is not
# on the default search path; the libraries and headers are, so locate them
# directly.
find_path(SUMO_INCLUDE_DIR libsumo/libsumo.h REQUIRED)
find_library(SUMO_LIBSUMO libsumocpp.so REQUIRED)
find_library(SUMO_LIBTRACI libtracicpp.so REQUIRED)
find_program(SUMO_BINARY sumo REQUIRED)
get_filename_component(SUMO_HOME_DIR "${SUMO_BINARY}" DIRECTORY)
set(SUMO_HOME_DIR /usr/share/sumo CACHE PATH "SUMO_HOME used at run time")

# Version string recorded in every output: written at build time (not at
# configure time) into one small source of iaknn_core.
set(IAKNN_VERSION_CPP ${CMAKE_BINARY_DIR}/generated/core/version.cpp)
add_custom_target(iaknn_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DPROJECT_VERSION=${PROJECT_VERSION}
          -DOUT=${IAKNN_VERSION_CPP} -P ${CMAKE_SOURCE_DIR}/cmake/write_version.cmake
  BYPRODUCTS ${IAKNN_VERSION_CPP}
  COMMENT "iaknn version from git describe")

add_subdirectory(networks)
set(IAKNN_SCENARIO_DIR ${CMAKE_SOURCE_DIR}/scenarios)
configure_file(core/build_config.h.in ${CMAKE_BINARY_DIR}/generated/core/build_config.h @ONLY)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(predictor)
add_subdirectory(eval)
add_subdirectory(apps)

if(IAKNN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(IAKNN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(IAKNN_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
