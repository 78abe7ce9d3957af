add_executable(planner_tests timing_law_test.cpp blend_path_test.cpp noalloc_test.cpp findings_test.cpp property_test.cpp
               limits_test.cpp timeline_test.cpp path_hull_test.cpp timeoptimal_test.cpp
               cartesian_joint_test.cpp cartesian_blend_test.cpp carriage_test.cpp modes_combined_test.cpp
               skip_check_test.cpp)
target_link_libraries(planner_tests PRIVATE ups_planner GTest::gtest_main ups_warnings)
# path_hull_test checks the planner's internal curve construction (planner/src/path.hpp).
target_include_directories(planner_tests PRIVATE ${PROJECT_SOURCE_DIR}/planner/src)
target_compile_definitions(planner_tests PRIVATE UPS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(planner_tests DISCOVERY_TIMEOUT 30)
