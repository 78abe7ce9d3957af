# ups_runtime: time (clock, trajectory task, planning queue, stops); the drivers are ups_drivers.
file(GLOB UPS_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_runtime ${UPS_RUNTIME_SOURCES})
target_include_directories(ups_runtime PUBLIC include PRIVATE src)
target_link_libraries(ups_runtime PUBLIC ups_drivers ups_planner ups_kinematics PRIVATE ups_warnings)
