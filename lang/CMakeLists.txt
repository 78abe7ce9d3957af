# ups_lang: the robot language (lexer, parser, compiler to bytecode, VM, REPL).
# It uses the planner's vocabulary (MotionCommand, PlanError, motion_word), not its planning.
file(GLOB UPS_LANG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_lang ${UPS_LANG_SOURCES})
target_include_directories(ups_lang PUBLIC include PRIVATE src)
target_link_libraries(ups_lang PUBLIC ups_planner ups_kinematics PRIVATE ups_warnings edit)
# GCC 12 reports a false -Wrestrict inside libstdc++ for `"literal" + std::string`
# (GCC bug 105329); nothing in our code overlaps.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(ups_lang PRIVATE -Wno-restrict)
endif()
