# ups_planner: MotionCommand → Segment (the timing law of §4.1, blends of §4.2), sampling.
file(GLOB UPS_PLANNER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_planner ${UPS_PLANNER_SOURCES})
target_include_directories(ups_planner PUBLIC include PRIVATE src)
target_link_libraries(ups_planner PUBLIC ups_kinematics PRIVATE ups_warnings)
