# The installed package: `cmake --install` into a temporary prefix, then a small outside
# project (consumer/) finds it with find_package(ups), builds against ups::ups and runs.
# Label release-only: the sanitizer trees do not run it (their libraries need their flags).
if(TARGET upsrun)
  add_test(NAME package.find_package
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   ${CMAKE_COMMAND} ${CMAKE_CXX_COMPILER})
  set_tests_properties(package.find_package PROPERTIES LABELS "package;release-only" TIMEOUT 600)
endif()
