# ups_drivers: the boundary to the hardware — Command, MotionDriver/IoPort, the ideal driver,
# the servo emulator, the UDP board driver and the emulated board. On kinematics alone.
file(GLOB UPS_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_drivers ${UPS_DRIVERS_SOURCES})
target_include_directories(ups_drivers PUBLIC include PRIVATE src)
target_link_libraries(ups_drivers PUBLIC ups_kinematics PRIVATE ups_warnings)
