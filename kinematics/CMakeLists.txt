# ups_kinematics: the three spaces, the four maps, robot descriptions. A leaf: depends on
# nothing of ours.
set(UPS_DEFAULT_ROBOT ${PROJECT_SOURCE_DIR}/examples/robots/upsarm.toml)
set(UPS_DEFAULT_ROBOT_CPP ${CMAKE_CURRENT_BINARY_DIR}/default_robot.cpp)
add_custom_command(
  OUTPUT ${UPS_DEFAULT_ROBOT_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${UPS_DEFAULT_ROBOT} -DOUT=${UPS_DEFAULT_ROBOT_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${UPS_DEFAULT_ROBOT} ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  COMMENT "Embedding the default robot description")

file(GLOB UPS_KIN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_kinematics ${UPS_KIN_SOURCES} ${UPS_DEFAULT_ROBOT_CPP})
target_include_directories(ups_kinematics PUBLIC include PRIVATE src)
target_link_libraries(ups_kinematics PUBLIC Eigen3::Eigen PRIVATE tomlplusplus::tomlplusplus PkgConfig::NLOPT ups_warnings)
