# ups_session: running a program on a robot and a driver (the run's policy: lookahead checks,
# stops and faults, signals, writers, exit codes). apps/ are options and one call into it.
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBEDIT REQUIRED IMPORTED_TARGET libedit)
file(GLOB UPS_SESSION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_session ${UPS_SESSION_SOURCES})
target_include_directories(ups_session PUBLIC include PRIVATE src)
target_link_libraries(ups_session PUBLIC ups_lang ups_runtime ups_planner ups_kinematics
                      PRIVATE nlohmann_json::nlohmann_json ups_warnings Threads::Threads PkgConfig::LIBEDIT)
target_compile_definitions(ups_session PRIVATE UPS_SESSION_VERSION="${PROJECT_VERSION}")
