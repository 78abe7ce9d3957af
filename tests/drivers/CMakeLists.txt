# The drivers' own tests (ups_drivers alone: no planner, no controller): the wire format and
# its CRC, the emulated board's checks, pacing and watchdog, and the board driver's cycle
# without allocation (a counting operator new, alloc_counter.cpp).
file(GLOB UPS_DRIVERS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(drivers_tests ${UPS_DRIVERS_TEST_SOURCES})
target_link_libraries(drivers_tests PRIVATE ups_drivers GTest::gtest_main ups_warnings)
# The tests that run a board on the clock take turns with the other real-time tests (the lock
# of tests/runtime and tests/session).
gtest_discover_tests(drivers_tests DISCOVERY_TIMEOUT 30 PROPERTIES RESOURCE_LOCK ups_realtime TIMEOUT 300)
