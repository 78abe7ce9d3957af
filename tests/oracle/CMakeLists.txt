# The differential oracle (docs/reliability.md): random programs run in ups and in Lua 5.4.
find_program(UPS_LUA NAMES lua5.4)
if(NOT UPS_LUA)
  message(FATAL_ERROR "the oracle needs lua5.4 (Debian's lua5.4; scripts/setup.sh installs it)")
endif()

set(UPS_ORACLE_PRELUDE_CPP ${CMAKE_CURRENT_BINARY_DIR}/prelude.cpp)
add_custom_command(
  OUTPUT ${UPS_ORACLE_PRELUDE_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/prelude.lua -DOUT=${UPS_ORACLE_PRELUDE_CPP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/prelude.lua ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding the oracle's Lua prelude")

add_library(ups_oracle STATIC generator.cpp runner.cpp ${UPS_ORACLE_PRELUDE_CPP})
target_include_directories(ups_oracle PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ups_oracle PUBLIC ups_lang ups_kinematics PRIVATE ups_warnings)

add_executable(ups_oracle_cli ups_oracle.cpp)
set_target_properties(ups_oracle_cli PROPERTIES OUTPUT_NAME ups_oracle)
target_link_libraries(ups_oracle_cli PRIVATE ups_oracle CLI11::CLI11 ups_warnings)

add_executable(oracle_tests oracle_test.cpp)
target_link_libraries(oracle_tests PRIVATE ups_oracle ups_lang GTest::gtest_main ups_warnings)
# The format parity test compares with lang::format_number, which is internal to ups_lang.
target_include_directories(oracle_tests PRIVATE ${PROJECT_SOURCE_DIR}/lang/src)
gtest_discover_tests(oracle_tests PROPERTIES LABELS oracle ENVIRONMENT UPS_LUA=${UPS_LUA} DISCOVERY_TIMEOUT 30)

# The CTest run: a fixed range of seeds, every construct on, every program must agree.
add_test(NAME oracle.differential COMMAND ups_oracle_cli --from 1 --count 3000 --lua ${UPS_LUA})
set_tests_properties(oracle.differential PROPERTIES LABELS oracle TIMEOUT 900)
