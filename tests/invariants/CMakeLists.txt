# Motion invariants at scale: random programs through compiler, VM, planner and controller,
# every set point checked by an oracle of its own (docs/motion-invariants.md).
add_library(ups_invariants STATIC generator.cpp oracle.cpp harness.cpp)
target_include_directories(ups_invariants PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ups_invariants PUBLIC ups_session PRIVATE ups_warnings)

add_executable(motion_invariants main.cpp)
target_link_libraries(motion_invariants PRIVATE ups_invariants CLI11::CLI11 ups_warnings)
target_compile_definitions(motion_invariants PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The tool's own tests: the oracle finds what it must, the harness reads runs right.
add_executable(invariants_tests invariants_test.cpp)
target_link_libraries(invariants_tests PRIVATE ups_invariants GTest::gtest_main ups_warnings)
target_compile_definitions(invariants_tests PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(invariants_tests DISCOVERY_TIMEOUT 30)

# The quick mode: fixed seeds, every set point of every run checked (no timing assertions).
foreach(robot upsarm puma upsarm-stack)
  add_test(NAME motion_invariants.quick.${robot} COMMAND motion_invariants --quick --robot ${robot})
  set_tests_properties(motion_invariants.quick.${robot} PROPERTIES LABELS invariants TIMEOUT 600)
endforeach()
