cmake_minimum_required(VERSION 3.25)
project(ups VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(NLopt REQUIRED CONFIG PATHS /usr/lib/x86_64-linux-gnu/cmake/nlopt_cxx NO_DEFAULT_PATH)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(orocos_kdl QUIET)

# Project-wide warnings: every target of ours links this.
add_library(ups_warnings INTERFACE)
target_compile_options(ups_warnings INTERFACE -Wall -Wextra -Wpedantic)

enable_testing()
include(GoogleTest)
include(cmake/pch.cmake)

find_package(Threads REQUIRED)

# The flow: lang -> planner -> runtime -> driver; kinematics is a leaf all may use; session
# runs a program on a robot and a driver; apps are options and one call into session.
foreach(dir kinematics planner drivers runtime lang session apps tests bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# Reliability machinery (docs/reliability.md). The sanitizer and fuzzing trees are configured
# by CMakePresets.json; these switches say what each tree builds.
option(UPS_BENCH "Build the benchmarks (bench/) with everything else" ON)
option(UPS_ORACLE "Build the differential oracle of the language (tests/oracle/; needs lua5.4)" ON)
option(UPS_FUZZ "Build the libFuzzer programs (fuzz/; needs clang: the fuzz preset)" OFF)
if(NOT UPS_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  set_property(DIRECTORY bench PROPERTY EXCLUDE_FROM_ALL TRUE)
endif()
if(UPS_ORACLE)
  add_subdirectory(tests/oracle)
endif()
# The fuzz targets' entry points, replayed on their seeds and regressions by every tree's
# suite; with UPS_FUZZ also the libFuzzer programs.
add_subdirectory(fuzz)

# Precompiled headers for every target made above (cmake/pch.cmake).
ups_apply_pch()
