# The language's tests: the golden corpus (one CTest per .ups / .repl file, run by one
# driver) and GoogleTest unit / property tests.
add_executable(lang_golden golden.cpp)
target_link_libraries(lang_golden PRIVATE ups_lang ups_kinematics ups_warnings)

file(GLOB UPS_LANG_CORPUS CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/corpus/*/*.ups ${CMAKE_CURRENT_SOURCE_DIR}/corpus/*/*.repl)
foreach(file ${UPS_LANG_CORPUS})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR}/corpus ${file})
  if(rel MATCHES "^lib/")
    continue()   # helpers included by other tests
  endif()
  string(REGEX REPLACE "\\.(ups|repl)$" "" name ${rel})
  add_test(NAME lang/${name} COMMAND lang_golden ${rel}
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
  set_tests_properties(lang/${name} PROPERTIES LABELS lang TIMEOUT 20)
endforeach()

file(GLOB UPS_LANG_UNIT CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(UPS_LANG_UNIT)
  add_executable(lang_tests ${UPS_LANG_UNIT})
  target_link_libraries(lang_tests PRIVATE ups_lang ups_kinematics GTest::gtest_main ups_warnings)
  target_include_directories(lang_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/lang/src)
  gtest_discover_tests(lang_tests PROPERTIES LABELS lang TIMEOUT 60)
endif()

# The same driver through the real CLI (`upsrun --check`, exit codes 65/70 end to end), for
# corpus files whose output does not depend on the robot model. (Not motion/forward_order:
# upsrun's emulated inputs never change, so its `wait input 2 on` is an error there.)
if(TARGET upsrun)
  foreach(rel listing/listing1 listing/listing2_ticks listing/listing2_continuous_ticks errors/all_in_one_run errors/modes errors/names runtime/call_stack
              runtime/division runtime/unset control/nesting procs/recursion io/wait_sync
              modal/settings)
    add_test(NAME lang-cli/${rel} COMMAND lang_golden --cli $<TARGET_FILE:upsrun> ${rel}.ups
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
    set_tests_properties(lang-cli/${rel} PROPERTIES LABELS "lang;cli" TIMEOUT 30)
  endforeach()
endif()

# The palletizing example on the emulator, end to end: one minute of it in virtual time
# (--stop-after, exit 0), and the whole program planned (--check); --loopback stands in for
# the vacuum sensor. (The golden test examples/palletizing checks every motion.)
if(TARGET upsrun)
  add_test(NAME lang-example/palletizing-emulator
           COMMAND upsrun --loopback --stop-after 60 ${PROJECT_SOURCE_DIR}/examples/palletizing.ups)
  set_tests_properties(lang-example/palletizing-emulator PROPERTIES LABELS "lang;cli" TIMEOUT 60
                       PASS_REGULAR_EXPRESSION "box  5: row 1, column 5.*stopped after 60 s")
  add_test(NAME lang-example/palletizing-check
           COMMAND upsrun --check --loopback ${PROJECT_SOURCE_DIR}/examples/palletizing.ups)
  set_tests_properties(lang-example/palletizing-check PROPERTIES LABELS "lang;cli" TIMEOUT 60
                       PASS_REGULAR_EXPRESSION "24 of 24 boxes placed")
endif()

# The driver can fail: each selftest/wrong_*.ups (and friends) has a wrong expectation and
# must be reported as failing; selftest/right.ups must pass.
file(GLOB UPS_LANG_SELFTEST CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/selftest/*.ups)
foreach(file ${UPS_LANG_SELFTEST})
  get_filename_component(name ${file} NAME_WE)
  add_test(NAME lang-selftest/${name} COMMAND lang_golden ${name}.ups
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/selftest)
  if(NOT name STREQUAL "right")
    set_tests_properties(lang-selftest/${name} PROPERTIES WILL_FAIL TRUE)
  endif()
  set_tests_properties(lang-selftest/${name} PROPERTIES LABELS lang TIMEOUT 20)
endforeach()
