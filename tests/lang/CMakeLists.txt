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
