# ups_lang: the robot language (lexer, parser, code generator and verifier, VM, REPL).
# It uses the planner's vocabulary (MotionCommand, PlanError, motion_word), not its planning.
file(GLOB UPS_LANG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ups_lang ${UPS_LANG_SOURCES})
target_include_directories(ups_lang PUBLIC include PRIVATE src)
target_link_libraries(ups_lang PUBLIC ups_planner ups_kinematics PRIVATE ups_warnings)
# Debug builds check the VM's stack depth before every instruction against the verifier's
# (vm.cpp); release builds check it at every return and at the end of the program.
option(UPS_LANG_CHECK_STACK "Check the VM stack depth at every instruction" OFF)
target_compile_definitions(ups_lang PRIVATE $<$<OR:$<CONFIG:Debug>,$<BOOL:${UPS_LANG_CHECK_STACK}>>:UPS_LANG_CHECK_STACK>)
# GCC 12 reports a false -Wrestrict inside libstdc++ for `"literal" + std::string`
# (GCC bug 105329), and with the standard headers precompiled (cmake/pch.cmake), which
# changes what GCC inlines, a false -Wstringop-overflow and -Warray-bounds for the same
# expression (GCC bug 105651); nothing in our code overlaps.
# The VM's dispatch loop: without cross-jumping GCC keeps one indirect jump per handler
# instead of merging their common tails into one, which the branch predictor needs.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/vm.cpp PROPERTIES COMPILE_OPTIONS -fno-crossjumping)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(ups_lang PRIVATE -Wno-restrict -Wno-stringop-overflow -Wno-array-bounds)
endif()
