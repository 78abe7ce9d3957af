# ups_drivers: the boundary to the hardware — Command, MotionDriver/IoPort, the ideal driver,
# the servo emulator, the UDP board driver and the emulated board. On kinematics alone.
file(GLOB UPS_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_drivers ${UPS_DRIVERS_SOURCES})
target_include_directories(ups_drivers PUBLIC include PRIVATE src)
target_link_libraries(ups_drivers PUBLIC ups_kinematics PRIVATE ups_warnings)
# The servo emulator's sample loops are written with selects instead of branches so that they
# vectorise; -fno-trapping-math lets the compiler evaluate both sides of a select (a division
# by a zero acceleration whose result is not selected). No result changes: every operation
# is still the same IEEE operation, rounded the same way.
set_source_files_properties(src/servo.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
