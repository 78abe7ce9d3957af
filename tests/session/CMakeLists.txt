# The session's guarantees, without the command line: one pass checked ahead, stops and
# faults, outputs, exit codes.
add_executable(session_tests session_test.cpp)
target_link_libraries(session_tests PRIVATE ups_session GTest::gtest_main ups_warnings)
target_compile_definitions(session_tests PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(session_tests DISCOVERY_TIMEOUT 30)
