add_executable(runtime_tests listing1_test.cpp trace_test.cpp servo_test.cpp listing2_test.cpp realtime_test.cpp net_test.cpp net_faults_test.cpp
                             stop_test.cpp)
target_link_libraries(runtime_tests PRIVATE ups_runtime GTest::gtest_main ups_warnings)
# The real-time tests take the lock the busy-process determinism tests take (tests/session).
gtest_discover_tests(runtime_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "-Realtime*")
gtest_discover_tests(runtime_tests DISCOVERY_TIMEOUT 30 TEST_FILTER "Realtime*" PROPERTIES RESOURCE_LOCK ups_realtime)
