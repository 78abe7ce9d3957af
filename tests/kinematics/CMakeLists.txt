# Kinematics tests: one binary, discovered by CTest. It replaces global operator new with a
# counting one (alloc_counter.cpp) to prove the hot paths allocate nothing.
file(GLOB UPS_KIN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(ups_kinematics_tests ${UPS_KIN_TEST_SOURCES})
target_link_libraries(ups_kinematics_tests PRIVATE ups_kinematics GTest::gtest_main ups_warnings)
target_include_directories(ups_kinematics_tests PRIVATE ${PROJECT_SOURCE_DIR}/kinematics/src)
target_link_libraries(ups_kinematics_tests PRIVATE tomlplusplus::tomlplusplus)
target_compile_definitions(ups_kinematics_tests PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The determinism test that loads the machine with busy processes takes the real-time tests'
# lock (tests/session): neither may slow the other down.
gtest_discover_tests(ups_kinematics_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-Determinism.SameCallsSameResultsOnALoadedMachine")
gtest_discover_tests(ups_kinematics_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "Determinism.SameCallsSameResultsOnALoadedMachine"
                     PROPERTIES RESOURCE_LOCK ups_realtime)
