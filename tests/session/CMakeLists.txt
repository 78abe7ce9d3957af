# The session's guarantees, without the command line: one pass checked ahead, stops and
# faults, outputs, exit codes; and the real-time core's (realtime_core_test.cpp: no allocation
# on the clock thread, counted by alloc_counter.cpp's operator new; a parked planning thread).
add_executable(session_tests session_test.cpp realtime_core_test.cpp carriage_run_test.cpp alloc_counter.cpp)
target_link_libraries(session_tests PRIVATE ups_session GTest::gtest_main ups_warnings)
target_compile_definitions(session_tests PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The real-time tests and the determinism tests that load the machine with busy processes
# never run at the same time (one CTest resource lock): neither may slow the other down.
gtest_discover_tests(session_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "-Realtime*:SessionDeterminism*")
gtest_discover_tests(session_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "Realtime*:SessionDeterminism*-RealtimeBoard*"
                     PROPERTIES RESOURCE_LOCK ups_realtime TIMEOUT 300)
# A controller and a board on the clock: alone (tests/runtime/CMakeLists.txt says why).
gtest_discover_tests(session_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "RealtimeBoard*"
                     PROPERTIES RUN_SERIAL TRUE TIMEOUT 300)
