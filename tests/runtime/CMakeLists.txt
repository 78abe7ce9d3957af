add_executable(runtime_tests listing1_test.cpp trace_test.cpp servo_test.cpp listing2_test.cpp realtime_test.cpp net_test.cpp net_faults_test.cpp
                             board_plant_test.cpp carriage_board_test.cpp
                             stop_test.cpp carriage_servo_test.cpp)
target_link_libraries(runtime_tests PRIVATE ups_runtime GTest::gtest_main ups_warnings)
# The real-time tests, and the tests that run a board on the clock (wall-clock periods of a
# few ms), take the lock the busy-process determinism tests take (tests/session): one at a time.
# The board-on-clock tests (controller, board and their threads on deadlines of 4 ms of wall
# time) run alone: beside a compile-heavy or CPU-bound test on a 2-core machine their threads
# share one core and miss deadlines (about 30 s in all, so alone costs CI about 15 s).
gtest_discover_tests(runtime_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "-Realtime*:NetDriver*:ServoBoard*:WireFaults*")
gtest_discover_tests(runtime_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "Realtime*"
                     PROPERTIES RESOURCE_LOCK ups_realtime TIMEOUT 300)
gtest_discover_tests(runtime_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "NetDriver*:ServoBoard*:WireFaults*"
                     PROPERTIES RUN_SERIAL TRUE TIMEOUT 300)
