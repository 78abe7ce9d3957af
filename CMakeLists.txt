cmake_minimum_required(VERSION 3.25)
project(ups VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# What a build makes beyond the libraries and programs. On in this tree's own build; off when
# ups is a subproject of another (add_subdirectory), which then needs none of their
# dependencies (GoogleTest, Google Benchmark, lua5.4, clang).
option(UPS_TESTS "Build the tests (tests/, the fuzz targets' replays; needs GoogleTest)" ${PROJECT_IS_TOP_LEVEL})
option(UPS_BENCH "Build the benchmarks (bench/; needs Google Benchmark)" ${PROJECT_IS_TOP_LEVEL})
option(UPS_ORACLE "Build the differential oracle of the language (tests/oracle/; needs lua5.4)" ${PROJECT_IS_TOP_LEVEL})
option(UPS_FUZZ "Build the libFuzzer programs (fuzz/; needs clang: the fuzz preset)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt_cxx)
find_package(CLI11 REQUIRED)
if(UPS_TESTS)
  find_package(GTest REQUIRED)
endif()
if(UPS_BENCH)
  find_package(benchmark REQUIRED)
endif()
find_package(orocos_kdl QUIET)

# Project-wide warnings: every target of ours links this.
add_library(ups_warnings INTERFACE)
target_compile_options(ups_warnings INTERFACE -Wall -Wextra -Wpedantic)

if(UPS_TESTS)
  enable_testing()
  include(GoogleTest)
endif()
include(cmake/pch.cmake)

find_package(Threads REQUIRED)

# The flow: lang -> planner -> runtime -> driver; kinematics is a leaf all may use; session
# runs a program on a robot and a driver; apps are options and one call into session.
set(UPS_ROOMS kinematics planner drivers runtime lang session view apps)
if(UPS_TESTS)
  list(APPEND UPS_ROOMS tests)
endif()
if(UPS_BENCH)
  list(APPEND UPS_ROOMS bench)
endif()
foreach(dir ${UPS_ROOMS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# Reliability machinery (docs/reliability.md). The sanitizer and fuzzing trees are configured
# by CMakePresets.json; these switches say what each tree builds.
if(UPS_ORACLE AND UPS_TESTS)
  add_subdirectory(tests/oracle)
endif()
# The fuzz targets' entry points, replayed on their seeds and regressions by every tree's
# suite; with UPS_FUZZ also the libFuzzer programs.
if(UPS_TESTS OR UPS_FUZZ)
  add_subdirectory(fuzz)
endif()

# cmake --install, and the package find_package(ups) finds (cmake/install.cmake).
include(cmake/install.cmake)

# Precompiled headers for every target made above (cmake/pch.cmake).
ups_apply_pch()
